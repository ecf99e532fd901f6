"""Writing clouds: binary little-endian PLY and binary PCD, atomically, with colours as
``uchar`` and every attribute in a type the format stores and Open3D reads back."""

from __future__ import annotations

import os
import re
import warnings
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..atomic import atomic_path
from ..errors import InputError, InvalidPointsError
from .common import OUTPUT_SUFFIXES, _COPY_PREFIX, CloudFileWarning, _err


#: The PLY name written for each NumPy type.
_PLY_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
              "u4": "uint", "f4": "float", "f8": "double"}


# --- writing --------------------------------------------------------------------------

_NAME_RE = re.compile(r"[!-~]+")


def check_attribute_name(name: str) -> str:
    """``name`` when PLY and PCD headers can hold it (printable ASCII without spaces);
    else InputError."""
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        raise InputError(f"the attribute name {name!r} cannot be written to PLY or PCD (a "
                         "header word: printable ASCII without spaces)")
    return name


def storable_attribute(name: str, values: np.ndarray, suffix: str = ".ply") -> np.ndarray:
    """``values`` as (n, k) in a type that a ``suffix`` file stores and Open3D reads back.

    Open3D's PLY reader reads only ``uchar``, ``int``, ``float`` and ``double``
    properties, so in a PLY: bool -> uint8; int8, int16, uint16 -> int32; uint32 and
    64-bit integers -> int32 where every value fits, else float64 (exact for uint32; a
    :class:`CloudFileWarning` where it rounds a 64-bit value); float16 -> float32. A PCD
    keeps every integer type; bool -> uint8, float16 -> float32. Raises InputError for
    other types (complex, strings, objects) or a name the headers cannot hold.
    """
    check_attribute_name(name)
    a = np.asarray(values)
    if a.ndim == 0:
        raise InputError(f"the attribute {name!r} is a scalar, not one value per point")
    a = a.reshape(a.shape[0], int(np.prod(a.shape[1:], dtype=np.int64)))
    kind, size = a.dtype.kind, a.dtype.itemsize
    if kind == "b":
        return a.astype(np.uint8)
    if kind == "f":
        return a.astype(np.float32) if size < 4 else (a.astype(np.float64) if size > 8 else a)
    if kind not in "iu":
        raise InputError(f"the attribute {name!r} of type {a.dtype} cannot be written to PLY "
                         "or PCD (numbers or booleans only)")
    if suffix == ".pcd" or a.dtype in (np.uint8, np.int32):
        return a.astype(a.dtype.newbyteorder("="), copy=False)
    if size <= 2:
        return a.astype(np.int32)
    info = np.iinfo(np.int32)
    if a.size == 0 or (a.min() >= info.min and a.max() <= info.max):
        return a.astype(np.int32)
    f = a.astype(np.float64)
    if not np.array_equal(f.astype(a.dtype), a):
        warnings.warn(f"the attribute {name!r} holds 64-bit integers that PLY cannot "
                      "store; written as float64, which rounds some of them",
                      CloudFileWarning, stacklevel=3)
    return f


def _uchar_colors(c: np.ndarray) -> np.ndarray:
    """(n, 3) uint8 in the PLY / PCD convention: float colours in [0, 1] scaled by 255."""
    c = np.asarray(c)
    if c.dtype == np.uint8:
        return c
    if c.dtype.kind == "u" or c.dtype.kind == "i":
        top = float(np.iinfo(c.dtype).max)
        return np.round(np.clip(c, 0, None) / top * 255).astype(np.uint8)
    c = np.nan_to_num(np.asarray(c, dtype=np.float64), nan=0.0)
    return np.round(np.clip(c, 0.0, 1.0) * 255).astype(np.uint8)


def write_cloud(path: str | os.PathLike, positions: np.ndarray, *,
                normals: np.ndarray | None = None, colors: np.ndarray | None = None,
                attributes: Mapping[str, np.ndarray] | None = None,
                cloudcompare: tuple[str, ...] = (), quality: str | None = None) -> Path:
    """Write a binary PLY (little-endian) or PCD file, atomically.

    Parameters
    ----------
    positions : (n, 3) float32 or float64 (other types are written as float64), finite.
    normals : (n, 3), optional; written as float32 (float64 where given so).
    colors : (n, 3), optional; written as ``uchar`` red/green/blue (PLY) or a packed
        ``rgb`` (PCD): uint8 as is, float in [0, 1] times 255, other integers scaled.
    attributes : name -> (n,) or (n, k); each in a type the format stores and Open3D
        reads (:func:`storable_attribute`); an (n, k) attribute is k properties or fields
        ``name_0 ...`` (Open3D reads no PCD field of COUNT above 1).
    cloudcompare : names of attributes written (PLY only) as ``scalar_<name>`` instead of
        ``<name>``: the properties CloudCompare opens as scalar fields, read by Open3D as
        attributes of that name.
    quality : the name of an attribute also written (PLY only) as ``quality``, MeshLab's
        per-vertex scalar; skipped where an attribute is named ``quality`` already.

    Raises
    ------
    CloudFileError : an unsupported suffix (.ply or .pcd) or a failed write.
    InputError : wrong shapes, non-finite positions, an attribute that cannot be stored.

    Notes
    -----
    A PCD is binary, except where positions or normals are float64: Open3D's legacy
    reader reads binary float64 coordinates as zeros, so those files are ASCII with 17
    significant digits (the same bits read back; larger and slower to write).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in OUTPUT_SUFFIXES:
        raise _err(path, f"unsupported output type {path.suffix or '(none)'!r}; use .ply or "
                         ".pcd")
    pos = np.asarray(positions)
    if pos.ndim != 2 or pos.shape[1] != 3:
        raise InputError(f"positions must be (n, 3), got {pos.shape}")
    n = pos.shape[0]
    if pos.dtype not in (np.float32, np.float64):
        pos = pos.astype(np.float64)
    bad = ~np.isfinite(pos).all(axis=1)
    if bad.any():
        raise InvalidPointsError(f"{path}: {int(bad.sum())} point(s) with NaN or inf "
                                 f"coordinates (the first is row {int(np.argmax(bad))}); an "
                                 "output never holds them")
    cols: list[tuple[str, np.ndarray]] = [("x", pos[:, 0]), ("y", pos[:, 1]), ("z", pos[:, 2])]
    if normals is not None:
        nrm = _shaped(normals, n, "normals")
        if nrm.dtype != np.float64:
            nrm = nrm.astype(np.float32)
        names = ("nx", "ny", "nz") if suffix == ".ply" else ("normal_x", "normal_y", "normal_z")
        cols += [(names[k], nrm[:, k]) for k in range(3)]
    if colors is not None:
        rgb = _uchar_colors(_shaped(colors, n, "colors"))
        if suffix == ".ply":
            cols += [("red", rgb[:, 0]), ("green", rgb[:, 1]), ("blue", rgb[:, 2])]
        else:
            packed = (rgb[:, 0].astype(np.uint32) << 16) | (rgb[:, 1].astype(np.uint32) << 8) \
                | rgb[:, 2].astype(np.uint32)
            cols.append(("rgb", packed))
    attrs = dict(attributes or {})
    taken = {c[0] for c in cols}
    extra: list[tuple[str, np.ndarray]] = []
    for name in cloudcompare:
        if name not in attrs:
            raise InputError(f"cloudcompare names {name!r}, which is not an attribute")
    for name, values in attrs.items():
        if suffix == ".pcd" and name == "_":
            raise InputError("the attribute '_' cannot be written to PCD (the name of padding)")
        a = storable_attribute(name, values, suffix)
        if a.shape[0] != n:
            raise InputError(f"the attribute {name!r} has {a.shape[0]} rows, the cloud {n}")
        ply_name = _COPY_PREFIX + name if suffix == ".ply" and name in cloudcompare else name
        extra.append((ply_name, a))
    if suffix == ".ply":
        if quality is not None and "quality" not in attrs:
            extra.append(("quality", storable_attribute(quality, attrs[quality], suffix)))
    for name, a in extra:
        if a.shape[1] > 1:
            subs = [(f"{name}_{k}", a[:, k]) for k in range(a.shape[1])]
        else:
            subs = [(name, a[:, 0])]
        for sub, _ in subs:
            if sub in taken:
                raise InputError(f"the attribute {sub!r} would be written twice (it is also a "
                                 "position, normal, colour or another attribute's column)")
            taken.add(sub)
        cols += subs
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            if suffix == ".ply":
                _write_ply(f, n, cols)
            else:
                _write_pcd(f, n, cols)
    return path


def _shaped(a: np.ndarray, n: int, what: str) -> np.ndarray:
    a = np.asarray(a)
    if a.shape != (n, 3):
        raise InputError(f"{what} must be ({n}, 3) like the positions, got {a.shape}")
    return a


def _write_ply(f: Any, n: int, cols: list[tuple[str, np.ndarray]]) -> None:
    dt = np.dtype([(name, "<" + a.dtype.str[1:]) for name, a in cols])
    head = ["ply", "format binary_little_endian 1.0", "comment written by o3d-cpun",
            f"element vertex {n}"]
    head += [f"property {_PLY_NAMES[a.dtype.str[1:]]} {name}" for name, a in cols]
    head.append("end_header")
    f.write(("\n".join(head) + "\n").encode("ascii"))
    out = np.empty(n, dt)
    for name, a in cols:
        out[name] = a
    f.write(out.tobytes())


_PCD_LEGACY_FIELDS = ("x", "y", "z", "normal_x", "normal_y", "normal_z")


def _write_pcd(f: Any, n: int, cols: list[tuple[str, np.ndarray]]) -> None:
    # Open3D's legacy reader (o3d.io.read_point_cloud) reads binary float64 coordinates
    # as zeros, and PCL expects float32: float64 positions or normals go to an ASCII body
    # with every digit needed to read back the same bits
    ascii = any(a.dtype == np.float64 for name, a in cols if name in _PCD_LEGACY_FIELDS)
    tcode = {"f": "F", "i": "I", "u": "U"}
    head = ["# .PCD v0.7 - Point Cloud Data file format (written by o3d-cpun)",
            "VERSION 0.7",
            "FIELDS " + " ".join(name for name, _ in cols),
            "SIZE " + " ".join(str(a.dtype.itemsize) for _, a in cols),
            "TYPE " + " ".join(tcode[a.dtype.kind] for _, a in cols),
            "COUNT " + " ".join("1" for _ in cols),
            f"WIDTH {n}", "HEIGHT 1", "VIEWPOINT 0 0 0 1 0 0 0", f"POINTS {n}",
            "DATA " + ("ascii" if ascii else "binary")]
    f.write(("\n".join(head) + "\n").encode("ascii"))
    if ascii:
        fmt = ["%.17g" if a.dtype == np.float64 else "%.9g" if a.dtype.kind == "f" else "%d"
               for _, a in cols]
        table = np.empty((n, len(cols)), dtype=object)
        for j, (_, a) in enumerate(cols):
            table[:, j] = a.tolist()
        np.savetxt(f, table, fmt=fmt, delimiter=" ")
        return
    dt = np.dtype([(f"f{i}", "<" + a.dtype.str[1:]) for i, (_, a) in enumerate(cols)])
    out = np.empty(n, dt)
    for i, (_, a) in enumerate(cols):
        out[f"f{i}"] = a
    f.write(out.tobytes())
