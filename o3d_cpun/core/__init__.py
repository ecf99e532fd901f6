"""The shared core: NumPy arrays and torch tensors only (never open3d or pymeshlab).

The stages of a completion, one module each: :mod:`.frame` (centre, scale, pose),
:mod:`.spherical`, :mod:`.detect`, :mod:`.fit` (with :mod:`.regressor`), :mod:`.generate`
(with :mod:`.rim`), :mod:`.confidence`, :mod:`.merge`; :mod:`.complete` runs them and
:mod:`.result` holds what they return.
"""

from .complete import complete_points
from .regressor import RadialRegressor
from .result import CompletionReport, CompletionResult
from .spherical import SphericalSamples, from_spherical, to_spherical, unit_directions

__all__ = ["complete_points", "CompletionResult", "CompletionReport", "RadialRegressor",
           "SphericalSamples", "to_spherical", "from_spherical", "unit_directions"]
