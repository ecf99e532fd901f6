"""Typed errors of the PyMeshLab filter, in the library's hierarchy.

Every one is an :class:`o3d_cpun.CompletionError` and a ``ValueError``, so a caller can
catch the library's errors as a whole or by kind. Whenever one is raised the MeshSet is
left exactly as it was.
"""

from __future__ import annotations

from o3d_cpun.errors import ConfigError, InputError

__all__ = ["MeshSetError", "FilterParameterError", "UnknownFilterError"]


class MeshSetError(InputError):
    """The MeshSet cannot be filtered: not a MeshSet, no mesh, or a mesh with no vertices."""


class FilterParameterError(ConfigError):
    """An unknown filter parameter or a value outside its allowed range (lists the valid ones)."""


class UnknownFilterError(ConfigError):
    """No filter of that name (lists the valid ones)."""
