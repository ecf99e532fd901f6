"""Reading and writing point clouds and meshes, with typed errors.

Every supported format is parsed here, with NumPy, instead of by Open3D: Open3D's readers
stop at the first token they cannot parse (``inf``, ``1_5``) and hand back the rest of the
cloud uninitialised, read a cut file as a shorter one, or an ``int16`` PLY as no points.
What :func:`read_cloud` returns is what the file holds, or the file is refused with
:class:`~o3d_cpun.errors.CloudFileError` naming the file and the problem.

The rules, for every format:

* A binary body holds exactly what its header declares; after it only up to 4096 bytes
  of padding (spaces, tabs, line ends, NUL) may follow.
* A text body has one row per line (a line ends at ``\\n``; ``\\r``, spaces and tabs
  separate values; blank lines are skipped), exactly as many values on each row as the
  header declares, and no row more.
* A value of a floating-point field is a decimal number (``-1.5``, ``2e-3``, ``.5``) or
  ``nan``, ``inf``, ``infinity`` (any case, with a sign): these are returned as NaN and
  infinities, for the completion's ``on_invalid`` to raise on or drop. A number too large
  for the field's type (``1e999``, ``1e39`` in a float) is refused, and so is anything
  else Python's ``float`` would take (``1_5``, hexadecimal).
* A value of an integer field is a finite decimal number with an integral value inside
  the type's range.
* A 64-bit integer PCD field is read exactly (not through a double).
* Coordinates of integer types (``short x``) are read as float64; positions are float32
  only where all three are float32 in the file.
* A header names each element, property and field once (PCD's ``_`` padding aside); x, y
  and z (and a PLY's normals and colours) are scalar properties. Another per-vertex list
  property is skipped with a :class:`CloudFileWarning`. A PLY face's vertex indices lie
  inside the vertex element.
* ``scalar_completed``, ``scalar_confidence`` and ``scalar_estimated_error``, the names a
  completed PLY stores this library's fields under (CloudCompare's), are returned
  without the prefix; a ``quality`` that repeats ``confidence`` (MeshLab's copy) is
  dropped.

LAS / LAZ and E57 scans (``.las .laz .e57``) are read by :mod:`o3d_cpun.io.las` and
:mod:`o3d_cpun.io.e57` with laspy and pye57, the optional extras ``las`` and ``e57``, under
the same rules.

>>> from o3d_cpun.io import read_cloud, read_arrays
>>> cloud = read_cloud("scan.ply")                  # open3d.t.geometry.PointCloud
>>> cloud = read_cloud("part.stl", sample=30000)    # points sampled from the surface
>>> arrays = read_arrays("scan.pcd")                # NumPy only, no Open3D needed

:func:`write_cloud` writes binary PLY (little-endian) and PCD files that Open3D (legacy
and tensor readers), PyMeshLab, CloudCompare and PCL read: colours as ``uchar``, every
attribute in a type the format stores and Open3D reads back (:func:`storable_attribute`).
The fuzz suite ``tests/test_io_fuzz.py`` (and ``python -m benchmarks.fuzz_readers``)
checks the readers against an independent reference parse of these rules.

The modules: :mod:`~o3d_cpun.io.common` (the returned types, the suffixes, file access),
:mod:`~o3d_cpun.io.text` (numbers in text, and .xyz .xyzn .xyzrgb .pts),
:mod:`~o3d_cpun.io.ply_header` and :mod:`~o3d_cpun.io.ply`, :mod:`~o3d_cpun.io.pcd`,
:mod:`~o3d_cpun.io.meshes` (OBJ, OFF, STL, surface sampling), :mod:`~o3d_cpun.io.write`,
and :mod:`~o3d_cpun.io.scanners` (LAS / LAZ, E57). Everything public is importable from
:mod:`o3d_cpun.io`.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError, InvalidPointsError
from .common import (CLOUD_SUFFIXES, INPUT_SUFFIXES, MESH_SUFFIXES, OUTPUT_SUFFIXES,
                     SCAN_SUFFIXES, CloudArrays, CloudFileWarning, MeshArrays, _err,
                     _existing, _read_bytes)
from .meshes import _read_obj, _read_off, _read_stl, sample_surface
from .pcd import _read_pcd, check_pcd_size
from .ply import _ply_cloud, _ply_faces, _read_ply, check_ply_size
from .ply_header import PlyHeader, read_ply_header
from .scanners import read_scan
from .text import _read_text
from .write import check_attribute_name, storable_attribute, write_cloud

__all__ = ["CLOUD_SUFFIXES", "SCAN_SUFFIXES", "MESH_SUFFIXES", "INPUT_SUFFIXES", "OUTPUT_SUFFIXES",
           "CloudArrays", "MeshArrays", "CloudFileWarning", "read_arrays", "read_cloud",
           "read_mesh", "read_mesh_arrays", "check_file", "sample_surface", "PlyHeader",
           "read_ply_header", "is_mesh_file", "write_cloud", "storable_attribute",
           "check_attribute_name"]


# --- entry points -----------------------------------------------------------------------

def is_mesh_file(path: str | os.PathLike) -> bool:
    """True for .obj .stl .off, and for a .ply whose header declares faces."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in MESH_SUFFIXES:
        return True
    return suffix == ".ply" and read_ply_header(path).n_faces > 0


def check_file(path: str | os.PathLike) -> int:
    """Read a file through; returns its vertex or point count (an .stl: its triangles).

    Raises CloudFileError: missing path, a folder, an unsupported type, or a truncated,
    corrupt or lying file.
    """
    path = _existing(path)
    suffix = path.suffix.lower()
    if suffix == ".stl":
        return int(read_mesh_arrays(path).triangles.shape[0])
    if suffix in MESH_SUFFIXES:
        return int(read_mesh_arrays(path).vertices.shape[0])
    return len(_read_arrays(path, allow_empty=True))


def read_arrays(path: str | os.PathLike) -> CloudArrays:
    """The points of a cloud file (or a mesh's vertices) as NumPy arrays; no Open3D needed.

    A PLY's vertex element (its faces are checked, not returned); a mesh's vertices (an
    STL's distinct corners, in the order they first appear). Raises CloudFileError as
    :func:`read_cloud` does.
    """
    path = _existing(path)
    if path.suffix.lower() in MESH_SUFFIXES:
        m = read_mesh_arrays(path)
        v, nrm, col = m.vertices, m.vertex_normals, m.vertex_colors
        if path.suffix.lower() == ".stl":
            _, first = np.unique(v, axis=0, return_index=True)
            keep = np.sort(first)
            v = v[keep]
        if v.shape[0] == 0:
            raise _err(path, "the mesh has no vertices")
        return CloudArrays(v, nrm, col, {})
    return _read_arrays(path)


def _read_arrays(path: Path, allow_empty: bool = False) -> CloudArrays:
    suffix = path.suffix.lower()
    if suffix in SCAN_SUFFIXES:
        out = read_scan(path)
        if len(out) == 0 and not allow_empty:
            raise _err(path, "the file holds no points")
        return out
    if suffix == ".ply":
        check_ply_size(path)
    elif suffix == ".pcd":
        check_pcd_size(path)
    data = _read_bytes(path)
    if suffix == ".ply":
        hdr, parsed = _read_ply(path, data)
        _ply_faces(path, hdr, parsed)
        out = _ply_cloud(path, hdr, parsed)
    elif suffix == ".pcd":
        out = _read_pcd(path, data)
    else:
        out = _read_text(path, data)
    if len(out) == 0 and not allow_empty:
        raise _err(path, "the file holds no points (its header declares 0)")
    return out


def read_mesh_arrays(path: str | os.PathLike) -> MeshArrays:
    """A triangle mesh (.ply with faces, .obj, .stl, .off) as NumPy arrays."""
    path = _existing(path)
    suffix = path.suffix.lower()
    if suffix == ".ply":
        check_ply_size(path)
    data = _read_bytes(path)
    if suffix == ".ply":
        hdr, parsed = _read_ply(path, data)
        tris = _ply_faces(path, hdr, parsed)
        c = _ply_cloud(path, hdr, parsed)
        col = c.colors
        if col is not None and col.dtype.kind in "iu":
            col = col / float(np.iinfo(col.dtype).max)
        return MeshArrays(c.positions.astype(np.float64), tris,
                          None if c.normals is None else c.normals.astype(np.float64), col)
    if suffix == ".stl":
        return _read_stl(path, data)
    if suffix == ".obj":
        return _read_obj(path, data)
    if suffix == ".off":
        return _read_off(path, data)
    raise _err(path, f"not a mesh type ({suffix!r}); meshes are .ply, .obj, .stl, .off")


def read_mesh(path: str | os.PathLike):
    """Read a triangle mesh (.ply with faces, .obj, .stl, .off).

    Returns
    -------
    open3d.geometry.TriangleMesh with at least one vertex.
    """
    from ..optional import import_open3d
    path = _existing(path)
    if path.suffix.lower() not in MESH_SUFFIXES + (".ply",):
        raise _err(path, f"not a mesh type ({path.suffix.lower()!r}); meshes are .ply, .obj, "
                         ".stl, .off")
    m = read_mesh_arrays(path)
    if m.vertices.shape[0] == 0:
        raise _err(path, "the mesh has no vertices")
    o3d = import_open3d()
    mesh = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(m.vertices),
                                     o3d.utility.Vector3iVector(m.triangles.astype(np.int32)))
    if m.vertex_normals is not None:
        mesh.vertex_normals = o3d.utility.Vector3dVector(m.vertex_normals)
    if m.vertex_colors is not None:
        mesh.vertex_colors = o3d.utility.Vector3dVector(m.vertex_colors)
    return mesh


def read_cloud(path: str | os.PathLike, *, sample: int | None = None, seed: int = 0):
    """Read a point cloud, or the vertices or a surface sample of a mesh.

    Parameters
    ----------
    path : a cloud (.ply .pcd .xyz .xyzn .xyzrgb .pts, or a scan: .las .laz .e57) or a
        mesh (.ply with faces, .obj, .stl, .off).
    sample : int, optional
        For a mesh: this many points sampled uniformly by area from its triangles (with the
        vertex normals interpolated, or else the triangles' normals); None = its vertices.
        Ignored for a point cloud.
    seed : the sampling seed (the same seed gives the same points).

    Returns
    -------
    open3d.t.geometry.PointCloud with ``positions`` (n, 3), n >= 1, exactly as the file
    holds them (NaN and inf included: the completion's ``on_invalid`` decides), and whatever
    else it holds (normals, colours, other fields as (n, k) attributes; see
    :func:`read_arrays`).

    Raises
    ------
    CloudFileError : missing path, a folder, an unsupported type, a truncated, corrupt or
        lying file, no points, or ``sample`` given for a mesh without triangles.
    InvalidPointsError : ``sample`` given for a mesh with NaN or inf vertex coordinates.
    """
    from ..optional import import_open3d
    path = _existing(path)
    o3d = import_open3d()
    if sample is not None and is_mesh_file(path):
        m = read_mesh_arrays(path)
        if m.triangles.shape[0] == 0:
            raise _err(path, "the mesh has no triangles to sample points from")
        bad = ~np.isfinite(m.vertices).all(axis=1)
        if bad.any():
            raise InvalidPointsError(f"{path}: {int(bad.sum())} mesh vertices have NaN or inf "
                                     f"coordinates (the first is vertex {int(np.argmax(bad))}); "
                                     "the surface cannot be sampled")
        try:
            pts, nrm, col = sample_surface(m.vertices, m.triangles, sample, seed=seed,
                                           vertex_normals=m.vertex_normals,
                                           vertex_colors=m.vertex_colors)
        except InputError as e:
            raise _err(path, str(e)) from None
        arrays = CloudArrays(pts, nrm, col, {})
    else:
        arrays = read_arrays(path)
    return _to_tensor(o3d, arrays)


def _to_tensor(o3d: Any, a: CloudArrays):
    t = o3d.core.Tensor
    out = o3d.t.geometry.PointCloud(t(np.ascontiguousarray(a.positions)))
    if a.normals is not None:
        out.point["normals"] = t(np.ascontiguousarray(a.normals))
    if a.colors is not None:
        out.point["colors"] = t(np.ascontiguousarray(a.colors))
    for k, v in a.attributes.items():
        out.point[k] = t(np.ascontiguousarray(v))
    return out
