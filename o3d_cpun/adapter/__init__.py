"""The Open3D adapter: Open3D clouds (legacy and tensor) and arrays in, the core's
completion, augmented clouds out, coloured for review.

:mod:`.clouds` converts (:func:`complete`, :func:`to_tensor_cloud`, :func:`write_completed`,
:func:`show`); :mod:`.colors` holds the colours of observed and completed points, defined
once. It may import :mod:`o3d_cpun.core`, :mod:`o3d_cpun.io` and the package's base
modules (config, presets, errors, optional, atomic); nothing above it (mesh, review,
batch, cli).
"""

from ..optional import lazy_attributes as _lazy_attributes

#: Imported on first use (PEP 562): the colours alone do not load the completion.
_LAZY = {"complete": ".clouds", "write_completed": ".clouds", "to_tensor_cloud": ".clouds",
         "show": ".clouds", "RESERVED_ATTRIBUTES": ".clouds", "COMPLETED_COLOR": ".colors",
         "OBSERVED_COLOR": ".colors", "check_color": ".colors", "result_colors": ".colors"}

__getattr__ = _lazy_attributes(__name__, _LAZY)

__all__ = ["complete", "write_completed", "to_tensor_cloud", "show", "RESERVED_ATTRIBUTES",
           "COMPLETED_COLOR", "OBSERVED_COLOR", "check_color", "result_colors"]
