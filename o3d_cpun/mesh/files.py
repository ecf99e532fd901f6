"""A reconstructed surface out of the library: an Open3D triangle mesh
(:func:`to_open3d_mesh`) or a binary PLY file (:func:`write_mesh`), vertices coloured by
their completion flag."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import atomic_path
from ..adapter.colors import COMPLETED_COLOR, OBSERVED_COLOR, check_color
from ..errors import CloudFileError, InputError
from .result import MeshResult

__all__ = ["to_open3d_mesh", "write_mesh"]


def _check_mesh(mesh: Any, what: str) -> MeshResult:
    if not isinstance(mesh, MeshResult):
        raise InputError(f"{what} wants a MeshResult (from reconstruct_mesh), got a "
                         f"{type(mesh).__name__}")
    return mesh


def _vertex_colors(mesh: MeshResult, completed_color: Any, observed_color: Any) -> np.ndarray:
    done = np.asarray(check_color("completed_color", completed_color), dtype=np.float64)
    seen = np.asarray(check_color("observed_color", observed_color), dtype=np.float64)
    return np.where(mesh.completed[:, None], done, seen)


def to_open3d_mesh(mesh_result: MeshResult, *, completed_color: Any = COMPLETED_COLOR,
                   observed_color: Any = OBSERVED_COLOR):
    """The surface as an ``open3d.geometry.TriangleMesh``: vertices, triangles, vertex
    normals and vertex colours, ``completed_color`` (RGB in [0, 1], orange by default)
    for completed vertices and ``observed_color`` (blue-grey) for the others.

    Raises ImportError without open3d, InputError for anything but a MeshResult,
    ConfigError for a bad colour."""
    mesh = _check_mesh(mesh_result, "to_open3d_mesh")
    colors = _vertex_colors(mesh, completed_color, observed_color)
    from ..optional import import_open3d
    o3d = import_open3d()
    out = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                    o3d.utility.Vector3iVector(mesh.triangles.astype(np.int32)))
    out.vertex_normals = o3d.utility.Vector3dVector(mesh.vertex_normals)
    out.vertex_colors = o3d.utility.Vector3dVector(colors)
    return out


def write_mesh(path: str | os.PathLike, mesh_result: MeshResult, *,
               completed_color: Any = COMPLETED_COLOR,
               observed_color: Any = OBSERVED_COLOR) -> Path:
    """Write the surface to ``path`` as a binary PLY (little-endian), atomically.

    Per vertex: ``x y z`` and ``nx ny nz`` (double), ``red green blue`` (uchar;
    ``completed_color`` for completed vertices, ``observed_color`` for the others),
    ``scalar_completed`` (uchar, 1 for a completed vertex) and ``scalar_confidence``
    (float, in [0, 1]), the names CloudCompare opens as the scalar fields "completed" and
    "confidence", and ``quality`` = confidence (MeshLab's per-vertex scalar), as
    :func:`o3d_cpun.write_completed` writes them for clouds. Per face: ``vertex_indices``
    (a list of three ints) and ``completed`` (uchar, ``triangle_completed``). Open3D,
    PyMeshLab, CloudCompare and Blender read it.

    Returns the path. Raises CloudFileError for a suffix other than .ply or a failed
    write, InputError for anything but a MeshResult, ConfigError for a bad colour.
    """
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise CloudFileError(f"{path}: a mesh is written as .ply, not "
                             f"{path.suffix or '(no suffix)'!r}")
    mesh = _check_mesh(mesh_result, "write_mesh")
    rgb = np.round(_vertex_colors(mesh, completed_color, observed_color) * 255).astype(np.uint8)
    k, nt = mesh.n_vertices, mesh.n_triangles
    if k and mesh.triangles.max(initial=0) >= 2 ** 31:
        raise InputError(f"a PLY face holds 32-bit vertex indices; the mesh has {k} vertices")
    flag = mesh.completed.astype(np.uint8)
    conf = mesh.confidence.astype(np.float32)
    cols = [("x", mesh.vertices[:, 0]), ("y", mesh.vertices[:, 1]), ("z", mesh.vertices[:, 2]),
            ("nx", mesh.vertex_normals[:, 0]), ("ny", mesh.vertex_normals[:, 1]),
            ("nz", mesh.vertex_normals[:, 2]),
            ("red", rgb[:, 0]), ("green", rgb[:, 1]), ("blue", rgb[:, 2]),
            ("scalar_completed", flag), ("scalar_confidence", conf), ("quality", conf)]
    names = {"f8": "double", "f4": "float", "u1": "uchar"}
    vertex = np.empty(k, np.dtype([(name, "<" + a.dtype.str[1:]) for name, a in cols]))
    for name, a in cols:
        vertex[name] = a
    face = np.empty(nt, np.dtype([("n", "u1"), ("vertex_indices", "<i4", (3,)),
                                  ("completed", "u1")]))
    face["n"] = 3
    face["vertex_indices"] = mesh.triangles
    face["completed"] = mesh.triangle_completed
    head = ["ply", "format binary_little_endian 1.0", "comment written by o3d-cpun",
            f"element vertex {k}"]
    head += [f"property {names[a.dtype.str[1:]]} {name}" for name, a in cols]
    head += [f"element face {nt}", "property list uchar int vertex_indices",
             "property uchar completed", "end_header"]
    try:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                f.write(("\n".join(head) + "\n").encode("ascii"))
                f.write(vertex.tobytes())
                f.write(face.tobytes())
    except OSError as e:
        raise CloudFileError(f"{path}: the mesh could not be written: {e}") from e
    return path
