"""Surfaces: a completed cloud closed into a triangle mesh (screened Poisson through Open3D).

:mod:`.surface` builds it (:func:`reconstruct_mesh`), :mod:`.normals` orients the normals
it needs, :mod:`.result` holds what it returns (:class:`MeshResult`) and :mod:`.files` turns
it into an Open3D mesh or a PLY file. It may import :mod:`o3d_cpun.core`,
:mod:`o3d_cpun.adapter` (the colours) and the base modules; nothing above it.

>>> from o3d_cpun import complete_points
>>> from o3d_cpun.mesh import reconstruct_mesh, write_mesh
>>> mesh = reconstruct_mesh(complete_points(points))
>>> write_mesh("surface.ply", mesh)
"""

from .files import to_open3d_mesh, write_mesh
from .result import MeshResult
from .surface import (MAX_DEPTH, MIN_MESH_POINTS, MIN_PIECE_SHARE, NORMAL_NEIGHBOURS,
                      ORIENT_NEIGHBOURS, TRIM_SPACINGS, reconstruct_mesh)

__all__ = ["MeshResult", "reconstruct_mesh", "to_open3d_mesh", "write_mesh", "MIN_MESH_POINTS",
           "NORMAL_NEIGHBOURS", "ORIENT_NEIGHBOURS", "TRIM_SPACINGS", "MIN_PIECE_SHARE",
           "MAX_DEPTH"]
