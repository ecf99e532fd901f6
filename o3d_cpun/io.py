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
* A ``scalar_<name>`` property that repeats ``<name>`` bit for bit, and a ``quality`` that
  repeats ``confidence``, are the copies :func:`write_cloud` makes for CloudCompare and
  MeshLab: they are returned once, under the plain name.

LAS / LAZ and E57 scans (``.las .laz .e57``) are read by :mod:`o3d_cpun.io_scanners`
with laspy and pye57, the optional extras ``las`` and ``e57``, under the same rules.

>>> from o3d_cpun.io import read_cloud, read_arrays
>>> cloud = read_cloud("scan.ply")                  # open3d.t.geometry.PointCloud
>>> cloud = read_cloud("part.stl", sample=30000)    # points sampled from the surface
>>> arrays = read_arrays("scan.pcd")                # NumPy only, no Open3D needed

:func:`write_cloud` writes binary PLY (little-endian) and PCD files that Open3D (legacy
and tensor readers), PyMeshLab, CloudCompare and PCL read: colours as ``uchar``, every
attribute in a type the format stores and Open3D reads back (:func:`storable_attribute`).
The fuzz suite ``tests/test_io_fuzz.py`` (and ``python -m benchmarks.fuzz_readers``)
checks the readers against an independent reference parse of these rules.
"""

from __future__ import annotations

import io as _io
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .atomic import atomic_path
from .errors import CloudFileError, InputError, InvalidPointsError

__all__ = ["CLOUD_SUFFIXES", "SCAN_SUFFIXES", "MESH_SUFFIXES", "INPUT_SUFFIXES", "OUTPUT_SUFFIXES",
           "CloudArrays", "MeshArrays", "CloudFileWarning", "read_arrays", "read_cloud",
           "read_mesh", "read_mesh_arrays", "check_file", "sample_surface", "PlyHeader",
           "read_ply_header", "is_mesh_file", "write_cloud", "storable_attribute",
           "check_attribute_name"]

#: Scanner formats, read by :mod:`o3d_cpun.io_scanners` (optional extras ``las``, ``e57``).
SCAN_SUFFIXES = (".las", ".laz", ".e57")
#: Point-cloud formats (a .ply with faces is read as a mesh).
CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts") + SCAN_SUFFIXES
#: Mesh formats: their vertices, or points sampled from their surface.
MESH_SUFFIXES = (".obj", ".stl", ".off")
INPUT_SUFFIXES = CLOUD_SUFFIXES + MESH_SUFFIXES
OUTPUT_SUFFIXES = (".ply", ".pcd")

#: NumPy type code of each PLY scalar type.
_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
              "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
              "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
              "float64": "f8"}
#: The PLY name written for each NumPy type.
_PLY_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
              "u4": "uint", "f4": "float", "f8": "double"}
#: Values of the first line of each headerless text format (x y z, then extras).
_TEXT_COLUMNS = {".xyz": 3, ".xyzn": 6, ".xyzrgb": 6, ".pts": 3}
#: Bytes after the data that do not count as extra data (a trailing newline, padding).
_PADDING = b" \t\r\n\x00"
_MAX_PADDING = 4096
_MAX_HEADER = 1 << 20
#: Bytes a number may be made of; anything else must be a nan/inf word.
_NUMBER_CHARS = b"0123456789+-.eE"
_SPACE_CHARS = b" \t\r\n"
_WORDS = {b"nan", b"inf", b"infinity"}
#: A token (split at space, tab, CR, LF only) with a byte no number has.
_WORDISH = re.compile(rb"[^ \t\r\n]*[^ \t\r\n0-9+\-.eE][^ \t\r\n]*")
_DECIMAL = re.compile(rb"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
#: Names under which this library writes copies of its own fields, for CloudCompare
#: (``scalar_<name>``) and MeshLab (``quality``, the confidence).
_COPY_PREFIX = "scalar_"


def _err(path: Path | str, problem: str) -> CloudFileError:
    return CloudFileError(f"{path}: {problem}")


class CloudFileWarning(UserWarning):
    """Something in a file was not read (a per-vertex list property) or not stored exactly."""


# --- what a reader returns -----------------------------------------------------------------

@dataclass(frozen=True)
class CloudArrays:
    """The points of a file, as NumPy arrays.

    Attributes
    ----------
    positions : (n, 3) float32 or float64
        float32 where the file stores all three coordinates as 32-bit floats.
    normals : (n, 3) float or None
    colors : (n, 3) or None; uint8 (PLY ``uchar``, PCD ``rgb``), the file's integer type,
        or float64 in [0, 1] (``.xyzrgb``).
    attributes : name -> (n, k) array of the file's type (k = 1 for a PLY property, the
        field's COUNT for PCD).
    """

    positions: np.ndarray
    normals: np.ndarray | None = None
    colors: np.ndarray | None = None
    attributes: dict[str, np.ndarray] = field(default_factory=dict)

    def __len__(self) -> int:
        return int(self.positions.shape[0])


@dataclass(frozen=True)
class MeshArrays:
    """A triangle mesh: ``vertices`` (v, 3) float64, ``triangles`` (t, 3) int64 (polygons
    split into fans), ``vertex_normals`` and ``vertex_colors`` (v, 3) or None."""

    vertices: np.ndarray
    triangles: np.ndarray
    vertex_normals: np.ndarray | None = None
    vertex_colors: np.ndarray | None = None


# --- numbers in text ------------------------------------------------------------------

def _line_of(body: bytes, pos: int) -> int:
    """1-based line number (within ``body``) of byte ``pos``."""
    return body.count(b"\n", 0, pos) + 1


def _check_chars(path: Path, body: bytes, where: str) -> int:
    """Refuse any token that is neither made of number characters nor a nan/inf word;
    return how many nan/inf words the text holds."""
    if not body.translate(None, _NUMBER_CHARS + _SPACE_CHARS):
        return 0
    n = 0
    for m in _WORDISH.finditer(body):
        w = m.group().lower().lstrip(b"+-")
        if w not in _WORDS or len(m.group()) - len(w) > 1:
            raise _err(path, f"{where} data, line {_line_of(body, m.start())}: "
                             f"{m.group()[:30]!r} is not a number: a corrupt file")
        n += 1
    return n


def _bad_token(tok: bytes) -> bool:
    """True where ``tok`` is not a number by the rules above (the slow, per-token check)."""
    if _DECIMAL.fullmatch(tok):
        return False
    w = tok.lower()
    if w[:1] in (b"+", b"-"):
        w = w[1:]
    return w not in _WORDS


def _table(path: Path, body: bytes, rows: int | None, width: int | None,
           where: str) -> np.ndarray:
    """(rows, width) float64 parsed from whitespace-separated text, one row per nonblank
    line. ``rows`` / ``width`` None: whatever the text has (width: the first line's).
    Overflowing numbers are refused; nan/inf words are returned as such."""
    if b"\r" in body:
        body = body.replace(b"\r", b" ")
    words = _check_chars(path, body, where)
    if not body.strip(_SPACE_CHARS):
        arr = np.empty((0, width or 0))
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                arr = np.loadtxt(_io.BytesIO(body), dtype=np.float64, comments=None,
                                 ndmin=2, encoding="latin-1")
        except ValueError:
            arr = None
        if arr is None or (width is not None and arr.shape[1] != width):
            _diagnose(path, body, width, where)
            raise _err(path, f"{where}: unreadable numbers")         # pragma: no cover
    if rows is not None and arr.shape[0] != rows:
        if arr.shape[0] < rows:
            raise _err(path, f"truncated: the header declares {rows} {where} row(s) but the "
                             f"file has {arr.shape[0]}")
        raise _err(path, f"more data than the header declares: {arr.shape[0]} {where} rows, "
                         f"the header declares {rows}: the header does not describe the data")
    bad = ~np.isfinite(arr)
    if bad.sum() != words:
        # a finite-looking number that parsed to inf: find it for the message
        r, c = (int(v[0]) for v in np.nonzero(bad & _not_word_mask(body, arr.shape, bad)))
        raise _err(path, f"{where} row {r + 1}, value {c + 1}: a number out of range of a "
                         "double (a corrupt file)")
    return arr


def _not_word_mask(body: bytes, shape: tuple[int, int], bad: np.ndarray) -> np.ndarray:
    """Where a non-finite value does not come from a nan/inf word (slow; errors only)."""
    out = np.zeros(shape, dtype=bool)
    lines = _nonblank_lines(body)
    for r, c in zip(*np.nonzero(bad)):
        tok = lines[r].split()[c]
        out[r, c] = tok.lower().lstrip(b"+-") not in _WORDS
    return out


def _diagnose(path: Path, body: bytes, width: int | None, where: str) -> None:
    """Raise the precise error for a table that did not parse (the slow path)."""
    want = width
    k = 0
    for line in body.split(b"\n"):
        tok = line.split()
        if not tok:
            continue
        k += 1
        if want is None:
            want = len(tok)
        if len(tok) != want:
            raise _err(path, f"{where} row {k} has {len(tok)} value(s), "
                             + (f"the header declares {want}" if width is not None else
                                f"the first has {want}")
                             + f": a cut or corrupt file ({line.strip()[:60]!r})")
        for t in tok:
            if _bad_token(t):
                raise _err(path, f"{where} row {k}: {t[:30]!r} is not a number: a corrupt "
                                 "file")
    raise _err(path, f"{where}: the values could not be read as numbers")


def _as_type(path: Path, values: np.ndarray, code: str, what: str) -> np.ndarray:
    """float64 text values -> the field's type, refusing values the type cannot hold."""
    dt = np.dtype(code)
    if dt.kind == "f":
        if dt.itemsize == 8:
            return values
        with np.errstate(over="ignore"):
            out = values.astype(dt)
        over = np.isinf(out) & np.isfinite(values)
        if over.any():
            i = int(np.argmax(over.any(axis=-1) if over.ndim > 1 else over))
            raise _err(path, f"{what} row {i + 1}: a value too large for a 32-bit float "
                             "(a corrupt file)")
        return out
    info = np.iinfo(dt)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(values) & (values == np.floor(values)) & (values >= info.min) \
            & (values <= info.max)
    if not ok.all():
        flat = ok.reshape(ok.shape[0], -1).all(axis=1) if ok.ndim > 1 else ok
        i = int(np.argmin(flat))
        v = float(values[i] if values.ndim == 1 else values[i][~ok[i]][0])
        raise _err(path, f"{what} row {i + 1}: {v:g} is not an integer of type {dt.name} "
                         "(a corrupt file)")
    return values.astype(dt)


def _extra_bytes(path: Path, data: bytes | memoryview, need: int, what: str) -> None:
    """Refuse a binary file shorter than ``need`` or with more than padding after it."""
    size = len(data)
    if size < need:
        raise _err(path, f"truncated: the header declares {what} ({need} bytes with the "
                         f"header) but the file has {size} bytes")
    if size > need:
        tail = bytes(data[need:need + _MAX_PADDING + 1])
        if len(tail) > _MAX_PADDING or tail.strip(_PADDING):
            raise _err(path, f"the header declares {what} ({need} bytes with the header) but "
                             f"the file has {size} bytes: the header does not describe the data")


def _nonblank_lines(body: bytes) -> list[bytes]:
    """The lines of a text body (split at LF) that hold more than spaces, tabs and CRs."""
    return [ln for ln in body.split(b"\n") if ln.strip(_SPACE_CHARS)]


# --- PLY --------------------------------------------------------------------------------

@dataclass(frozen=True)
class PlyProperty:
    name: str
    dtype: str                  # numpy type code of the value (or of the list items)
    count_dtype: str | None     # numpy type code of a list's length; None for a scalar


@dataclass(frozen=True)
class PlyElement:
    name: str
    count: int
    properties: tuple[PlyProperty, ...]

    @property
    def has_lists(self) -> bool:
        return any(p.count_dtype is not None for p in self.properties)


@dataclass(frozen=True)
class PlyHeader:
    """What a PLY header declares. ``data_offset`` is the byte where the data begins."""

    format: str                 # "ascii", "binary_little_endian" or "binary_big_endian"
    elements: tuple[PlyElement, ...]
    data_offset: int

    def count(self, name: str) -> int:
        return next((e.count for e in self.elements if e.name == name), 0)

    def element(self, name: str) -> PlyElement | None:
        return next((e for e in self.elements if e.name == name), None)

    @property
    def n_vertices(self) -> int:
        return self.count("vertex")

    @property
    def n_faces(self) -> int:
        return self.count("face")


#: Vertex properties that must be scalars (they become positions, normals, colours).
_PLY_VECTORS = {"positions": ("x", "y", "z"), "normals": ("nx", "ny", "nz"),
                "colors": ("red", "green", "blue")}
_FACE_LISTS = ("vertex_indices", "vertex_index")


def read_ply_header(path: str | os.PathLike) -> PlyHeader:
    """Parse the header of a PLY file; raises CloudFileError when it is malformed."""
    path = Path(path)
    with _open(path) as f:
        head = f.read(_MAX_HEADER)
    return _parse_ply_header(path, head)


def _parse_ply_header(path: Path, head: bytes) -> PlyHeader:
    first = head.split(b"\n", 1)[0].rstrip(b"\r \t")
    if first != b"ply":
        raise _err(path, "not a PLY file (its first line is not 'ply')")
    m = re.search(rb"\nend_header[ \t\r]*\n", head)
    if m is None:
        raise _err(path, "the PLY header has no 'end_header' line (a cut or corrupt file)")
    text = head[:m.start()]
    if not text.isascii():
        raise _err(path, "the PLY header is not ASCII text (a corrupt file)")
    lines = text.decode("ascii").split("\n")
    fmt = None
    elements: list[tuple[str, int, list[PlyProperty]]] = []
    for k, line in enumerate(lines[1:], start=2):
        tok = [t.decode("ascii") for t in line.encode("ascii").split()]
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        bad = _err(path, f"PLY header line {k} is malformed: {line.strip()[:60]!r}")
        if tok[0] == "format":
            if fmt is not None or len(tok) != 3 or tok[2] != "1.0" or tok[1] not in (
                    "ascii", "binary_little_endian", "binary_big_endian"):
                raise bad
            fmt = tok[1]
        elif tok[0] == "element":
            if len(tok) != 3 or not tok[2].isdigit() or not tok[2].isascii():
                raise bad
            if any(e[0] == tok[1] for e in elements):
                raise _err(path, f"the PLY header declares the element {tok[1]!r} twice")
            elements.append((tok[1], int(tok[2]), []))
        elif tok[0] == "property":
            if not elements:
                raise bad
            if len(tok) == 5 and tok[1] == "list":
                if tok[2] not in _PLY_TYPES or tok[3] not in _PLY_TYPES \
                        or _PLY_TYPES[tok[2]][0] == "f":
                    raise bad
                prop = PlyProperty(tok[4], _PLY_TYPES[tok[3]], _PLY_TYPES[tok[2]])
            elif len(tok) == 3 and tok[1] in _PLY_TYPES:
                prop = PlyProperty(tok[2], _PLY_TYPES[tok[1]], None)
            else:
                raise bad
            props = elements[-1][2]
            if any(p.name == prop.name for p in props):
                raise _err(path, f"the PLY element {elements[-1][0]!r} declares the property "
                                 f"{prop.name!r} twice")
            props.append(prop)
        else:
            raise bad
    for name, count, props in elements:
        if count and not props:
            raise _err(path, f"the PLY element {name!r} declares {count} rows but no "
                             "properties")
    if fmt is None:
        raise _err(path, "the PLY header has no 'format' line")
    els = tuple(PlyElement(n, c, tuple(p)) for n, c, p in elements)
    vertex = next((e for e in els if e.name == "vertex"), None)
    if vertex is None:
        raise _err(path, "the PLY header declares no 'vertex' element")
    names = {p.name: p for p in vertex.properties}
    if not {"x", "y", "z"} <= set(names):
        raise _err(path, f"the PLY vertex element has no x, y, z properties (it has "
                         f"{sorted(names)})")
    for group in _PLY_VECTORS.values():
        for n in group:
            if n in names and names[n].count_dtype is not None:
                raise _err(path, f"the PLY vertex property {n!r} is a list; a coordinate, "
                                 "normal or colour must be a scalar property")
    return PlyHeader(fmt, els, m.end())


def _ply_scalar_dtype(e: PlyElement, endian: str) -> np.dtype:
    return np.dtype([(p.name, endian + p.dtype) for p in e.properties])


def _ply_binary(path: Path, data: bytes, hdr: PlyHeader
                ) -> dict[str, tuple[np.ndarray, dict[str, list | np.ndarray]]]:
    """Each element's scalar properties (a structured array, native byte order) and its
    list properties (an (count, k) array when every list has k items, else a list)."""
    endian = "<" if hdr.format == "binary_little_endian" else ">"
    pos = hdr.data_offset
    out = {}
    for e in hdr.elements:
        scal = [p for p in e.properties if p.count_dtype is None]
        if not e.has_lists:
            dt = _ply_scalar_dtype(e, endian)
            need = pos + e.count * dt.itemsize
            if need > len(data):
                _extra_bytes(path, data, _ply_size_guess(hdr, e, need), _ply_what(hdr))
            arr = np.frombuffer(data, dt, e.count, pos) if e.count else np.empty(0, dt)
            out[e.name] = (_native(arr, scal) if endian != _NATIVE else arr, {})
            pos = need
        else:
            arr, lists, pos = _ply_binary_lists(path, data, pos, e, endian, hdr)
            out[e.name] = (arr, lists)
    _extra_bytes(path, data, pos, _ply_what(hdr))
    return out


_NATIVE = "<" if np.little_endian else ">"


def _ply_what(hdr: PlyHeader) -> str:
    return ", ".join(_plural(e.count, e.name) for e in hdr.elements)


def _ply_size_guess(hdr: PlyHeader, upto: PlyElement, need: int) -> int:
    """The byte count the header declares, for the message of a truncated file."""
    after = False
    for e in hdr.elements:
        if after and not e.has_lists:
            need += e.count * sum(np.dtype(p.dtype).itemsize for p in e.properties)
        after = after or e is upto
    return need


def _native(arr: np.ndarray, props: list[PlyProperty]) -> np.ndarray:
    """A copy of the scalar fields of ``arr`` in native byte order."""
    dt = np.dtype([(p.name, p.dtype) for p in props])
    out = np.empty(arr.shape[0], dt)
    for p in props:
        out[p.name] = arr[p.name]
    return out


def _ply_binary_lists(path: Path, data: bytes, pos: int, e: PlyElement, endian: str,
                      hdr: PlyHeader) -> tuple[np.ndarray, dict, int]:
    scal = [p for p in e.properties if p.count_dtype is None]
    lists: dict[str, Any] = {}
    if e.count == 0:
        return np.empty(0, np.dtype([(p.name, p.dtype) for p in scal])), \
            {p.name: np.empty((0, 0), p.dtype) for p in e.properties if p.count_dtype}, pos
    # fast path: every list of the element as long as the first row's (all triangles)
    fields, off, ok = [], pos, True
    for p in e.properties:
        if p.count_dtype is None:
            fields.append((p.name, endian + p.dtype))
            off += np.dtype(p.dtype).itemsize
            continue
        cd = np.dtype(endian + p.count_dtype)
        if off + cd.itemsize > len(data):
            ok = False
            break
        k = int(np.frombuffer(data, cd, 1, off)[0])
        if k < 0:
            ok = False
            break
        fields.append(("#n " + p.name, cd))
        fields.append(("#v " + p.name, np.dtype(endian + p.dtype), (k,)) if k else
                      ("#v " + p.name, np.dtype(endian + p.dtype), (0,)))
        off += cd.itemsize + k * np.dtype(p.dtype).itemsize
    if ok:
        dt = np.dtype(fields)
        if pos + e.count * dt.itemsize <= len(data):
            arr = np.frombuffer(data, dt, e.count, pos)
            same = all((arr["#n " + p.name] == arr["#v " + p.name].shape[1]).all()
                       for p in e.properties if p.count_dtype is not None)
            if same:
                for p in e.properties:
                    if p.count_dtype is not None:
                        lists[p.name] = arr["#v " + p.name].astype(p.dtype)
                return _native(arr, scal), lists, pos + e.count * dt.itemsize
    # mixed list lengths: walk the rows (slow, but rare)
    least = sum(np.dtype(p.count_dtype or p.dtype).itemsize for p in e.properties)
    if pos + e.count * least > len(data):
        _extra_bytes(path, data, pos + e.count * least, _ply_what(hdr))
    sdt = np.dtype([(p.name, p.dtype) for p in scal])
    rows = np.empty(e.count, sdt)
    for p in e.properties:
        if p.count_dtype is not None:
            lists[p.name] = []
    for r in range(e.count):
        for p in e.properties:
            dt = np.dtype(endian + p.dtype)
            if p.count_dtype is None:
                if pos + dt.itemsize > len(data):
                    _extra_bytes(path, data, pos + dt.itemsize, _ply_what(hdr))
                rows[p.name][r] = np.frombuffer(data, dt, 1, pos)[0]
                pos += dt.itemsize
                continue
            cd = np.dtype(endian + p.count_dtype)
            if pos + cd.itemsize > len(data):
                _extra_bytes(path, data, pos + cd.itemsize, _ply_what(hdr))
            k = int(np.frombuffer(data, cd, 1, pos)[0])
            if k < 0:
                raise _err(path, f"{e.name} {r}: a negative list length ({k}): a corrupt file")
            pos += cd.itemsize
            if pos + k * dt.itemsize > len(data):
                _extra_bytes(path, data, pos + k * dt.itemsize, _ply_what(hdr))
            lists[p.name].append(np.frombuffer(data, dt, k, pos).astype(p.dtype))
            pos += k * dt.itemsize
    return rows, lists, pos


def _ply_ascii(path: Path, data: bytes, hdr: PlyHeader
               ) -> dict[str, tuple[np.ndarray, dict[str, list | np.ndarray]]]:
    body = data[hdr.data_offset:]
    out = {}
    if len(hdr.elements) == 1 and not hdr.elements[0].has_lists:
        e = hdr.elements[0]
        vals = _table(path, body, e.count, len(e.properties), e.name)
        out[e.name] = (_typed_rows(path, vals, e), {})
        return out
    if b"\r" in body:
        body = body.replace(b"\r", b" ")
    _check_chars(path, body, "data")
    lines = _nonblank_lines(body)
    at = 0
    for e in hdr.elements:
        mine = lines[at:at + e.count]
        if len(mine) < e.count:
            raise _err(path, f"truncated: the header declares {_plural(e.count, e.name)} "
                             f"but the file ends after {len(mine)}")
        at += e.count
        if not e.has_lists:
            vals = _table(path, b"\n".join(mine), e.count, len(e.properties), e.name)
            out[e.name] = (_typed_rows(path, vals, e), {})
        else:
            out[e.name] = _ply_ascii_lists(path, mine, e)
    if at < len(lines):
        raise _err(path, "more data than the header declares: the header does not describe "
                         f"the data (first extra line {lines[at].strip()[:60]!r})")
    return out


def _typed_rows(path: Path, vals: np.ndarray, e: PlyElement,
                props: list[PlyProperty] | None = None) -> np.ndarray:
    props = [p for p in e.properties if p.count_dtype is None] if props is None else props
    arr = np.empty(vals.shape[0], np.dtype([(p.name, p.dtype) for p in props]))
    for j, p in enumerate(props):
        arr[p.name] = _as_type(path, vals[:, j], p.dtype, f"{e.name} {p.name!r}")
    return arr


def _ply_ascii_lists(path: Path, lines: list[bytes], e: PlyElement
                     ) -> tuple[np.ndarray, dict]:
    scal = [p for p in e.properties if p.count_dtype is None]
    # fast path: one list property whose rows all have the first row's length
    if len([p for p in e.properties if p.count_dtype]) == 1 and lines:
        width = len(lines[0].split())
        try:
            vals = _table(path, b"\n".join(lines), len(lines), width, e.name)
        except CloudFileError:
            vals = None
        if vals is not None:
            li = next(i for i, p in enumerate(e.properties) if p.count_dtype)
            k = width - len(e.properties)             # the list's length on every row
            if k >= 0 and (vals[:, li] == k).all():
                cols = list(range(li)) + list(range(li + 1 + k, width))
                rows = _typed_rows(path, vals[:, cols], e, scal)
                p = e.properties[li]
                _as_type(path, vals[:, li], p.count_dtype, f"{e.name} list length")
                lst = _as_type(path, vals[:, li + 1:li + 1 + k], p.dtype, f"{e.name} {p.name!r}")
                return rows, {p.name: lst}
    # the general path: a row at a time
    rows = np.empty(len(lines), np.dtype([(p.name, p.dtype) for p in scal]))
    lists: dict[str, list] = {p.name: [] for p in e.properties if p.count_dtype}
    for r, line in enumerate(lines):
        tok = line.split()
        i = 0
        for p in e.properties:
            if p.count_dtype is None:
                if i >= len(tok):
                    raise _err(path, f"{e.name} {r}: fewer values than the header declares: "
                                     f"a cut or corrupt file ({line.strip()[:60]!r})")
                rows[p.name][r] = _one(path, tok[i], p.dtype, f"{e.name} {r}")
                i += 1
                continue
            k = int(_one(path, tok[i], p.count_dtype, f"{e.name} {r} list length")) \
                if i < len(tok) else -1
            if k < 0 or i + 1 + k > len(tok):
                raise _err(path, f"{e.name} {r}: fewer values than the header declares: "
                                 f"a cut or corrupt file ({line.strip()[:60]!r})")
            lists[p.name].append(np.array([_one(path, t, p.dtype, f"{e.name} {r}")
                                           for t in tok[i + 1:i + 1 + k]], dtype=p.dtype))
            i += 1 + k
        if i != len(tok):
            raise _err(path, f"{e.name} {r} has {len(tok)} value(s), the header declares "
                             f"{i}: a cut or corrupt file ({line.strip()[:60]!r})")
    return rows, lists


def _one(path: Path, tok: bytes, code: str, where: str) -> float | int:
    """One text value of type ``code`` (the slow path's parse, with the same rules)."""
    if _bad_token(tok):
        raise _err(path, f"{where}: {tok[:30]!r} is not a number: a corrupt file")
    v = float(tok)
    if np.isinf(v) and tok.lower().lstrip(b"+-") not in _WORDS:
        raise _err(path, f"{where}: {tok[:30]!r} is out of range of a double")
    return _as_type(path, np.array([v]), code, where)[0]


def _read_ply(path: Path, data: bytes) -> tuple[PlyHeader, dict]:
    hdr = _parse_ply_header(path, data[:_MAX_HEADER])
    if hdr.format == "ascii":
        return hdr, _ply_ascii(path, data, hdr)
    return hdr, _ply_binary(path, data, hdr)


def _vector(arr: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """(n, 3) from three fields: the fields' type when they share one (float64 when not,
    and for integer coordinates)."""
    types = {arr.dtype[n].newbyteorder("=") for n in names}
    out = np.empty((arr.shape[0], len(names)),
                   types.pop() if len(types) == 1 else np.dtype(np.float64))
    for j, n in enumerate(names):
        out[:, j] = arr[n]
    return out


def _ply_cloud(path: Path, hdr: PlyHeader, parsed: dict) -> CloudArrays:
    vertex = hdr.element("vertex")
    assert vertex is not None
    rows, lists = parsed["vertex"]
    for name in lists:
        warnings.warn(f"{path}: the vertex list property {name!r} is not read (a point "
                      "cloud's attributes are scalars)", CloudFileWarning, stacklevel=4)
    names = set(rows.dtype.names or ())
    pos = _vector(rows, _PLY_VECTORS["positions"])
    if pos.dtype.kind != "f":
        pos = pos.astype(np.float64)
    used = set(_PLY_VECTORS["positions"])
    out: dict[str, Any] = {}
    for key in ("normals", "colors"):
        group = _PLY_VECTORS[key]
        if set(group) <= names:
            v = _vector(rows, group)
            if key == "normals" and v.dtype.kind != "f":
                v = v.astype(np.float64)
            out[key] = v
            used |= set(group)
    attrs = {n: np.ascontiguousarray(rows[n]).reshape(-1, 1) for n in rows.dtype.names
             if n not in used}
    return CloudArrays(pos, out.get("normals"), out.get("colors"), _fold_copies(attrs))


def _fold_copies(attrs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Drop the copies this library writes: ``scalar_<name>`` (CloudCompare) and
    ``quality`` (MeshLab) where they repeat ``<name>`` / ``confidence`` bit for bit."""
    def same(a: np.ndarray, b: np.ndarray | None) -> bool:
        return b is not None and a.dtype == b.dtype and a.tobytes() == b.tobytes()

    return {k: v for k, v in attrs.items()
            if not ((k.startswith(_COPY_PREFIX) and same(v, attrs.get(k[len(_COPY_PREFIX):])))
                    or (k == "quality" and same(v, attrs.get("confidence"))))}


def _ply_faces(path: Path, hdr: PlyHeader, parsed: dict) -> np.ndarray:
    """(t, 3) int64 triangles of the face element (polygons as fans)."""
    face = hdr.element("face")
    if face is None or face.count == 0:
        return np.empty((0, 3), np.int64)
    _, lists = parsed["face"]
    name = next((n for n in _FACE_LISTS if n in lists), None)
    if name is None:
        raise _err(path, "the PLY face element has no 'vertex_indices' list property")
    item = next(p for p in face.properties if p.name == name).dtype
    if item[0] == "f":
        raise _err(path, f"the PLY face property {name!r} holds floats, not vertex indices")
    return _fans(path, lists[name], hdr.n_vertices, "face")


def _fans(path: Path, polys: list | np.ndarray, nv: int, what: str) -> np.ndarray:
    if isinstance(polys, np.ndarray):
        groups = {polys.shape[1]: (np.arange(polys.shape[0]), polys.astype(np.int64))}
    else:
        groups = {}
        by_len: dict[int, list[int]] = {}
        for i, p in enumerate(polys):
            by_len.setdefault(len(p), []).append(i)
        for k, idx in by_len.items():
            groups[k] = (np.array(idx), np.array([polys[i] for i in idx], np.int64)
                         .reshape(len(idx), k))
    tris = []
    for k, (idx, p) in groups.items():
        if k == 0:
            continue
        if p.min() < 0 or p.max() >= nv:
            bad = idx[int(np.argmax(((p < 0) | (p >= nv)).any(axis=1)))]
            raise _err(path, f"{what} {bad} has a vertex index outside the {nv} vertices")
        if k < 3:
            continue                     # an edge or a point: no surface
        j = np.arange(1, k - 1)
        t = np.stack([np.repeat(p[:, :1], k - 2, axis=1), p[:, j], p[:, j + 1]], axis=2)
        tris.append((np.repeat(idx, k - 2), t.reshape(-1, 3)))
    if not tris:
        return np.empty((0, 3), np.int64)
    order = np.argsort(np.concatenate([o for o, _ in tris]), kind="stable")
    return np.concatenate([t for _, t in tris])[order]


# --- PCD --------------------------------------------------------------------------------

_PCD_KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT",
             "POINTS", "DATA")


@dataclass(frozen=True)
class _PcdHeader:
    names: list[str]
    codes: list[str]            # numpy type codes
    counts: list[int]
    points: int
    kind: str
    data_offset: int

    @property
    def row_bytes(self) -> int:
        return sum(np.dtype(c).itemsize * k for c, k in zip(self.codes, self.counts))


def _parse_pcd_header(path: Path, data: bytes) -> _PcdHeader:
    head = data[:_MAX_HEADER]
    keys: dict[str, list[str]] = {}
    pos = 0
    while True:
        end = head.find(b"\n", pos)
        if end < 0:
            raise _err(path, "the PCD header has no DATA line (not a PCD file, or a cut one)")
        raw, pos = head[pos:end], end + 1
        if not raw.isascii():
            raise _err(path, "the PCD header is not ASCII text (a corrupt file)")
        line = raw.decode("ascii")
        tok = [t.decode("ascii") for t in raw.split()]
        if not tok or tok[0].startswith("#"):
            continue
        key = tok[0].upper()
        if key not in _PCD_KEYS:
            raise _err(path, f"the PCD header has an unknown line {line.strip()[:60]!r}")
        if key in keys:
            raise _err(path, f"the PCD header has two {key} lines")
        keys[key] = tok[1:]
        if key == "DATA":
            break
    bad = _err(path, "the PCD header lacks or garbles FIELDS, SIZE, TYPE, COUNT, WIDTH, "
                     "HEIGHT or POINTS")
    try:
        names = keys["FIELDS"]
        size = [_pcd_int(s) for s in keys["SIZE"]]
        types = keys["TYPE"]
        count = [_pcd_int(s) for s in keys["COUNT"]] if "COUNT" in keys else [1] * len(names)
        width = _pcd_int(_single(keys["WIDTH"]))
        height = _pcd_int(_single(keys["HEIGHT"])) if "HEIGHT" in keys else 1
        points = _pcd_int(_single(keys["POINTS"])) if "POINTS" in keys else width * height
    except (KeyError, ValueError):
        raise bad from None
    if len(keys["DATA"]) != 1:
        raise bad
    kind = keys["DATA"][0].lower()
    if not names or not (len(names) == len(size) == len(types) == len(count)):
        raise _err(path, f"the PCD header is inconsistent: {len(names)} FIELDS, {len(size)} "
                         f"SIZE, {len(types)} TYPE, {len(count)} COUNT")
    if points != width * height:
        raise _err(path, f"the PCD header declares POINTS {points} but WIDTH x HEIGHT = "
                         f"{width} x {height}")
    codes = []
    for n, s, t, c in zip(names, size, types, count):
        sizes = {"F": (4, 8), "I": (1, 2, 4, 8), "U": (1, 2, 4, 8)}.get(t)
        if sizes is None or s not in sizes or c < 1:
            raise _err(path, f"the PCD field {n!r} has TYPE {t} SIZE {s} COUNT {c} (expected "
                             "TYPE F with SIZE 4 or 8, or I/U with SIZE 1, 2, 4 or 8, COUNT >= 1)")
        codes.append({"F": "f", "I": "i", "U": "u"}[t] + str(s))
    real = [n for n in names if n != "_"]
    dup = sorted({n for n in real if real.count(n) > 1})
    if dup:
        raise _err(path, f"the PCD header declares the field {dup[0]!r} twice")
    if not {"x", "y", "z"} <= set(real):
        raise _err(path, f"the PCD file has no x, y, z fields (it has {names})")
    for n in ("x", "y", "z", "normal_x", "normal_y", "normal_z"):
        if n in names and count[names.index(n)] != 1:
            raise _err(path, f"the PCD field {n!r} has COUNT {count[names.index(n)]}, not 1")
    if kind not in ("ascii", "binary", "binary_compressed"):
        raise _err(path, f"unknown PCD DATA type {kind!r} (expected ascii, binary or "
                         "binary_compressed)")
    return _PcdHeader(names, codes, count, points, kind, pos)


def _single(v: list[str]) -> str:
    if len(v) != 1:
        raise ValueError(v)
    return v[0]


def _pcd_int(s: str) -> int:
    if not (s.isascii() and s.isdigit()):
        raise ValueError(s)
    return int(s)


def _read_pcd(path: Path, data: bytes) -> CloudArrays:
    hdr = _parse_pcd_header(path, data)
    n = hdr.points
    what = _plural(n, "point")
    cols: dict[str, np.ndarray] = {}
    if hdr.kind == "ascii":
        width = sum(hdr.counts)
        vals = _table(path, data[hdr.data_offset:], n, width, "point")
        j = 0
        for name, code, k in zip(hdr.names, hdr.codes, hdr.counts):
            v = vals[:, j:j + k]
            j += k
            if name == "_":
                _as_type(path, v, code, "point padding")    # checked, not returned
                continue
            if name in ("rgb", "rgba") and code == "f4" and k == 1:
                cols[name] = _as_type(path, v, "f4", f"point {name!r}").view(np.uint32)
            elif code in ("i8", "u8"):
                # a double holds 53 bits: 64-bit integers are parsed as integers
                cols[name] = _int64_columns(path, data[hdr.data_offset:], j - k, k, code,
                                            name)
            else:
                cols[name] = _as_type(path, v, code, f"point {name!r}")
    elif hdr.kind == "binary":
        dt = np.dtype([(f"f{i}", "<" + c, (k,)) for i, (c, k) in
                       enumerate(zip(hdr.codes, hdr.counts))])
        need = hdr.data_offset + n * dt.itemsize
        _extra_bytes(path, data, need, what)
        arr = np.frombuffer(data, dt, n, hdr.data_offset) if n else np.empty(0, dt)
        for i, name in enumerate(hdr.names):
            if name != "_":
                cols[name] = arr[f"f{i}"].astype(hdr.codes[i]).reshape(n, hdr.counts[i])
    else:
        off = hdr.data_offset
        if len(data) < off + 8:
            raise _err(path, "truncated: the compressed PCD data has no size words")
        comp, raw = (int(v) for v in np.frombuffer(data, "<u4", 2, off))
        if raw != n * hdr.row_bytes:
            raise _err(path, f"the compressed PCD data unpacks to {raw} bytes but {what} "
                             f"need {n * hdr.row_bytes}")
        _extra_bytes(path, data, off + 8 + comp, what)
        if raw > 90 * comp + 64:          # LZF packs at most 264 bytes into 3
            raise _err(path, f"the compressed PCD data ({comp} bytes) cannot unpack to the "
                             f"{raw} bytes its header declares: a corrupt file")
        plain = _lzf_decompress(data[off + 8:off + 8 + comp], raw) if raw else b""
        if plain is None:
            raise _err(path, "the compressed PCD data is corrupt (it does not unpack to the "
                             f"{raw} bytes its header declares)")
        at = 0
        for name, code, k in zip(hdr.names, hdr.codes, hdr.counts):
            size = n * k * np.dtype(code).itemsize
            if name != "_":
                cols[name] = np.frombuffer(plain, "<" + code, n * k, at).astype(code) \
                    .reshape(n, k)
            at += size
    return _pcd_cloud(cols)


def _int64_columns(path: Path, body: bytes, start: int, k: int, code: str,
                   name: str) -> np.ndarray:
    """Columns ``start:start + k`` of a text table as exact 64-bit integers (slow: only
    for I 8 / U 8 fields)."""
    info = np.iinfo(code)
    out = []
    for r, line in enumerate(_nonblank_lines(body.replace(b"\r", b" "))):
        row = []
        for tok in line.split()[start:start + k]:
            if re.fullmatch(rb"[+-]?[0-9]+", tok):
                v = int(tok)
            else:
                f = float(_as_type(path, np.array([float(tok)]), "f8", "")[0])
                if not (np.isfinite(f) and f == int(f) and abs(f) <= 2.0 ** 53):
                    raise _err(path, f"point {name!r} row {r + 1}: {tok[:30]!r} is not an "
                                     f"integer of type {np.dtype(code).name} (a corrupt file)")
                v = int(f)
            if not info.min <= v <= info.max:
                raise _err(path, f"point {name!r} row {r + 1}: {tok[:30]!r} is not an integer "
                                 f"of type {np.dtype(code).name} (a corrupt file)")
            row.append(v)
        out.append(row)
    return np.array(out, dtype=code).reshape(-1, k)


def _pcd_cloud(cols: dict[str, np.ndarray]) -> CloudArrays:
    def vec(names: tuple[str, ...]) -> np.ndarray:
        types = {cols[c].dtype for c in names}
        dt = types.pop() if len(types) == 1 and next(iter(types)).kind == "f" else np.float64
        return np.concatenate([cols[c] for c in names], axis=1).astype(dt, copy=False)

    used = {"x", "y", "z"}
    pos = vec(("x", "y", "z"))
    nrm = None
    if {"normal_x", "normal_y", "normal_z"} <= set(cols):
        nrm = vec(("normal_x", "normal_y", "normal_z"))
        used |= {"normal_x", "normal_y", "normal_z"}
    col = None
    for key in ("rgb", "rgba"):
        v = cols.get(key)
        if v is not None and v.shape[1] == 1 and v.dtype.itemsize == 4:
            packed = np.ascontiguousarray(v[:, 0]).view(np.uint32)
            col = np.stack([(packed >> 16) & 255, (packed >> 8) & 255, packed & 255],
                           axis=1).astype(np.uint8)
            used.add(key)
            break
    attrs = {k: np.ascontiguousarray(v) for k, v in cols.items() if k not in used}
    return CloudArrays(pos, nrm, col, _fold_copies(attrs))


def _lzf_decompress(src: bytes, size: int) -> bytes | None:
    """LZF (liblzf, as PCL's binary_compressed uses it); None when ``src`` is corrupt or
    does not unpack to exactly ``size`` bytes."""
    out = bytearray(size)
    i = o = 0
    n = len(src)
    while i < n:
        ctrl = src[i]
        i += 1
        if ctrl < 32:                                   # a run of ctrl + 1 literal bytes
            k = ctrl + 1
            if i + k > n or o + k > size:
                return None
            out[o:o + k] = src[i:i + k]
            i += k
            o += k
            continue
        k = ctrl >> 5                                   # a back reference
        if k == 7:
            if i >= n:
                return None
            k += src[i]
            i += 1
        if i >= n:
            return None
        ref = o - ((ctrl & 0x1F) << 8) - src[i] - 1
        i += 1
        k += 2
        if ref < 0 or o + k > size:
            return None
        dist = o - ref
        if dist >= k:
            out[o:o + k] = out[ref:ref + k]
        else:                                           # overlapping: a repeated pattern
            out[o:o + k] = (bytes(out[ref:o]) * (k // dist + 1))[:k]
        o += k
    return bytes(out) if o == size else None


# --- text formats: .xyz .xyzn .xyzrgb .pts -------------------------------------------------

def _read_text(path: Path, data: bytes) -> CloudArrays:
    suffix = path.suffix.lower()
    want = _TEXT_COLUMNS[suffix]
    body = data.replace(b"\r", b" ") if b"\r" in data else data
    _check_chars(path, body, "line")
    declared = None
    if suffix == ".pts":
        start = 0
        while True:                      # the first nonblank line: a count, or a point
            end = body.find(b"\n", start)
            line = body[start:] if end < 0 else body[start:end]
            if line.strip(_SPACE_CHARS) or end < 0:
                break
            start = end + 1
        tok = line.split()
        if len(tok) == 1:
            if not (tok[0].isdigit() and tok[0].isascii()):
                raise _err(path, f"the first line of a .pts file should be the point count, "
                                 f"got {line.strip()[:60]!r}")
            declared = int(tok[0])
            body = b"" if end < 0 else body[end + 1:]
    vals = _table(path, body, None, None, "point")
    n, width = vals.shape
    if n == 0:
        raise _err(path, "the file holds no points")
    if width < want or (suffix == ".pts" and width not in (3, 4, 6, 7)):
        raise _err(path, f"the first point has {width} value(s); a {suffix} file has "
                         + ("3, 4, 6 or 7" if suffix == ".pts" else f"{want} or more"))
    if declared is not None and declared != n:
        raise _err(path, f"the first line declares {declared} points but the file has {n}")
    pos = vals[:, :3].copy()
    nrm = col = None
    attrs: dict[str, np.ndarray] = {}
    if suffix == ".xyzn":
        nrm = vals[:, 3:6].copy()
    elif suffix == ".xyzrgb":
        col = vals[:, 3:6].copy()
    elif suffix == ".pts":
        if width in (4, 7):
            attrs["intensity"] = vals[:, 3:4].copy()
        if width in (6, 7):
            col = _as_type(path, vals[:, width - 3:], "u1", "colour")
    return CloudArrays(pos, nrm, col, attrs)


# --- meshes ---------------------------------------------------------------------------

def _read_stl(path: Path, data: bytes) -> MeshArrays:
    if len(data) >= 84:
        n = int(np.frombuffer(data, "<u4", 1, 80)[0])
        if len(data) == 84 + 50 * n:
            dt = np.dtype([("normal", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
            arr = np.frombuffer(data, dt, n, 84)
            v = arr["v"].reshape(-1, 3).astype(np.float64)
            return MeshArrays(v, np.arange(3 * n, dtype=np.int64).reshape(n, 3))
    if not data.lstrip().lower().startswith(b"solid"):
        n_txt = (f"{int(np.frombuffer(data, '<u4', 1, 80)[0])} triangle(s) = "
                 f"{84 + 50 * int(np.frombuffer(data, '<u4', 1, 80)[0])} bytes"
                 if len(data) >= 84 else "no header")
        raise _err(path, f"a corrupt or cut binary STL: its header declares {n_txt}, the file "
                         f"has {len(data)} bytes")
    lines = [ln.split() for ln in _nonblank_lines(data.replace(b"\r", b" "))]
    facets = sum(1 for t in lines if t[0].lower() == b"facet")
    verts = [t for t in lines if t[0].lower() == b"vertex"]
    if not any(t[0].lower() == b"endsolid" for t in lines):
        raise _err(path, "an ASCII STL without 'endsolid': a cut file")
    if len(verts) != 3 * facets:
        raise _err(path, f"an ASCII STL with {facets} facet(s) but {len(verts)} vertices")
    for k, t in enumerate(verts):
        if len(t) != 4:
            raise _err(path, f"STL vertex {k} has {len(t) - 1} coordinate(s), not 3")
    v = _table(path, b"\n".join(b" ".join(t[1:]) for t in verts), len(verts), 3,
               "STL vertex") if verts else np.empty((0, 3))
    return MeshArrays(v, np.arange(len(verts), dtype=np.int64).reshape(-1, 3))


def _read_obj(path: Path, data: bytes) -> MeshArrays:
    v_lines, vn_lines, faces = [], [], []
    body = data.replace(b"\r", b" ") if b"\r" in data else data
    for k, line in enumerate(body.split(b"\n"), start=1):
        line = line.split(b"#", 1)[0]
        tok = line.split()
        if not tok:
            continue
        if tok[0] == b"v":
            if len(tok) not in (4, 5, 7):
                raise _err(path, f"line {k}: a vertex with {len(tok) - 1} value(s) (3, 4 or 6 "
                                 "expected): a cut or corrupt file")
            v_lines.append((k, tok[1:]))
        elif tok[0] == b"vn":
            if len(tok) != 4:
                raise _err(path, f"line {k}: a normal with {len(tok) - 1} value(s), not 3")
            vn_lines.append(b" ".join(tok[1:]))
        elif tok[0] == b"f":
            faces.append((k, len(v_lines), len(vn_lines), tok[1:]))
    widths = {len(t) for _, t in v_lines}
    if len(widths) > 1:
        k, t = next((k, t) for k, t in v_lines if len(t) != len(v_lines[0][1]))
        raise _err(path, f"line {k}: a vertex with {len(t)} value(s), the first has "
                         f"{len(v_lines[0][1])}")
    width = widths.pop() if widths else 3
    vals = _table(path, b"\n".join(b" ".join(t) for _, t in v_lines), len(v_lines), width,
                  "OBJ vertex") if v_lines else np.empty((0, 3))
    nv = vals.shape[0]
    vn = _table(path, b"\n".join(vn_lines), len(vn_lines), 3, "OBJ normal") if vn_lines \
        else np.empty((0, 3))
    polys, corner_normals = [], []
    for k, at_v, at_n, toks in faces:
        idx, nidx = [], []
        for t in toks:
            parts = t.split(b"/")
            i = _obj_index(path, parts[0], at_v, nv, k, "vertex")
            idx.append(i)
            if len(parts) == 3 and parts[2]:
                nidx.append((i, _obj_index(path, parts[2], at_n, vn.shape[0], k, "normal")))
        polys.append(idx)
        corner_normals.extend(nidx)
    tris = _fans(path, polys, nv, "OBJ face")
    normals = None
    if corner_normals:
        normals = np.full((nv, 3), np.nan)
        ci = np.array(corner_normals, np.int64)
        normals[ci[:, 0]] = vn[ci[:, 1]]
        if np.isnan(normals).any():
            normals = None                  # some vertices have no normal: use the facets'
    colors = vals[:, 3:6].copy() if width == 6 else None
    return MeshArrays(vals[:, :3].copy(), tris, normals, colors)


def _obj_index(path: Path, tok: bytes, defined: int, total: int, line: int, what: str) -> int:
    if not re.fullmatch(rb"[+-]?[0-9]+", tok):
        raise _err(path, f"line {line}: {tok[:20]!r} is not a {what} index")
    i = int(tok)
    i = i - 1 if i > 0 else defined + i
    if i < 0 or i >= total or int(tok) == 0:
        raise _err(path, f"line {line}: the {what} index {int(tok)} is outside the {total} "
                         f"{what}(s)")
    return i


def _read_off(path: Path, data: bytes) -> MeshArrays:
    body = data.replace(b"\r", b" ") if b"\r" in data else data
    lines = [ln for ln in (ln.split(b"#", 1)[0] for ln in body.split(b"\n")) if ln.strip()]
    first = lines[0].split() if lines else []
    kw = first[0].upper() if first else b""
    if kw not in (b"OFF", b"COFF", b"NOFF", b"CNOFF", b"NCOFF"):
        raise _err(path, "not an OFF file (the first line is not 'OFF', 'COFF', 'NOFF' or "
                         "'CNOFF')")
    counts = first[1:] if len(first) > 1 else (lines[1].split() if len(lines) > 1 else [])
    body_lines = lines[1:] if len(first) > 1 else lines[2:]
    if len(counts) not in (2, 3) or not all(c.isdigit() for c in counts):
        raise _err(path, "the OFF counts line (vertices faces edges) is missing or garbled")
    nv, nf = int(counts[0]), int(counts[1])
    if len(body_lines) < nv + nf:
        raise _err(path, f"truncated: the header declares {nv} vertices and {nf} faces but the "
                         f"file has {len(body_lines)} data line(s)")
    if len(body_lines) > nv + nf:
        raise _err(path, f"more data than the header declares ({nv} vertices and {nf} faces, "
                         f"{len(body_lines)} data lines)")
    nn = 3 if b"N" in kw else 0
    vals = _table(path, b"\n".join(body_lines[:nv]), nv, None, "OFF vertex") if nv \
        else np.empty((0, 3))
    width = vals.shape[1]
    if width < 3 + nn or (b"C" in kw and width not in (3 + nn + 3, 3 + nn + 4)) or \
            (b"C" not in kw and width != 3 + nn):
        raise _err(path, f"an {kw.decode()} vertex has {width} value(s)")
    polys = []
    for k, line in enumerate(body_lines[nv:]):
        tok = line.split()
        if not tok[0].isdigit() or len(tok) < 1 + int(tok[0]) or not all(
                t.isdigit() for t in tok[1:1 + int(tok[0])]):
            raise _err(path, f"OFF face {k} is cut or garbled: {line.strip()[:60]!r}")
        polys.append([int(t) for t in tok[1:1 + int(tok[0])]])
    tris = _fans(path, polys, nv, "OFF face")
    normals = vals[:, 3:6].copy() if nn else None
    colors = None
    if b"C" in kw:
        c = vals[:, 3 + nn:6 + nn]
        colors = c / 255.0 if (c > 1).any() else c.copy()
    return MeshArrays(vals[:, :3].copy(), tris, normals, colors)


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
        from .io_scanners import read_scan
        out = read_scan(path)
        if len(out) == 0 and not allow_empty:
            raise _err(path, "the file holds no points")
        return out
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
    from .open3d_adapter import import_open3d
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
    from .open3d_adapter import import_open3d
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


def sample_surface(vertices: np.ndarray, triangles: np.ndarray, n: int, *, seed: int = 0,
                   vertex_normals: np.ndarray | None = None,
                   vertex_colors: np.ndarray | None = None
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Points uniform by area on a triangle mesh.

    Parameters
    ----------
    vertices : (v, 3) float64
    triangles : (t, 3) int64, indices into ``vertices``
    n : number of points, >= 1
    vertex_normals, vertex_colors : (v, 3) float, optional; interpolated when given

    Returns
    -------
    points : (n, 3) float64
    normals : (n, 3) float64, the interpolated vertex normals or else the triangle normals
    colors : (n, 3) float64 or None

    Raises
    ------
    InputError : ``n`` < 1, or a mesh without surface area.
    """
    if n < 1:
        raise InputError(f"sample must be a positive number of points, got {n}")
    rng = np.random.default_rng(seed)
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    area = np.linalg.norm(cross, axis=1)
    if not np.isfinite(area).all() or area.sum() <= 0:
        raise InputError("the mesh has no surface area to sample")
    t = rng.choice(triangles.shape[0], size=n, p=area / area.sum())
    # uniform barycentric coordinates (fold the unit square onto the triangle)
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    bary = np.stack([1 - u - w, u, w], axis=1)

    def interp(attr: np.ndarray) -> np.ndarray:
        corners = np.stack([attr[triangles[t, k]] for k in range(3)], axis=1)
        return np.einsum("nk,nkd->nd", bary, corners)

    pts = interp(vertices)
    if vertex_normals is not None:
        nrm = interp(np.asarray(vertex_normals, dtype=np.float64))
    else:
        nrm = cross[t]
    nrm = nrm / np.maximum(np.linalg.norm(nrm, axis=1, keepdims=True), 1e-300)
    col = interp(np.asarray(vertex_colors, dtype=np.float64)) if vertex_colors is not None \
        else None
    return pts, nrm, col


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
    cloudcompare : names of attributes also written (PLY only) as ``scalar_<name>``, the
        properties CloudCompare opens as scalar fields.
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
    for name, values in attrs.items():
        if suffix == ".pcd" and name == "_":
            raise InputError("the attribute '_' cannot be written to PCD (the name of padding)")
        a = storable_attribute(name, values, suffix)
        if a.shape[0] != n:
            raise InputError(f"the attribute {name!r} has {a.shape[0]} rows, the cloud {n}")
        extra.append((name, a))
    if suffix == ".ply":
        for name in cloudcompare:
            extra.append((_COPY_PREFIX + name, storable_attribute(name, attrs[name], suffix)))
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


# --- helpers --------------------------------------------------------------------------

def _existing(path: str | os.PathLike) -> Path:
    path = Path(path)
    if not path.exists():
        raise _err(path, "no such file")
    if path.is_dir():
        raise _err(path, "is a folder, not a file")
    if path.stat().st_size == 0:
        raise _err(path, "the file is empty (0 bytes)")
    if path.suffix.lower() not in INPUT_SUFFIXES:
        raise _err(path, f"unsupported file type {path.suffix or '(none)'!r}; expected one of "
                         f"{' '.join(INPUT_SUFFIXES)}")
    return path


def _open(path: Path):
    try:
        return open(path, "rb")
    except OSError as e:
        raise _err(path, f"cannot be read ({e.strerror or e})") from e


def _read_bytes(path: Path) -> bytes:
    with _open(path) as f:
        try:
            return f.read()
        except OSError as e:
            raise _err(path, f"cannot be read ({e.strerror or e})") from e


def _plural(n: int, name: str) -> str:
    return f"{n} {name}" if n == 1 else f"{n} {'vertice' if name == 'vertex' else name}s"
