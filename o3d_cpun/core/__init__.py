"""The shared core: NumPy arrays only (never open3d or pymeshlab).

The stages of a completion, one module each, in the order :mod:`.complete` runs them:
:mod:`.frame` (centre, scale, pose), :mod:`.detect` (the missing cells), :mod:`.fit` (the
radial model), :mod:`.generate` (new points in the holes), :mod:`.confidence`,
:mod:`.merge` (back in the input's frame, after the originals). :mod:`.centres` and
:mod:`.pieces` run the same stages about a local centre and on each separate piece;
:mod:`.result` holds what they return, :mod:`.validate` checks the input once and
:mod:`.progress` reports the stages.

Beneath the stages: :mod:`.models` (the CPUN, its baselines, training, the spline and the
harmonics, the network choice) and :mod:`.geometry` (spherical coordinates, the grid,
pose, star-shape and pieces, rims, one camera's view). :mod:`.evaluation` holds the
synthetic shapes and metrics of the tests and benchmarks. The core imports only the
package's base modules (config, presets, errors, version) besides NumPy, SciPy and, for
the reference engine, torch.
"""

from .complete import complete_points
from .geometry.spherical import SphericalSamples, from_spherical, to_spherical, unit_directions
from .models import RadialRegressor
from .result import CompletionReport, CompletionResult

__all__ = ["complete_points", "CompletionResult", "CompletionReport", "RadialRegressor",
           "SphericalSamples", "to_spherical", "from_spherical", "unit_directions"]
