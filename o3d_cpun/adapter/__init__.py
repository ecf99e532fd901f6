"""The Open3D adapter: Open3D clouds (legacy and tensor) and arrays in, the core's
completion, augmented clouds out, coloured for review.

:mod:`.clouds` converts (:func:`complete`, :func:`to_tensor_cloud`, :func:`write_completed`,
:func:`show`); :mod:`.colors` holds the colours of observed and completed points, defined
once. It may import :mod:`o3d_cpun.core`, :mod:`o3d_cpun.io` and the package's base
modules (config, presets, errors, optional, atomic); nothing above it (mesh, review,
batch, cli).
"""

from .clouds import RESERVED_ATTRIBUTES, complete, show, to_tensor_cloud, write_completed
from .colors import COMPLETED_COLOR, OBSERVED_COLOR, check_color, result_colors

__all__ = ["complete", "write_completed", "to_tensor_cloud", "show", "RESERVED_ATTRIBUTES",
           "COMPLETED_COLOR", "OBSERVED_COLOR", "check_color", "result_colors"]
