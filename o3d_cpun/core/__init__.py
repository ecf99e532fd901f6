"""The shared core: NumPy arrays only (never open3d or pymeshlab).

The stages of a completion, one module each, in the order :mod:`.complete` runs them:
:mod:`.frame` (centre, scale, pose), :mod:`.detect` (the missing cells), :mod:`.fit` (the
radial model), :mod:`.surfaces` (each hole's surface, chosen on its rim band),
:mod:`.generate` (new points in the holes), :mod:`.confidence` (each point's error,
from its hole's band), :mod:`.merge` (back in the input's frame, after the originals). :mod:`.centres` and
:mod:`.pieces` run the same stages about a local centre and on each separate piece;
:mod:`.result` holds what they return, :mod:`.validate` checks the input once and
:mod:`.progress` reports the stages.

Beneath the stages: :mod:`.models` (the CPUN, its baselines, training, the spline and the
harmonics, the network choice, the local planes and quadrics) and :mod:`.geometry`
(spherical coordinates, the grid, pose, star-shape and pieces, rims, one camera's view). :mod:`.evaluation` holds the
synthetic shapes and metrics of the tests and benchmarks. The core imports only the
package's base modules (config, presets, errors, version) besides NumPy, SciPy and, for
the reference engine, torch.
"""

from ..optional import lazy_attributes as _lazy_attributes

#: Imported on first use (PEP 562): a module of the core loads only what it needs.
_LAZY = {"complete_points": ".complete", "CompletionResult": ".result",
         "CompletionReport": ".result", "RadialRegressor": ".models",
         "SphericalSamples": ".geometry.spherical", "to_spherical": ".geometry.spherical",
         "from_spherical": ".geometry.spherical", "unit_directions": ".geometry.spherical"}

__getattr__ = _lazy_attributes(__name__, _LAZY)

__all__ = ["complete_points", "CompletionResult", "CompletionReport", "RadialRegressor",
           "SphericalSamples", "to_spherical", "from_spherical", "unit_directions"]
