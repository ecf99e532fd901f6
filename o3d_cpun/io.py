"""Reading point clouds and meshes from files, with typed errors.

Open3D's readers print a warning and hand back an empty cloud, or one filled with whatever
was in memory, when a file is truncated or corrupt. So every file is checked here first,
against what its own header promises (binary PLY and PCD: the byte count; text formats: the
number of lines and of numbers on each), and only then read by Open3D; any disagreement
raises :class:`~o3d_cpun.errors.CloudFileError` naming the file and the problem.

>>> from o3d_cpun.io import read_cloud
>>> cloud = read_cloud("scan.ply")                  # open3d.t.geometry.PointCloud
>>> cloud = read_cloud("part.stl", sample=30000)    # points sampled from the surface
"""

from __future__ import annotations

import mmap
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import CloudFileError
from .open3d_adapter import import_open3d

__all__ = ["CLOUD_SUFFIXES", "MESH_SUFFIXES", "INPUT_SUFFIXES", "OUTPUT_SUFFIXES",
           "read_cloud", "read_mesh", "check_file", "sample_surface", "PlyHeader",
           "read_ply_header", "is_mesh_file"]

#: Point-cloud formats Open3D reads (a .ply with faces is read as a mesh).
CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts")
#: Mesh formats: their vertices, or points sampled from their surface.
MESH_SUFFIXES = (".obj", ".stl", ".off")
INPUT_SUFFIXES = CLOUD_SUFFIXES + MESH_SUFFIXES
OUTPUT_SUFFIXES = (".ply", ".pcd")

#: Bytes of each PLY scalar type.
_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
              "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
              "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
              "float64": "f8"}
#: Numbers of the first line of each text format Open3D reads (x y z, then extras).
_TEXT_COLUMNS = {".xyz": 3, ".xyzn": 6, ".xyzrgb": 6, ".pts": 3}
#: Bytes after the data that do not count as extra data (a trailing newline, padding).
_PADDING = b" \t\r\n\x00"
_MAX_HEADER = 1 << 20


def _err(path: Path, problem: str) -> CloudFileError:
    return CloudFileError(f"{path}: {problem}")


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

    @property
    def n_vertices(self) -> int:
        return self.count("vertex")

    @property
    def n_faces(self) -> int:
        return self.count("face")


def read_ply_header(path: str | os.PathLike) -> PlyHeader:
    """Parse the header of a PLY file; raises CloudFileError when it is malformed."""
    path = Path(path)
    with _open(path) as f:
        head = f.read(_MAX_HEADER)
    if not head.startswith(b"ply"):
        raise _err(path, "not a PLY file (it does not start with 'ply')")
    m = re.search(rb"end_header[ \t]*\r?\n", head)
    if m is None:
        raise _err(path, "the PLY header has no 'end_header' line (a cut or corrupt file)")
    try:
        lines = head[:m.start()].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise _err(path, "the PLY header is not ASCII text (a corrupt file)") from None
    fmt = None
    elements: list[list[Any]] = []
    for k, line in enumerate(lines[1:], start=2):
        tok = line.split()
        if not tok or tok[0] in ("comment", "obj_info"):
            continue
        bad = _err(path, f"PLY header line {k} is malformed: {line.strip()!r}")
        if tok[0] == "format":
            if len(tok) != 3 or tok[1] not in ("ascii", "binary_little_endian",
                                               "binary_big_endian"):
                raise bad
            fmt = tok[1]
        elif tok[0] == "element":
            if len(tok) != 3 or not tok[2].isdigit():
                raise bad
            elements.append([tok[1], int(tok[2]), []])
        elif tok[0] == "property":
            if not elements:
                raise bad
            if len(tok) == 5 and tok[1] == "list":
                if tok[2] not in _PLY_TYPES or tok[3] not in _PLY_TYPES:
                    raise bad
                elements[-1][2].append(PlyProperty(tok[4], _PLY_TYPES[tok[3]],
                                                   _PLY_TYPES[tok[2]]))
            elif len(tok) == 3 and tok[1] in _PLY_TYPES:
                elements[-1][2].append(PlyProperty(tok[2], _PLY_TYPES[tok[1]], None))
            else:
                raise bad
        else:
            raise bad
    if fmt is None:
        raise _err(path, "the PLY header has no 'format' line")
    els = tuple(PlyElement(n, c, tuple(p)) for n, c, p in elements)
    vertex = next((e for e in els if e.name == "vertex"), None)
    if vertex is None:
        raise _err(path, "the PLY header declares no 'vertex' element")
    names = {p.name for p in vertex.properties}
    if not {"x", "y", "z"} <= names:
        raise _err(path, f"the PLY vertex element has no x, y, z properties (it has "
                         f"{sorted(names)})")
    return PlyHeader(fmt, els, m.end())


def _check_ply(path: Path) -> PlyHeader:
    """The header, after checking that the data is exactly what it declares."""
    hdr = read_ply_header(path)
    if hdr.format == "ascii":
        _check_ply_ascii(path, hdr)
    else:
        _check_ply_binary(path, hdr)
    return hdr


def _check_ply_binary(path: Path, hdr: PlyHeader) -> None:
    size = path.stat().st_size
    endian = "<" if hdr.format == "binary_little_endian" else ">"
    need = hdr.data_offset
    if not any(e.has_lists for e in hdr.elements):
        need += sum(e.count * sum(np.dtype(p.dtype).itemsize for p in e.properties)
                    for e in hdr.elements)
        _compare_size(path, hdr, size, need)
        return
    with _open(path) as f:
        if size == 0:
            raise _err(path, "the file is empty")
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            for e in hdr.elements:
                need += _binary_element_bytes(path, buf, need, e, endian)
            _compare_size(path, hdr, size, need, buf)


def _compare_size(path: Path, hdr: PlyHeader, size: int, need: int, buf: Any = None) -> None:
    what = ", ".join(_plural(e.count, e.name) for e in hdr.elements)
    if size < need:
        raise _err(path, f"truncated: the header declares {what} ({need} bytes with the "
                         f"header) but the file has {size} bytes")
    if size > need:
        if buf is None:
            with _open(path) as f:
                f.seek(need)
                tail = f.read(size - need if size - need < 4096 else 4097)
        else:
            tail = buf[need:need + 4097]
        if len(tail) > 4096 or tail.strip(_PADDING):
            raise _err(path, f"the header declares {what} ({need} bytes with the header) but "
                             f"the file has {size} bytes: the header does not describe the data")


def _binary_element_bytes(path: Path, buf: Any, offset: int, e: PlyElement,
                          endian: str) -> int:
    """Bytes taken by element ``e`` starting at ``offset`` (lists make rows vary)."""
    sizes = [np.dtype(p.dtype).itemsize for p in e.properties]
    if not e.has_lists:
        return e.count * sum(sizes)
    if e.count == 0:
        return 0
    lists = [i for i, p in enumerate(e.properties) if p.count_dtype is not None]
    if len(lists) == 1:
        # the usual face element: every list the same length (all triangles) -> fixed rows
        i = lists[0]
        before = sum(sizes[:i])
        after = sum(sizes[i + 1:])
        p = e.properties[i]
        cd = np.dtype(p.count_dtype).newbyteorder(endian)
        if offset + before + cd.itemsize > len(buf):
            raise _err(path, f"truncated inside the {e.name} element")
        first = int(np.frombuffer(buf, cd, 1, offset + before)[0])
        row = before + cd.itemsize + first * sizes[i] + after
        last = offset + (e.count - 1) * row + before + cd.itemsize
        if last <= len(buf):
            counts = np.ndarray((e.count,), cd, buffer=buf, offset=offset + before,
                                strides=(row,))
            if (counts == first).all():
                return e.count * row
    # mixed list lengths: walk the rows (slow, but rare)
    pos = offset
    for _ in range(e.count):
        for p, s in zip(e.properties, sizes):
            if p.count_dtype is None:
                pos += s
                continue
            cd = np.dtype(p.count_dtype).newbyteorder(endian)
            if pos + cd.itemsize > len(buf):
                raise _err(path, f"truncated inside the {e.name} element")
            k = int(np.frombuffer(buf, cd, 1, pos)[0])
            if k < 0:
                raise _err(path, f"a negative list length in the {e.name} element")
            pos += cd.itemsize + k * s
        if pos > len(buf):
            raise _err(path, f"truncated inside the {e.name} element")
    return pos - offset


def _check_ply_ascii(path: Path, hdr: PlyHeader) -> None:
    with _open(path) as f:
        f.seek(hdr.data_offset)
        body = f.read()
    lines = iter(_nonblank_lines(body))
    for e in hdr.elements:
        for k in range(e.count):
            line = next(lines, None)
            if line is None:
                raise _err(path, f"truncated: the header declares {_plural(e.count, e.name)} "
                                 f"but the file ends after {k}")
            tok = line.split()
            want, pos = 0, 0
            for p in e.properties:
                if p.count_dtype is None:
                    want += 1
                    pos += 1
                    continue
                n = _int_token(tok, pos)
                if n is None:
                    raise _err(path, f"{e.name} {k}: a list length is not a number: "
                                     f"{line[:60]!r}")
                want += 1 + n
                pos += 1 + n
            if len(tok) != want:
                raise _err(path, f"{e.name} {k} has {len(tok)} value(s), the header declares "
                                 f"{want}: a cut or corrupt file ({line[:60]!r})")
            _floats(path, tok, f"{e.name} {k}")
    extra = next(lines, None)
    if extra is not None:
        raise _err(path, "more data than the header declares: the header does not describe "
                         f"the data (first extra line {extra[:60]!r})")


# --- PCD --------------------------------------------------------------------------------

def _check_pcd(path: Path) -> int:
    """The number of points, after checking the data against the header."""
    with _open(path) as f:
        head = f.read(_MAX_HEADER)
    m = re.search(rb"^DATA[ \t]+(\S+)[ \t]*\r?\n", head, re.M)
    if m is None:
        raise _err(path, "the PCD header has no DATA line (not a PCD file, or a cut one)")
    try:
        text = head[:m.start()].decode("ascii")
    except UnicodeDecodeError:
        raise _err(path, "the PCD header is not ASCII text (a corrupt file)") from None
    fields: dict[str, list[str]] = {}
    for line in text.splitlines():
        tok = line.split()
        if tok and not tok[0].startswith("#"):
            fields[tok[0].upper()] = tok[1:]
    try:
        names = fields["FIELDS"]
        size = [int(s) for s in fields["SIZE"]]
        count = [int(s) for s in fields.get("COUNT", ["1"] * len(names))]
        width = int(fields["WIDTH"][0])
        height = int(fields.get("HEIGHT", ["1"])[0])
        points = int(fields.get("POINTS", [str(width * height)])[0])
    except (KeyError, IndexError, ValueError):
        raise _err(path, "the PCD header lacks or garbles FIELDS, SIZE, COUNT, WIDTH or "
                         "POINTS") from None
    if not (len(names) == len(size) == len(count)) or points < 0:
        raise _err(path, f"the PCD header is inconsistent: {len(names)} FIELDS, {len(size)} "
                         f"SIZE, {len(count)} COUNT, POINTS {points}")
    if not {"x", "y", "z"} <= set(names):
        raise _err(path, f"the PCD file has no x, y, z fields (it has {names})")
    row = sum(s * c for s, c in zip(size, count))
    data = m.end()
    kind = m.group(1).decode("ascii", "replace").lower()
    total = path.stat().st_size
    if kind == "binary":
        need = data + points * row
    elif kind == "binary_compressed":
        with _open(path) as f:
            f.seek(data)
            sizes = f.read(8)
        if len(sizes) < 8:
            raise _err(path, "truncated: the compressed PCD data has no size words")
        comp, raw = (int(v) for v in np.frombuffer(sizes, "<u4", 2))
        if raw != points * row:
            raise _err(path, f"the compressed PCD data unpacks to {raw} bytes but "
                             f"{points} points need {points * row}")
        need = data + 8 + comp
    elif kind == "ascii":
        with _open(path) as f:
            f.seek(data)
            body = f.read()
        lines = _nonblank_lines(body)
        if len(lines) != points:
            raise _err(path, f"the header declares {points} points but the file has "
                             f"{len(lines)} data line(s)")
        want = sum(count)
        _check_rows(path, lines, want, lambda k: f"point {k}",
                    lambda k, n, line: f"point {k} has {n} value(s), the header declares "
                                       f"{want}: a cut or corrupt file")
        return points
    else:
        raise _err(path, f"unknown PCD DATA type {kind!r} (expected ascii, binary or "
                         "binary_compressed)")
    if total < need:
        raise _err(path, f"truncated: the header declares {points} points ({need} bytes with "
                         f"the header) but the file has {total} bytes")
    if total > need:
        with _open(path) as f:
            f.seek(need)
            tail = f.read(4097)
        if len(tail) > 4096 or tail.strip(_PADDING):
            raise _err(path, f"the header declares {points} points ({need} bytes with the "
                             f"header) but the file has {total} bytes")
    return points


def _check_rows(path: Path, lines: list, width: int, name, mismatch) -> None:
    """Every line has ``width`` numbers; ``name(k)`` labels row k in errors and
    ``mismatch(k, n, line)`` words a row with n values."""
    for k, line in enumerate(lines):
        tok = line.split()
        if len(tok) != width:
            raise _err(path, mismatch(k, len(tok), line))
        _floats(path, tok, name(k))


# --- text formats: .xyz .xyzn .xyzrgb .pts -------------------------------------------------

def _check_text(path: Path) -> int:
    """The number of points of a text cloud, after checking every line."""
    with _open(path) as f:
        body = f.read()
    lines = _nonblank_lines(body)
    suffix = path.suffix.lower()
    want = _TEXT_COLUMNS[suffix]
    declared = None
    if suffix == ".pts" and lines and len(lines[0].split()) == 1:
        declared = _int_token(lines[0].split(), 0)
        if declared is None:
            raise _err(path, f"the first line of a .pts file should be the point count, got "
                             f"{lines[0][:60]!r}")
        lines = lines[1:]
    # every line has as many values as the first (a cut last line has fewer)
    width = len(lines[0].split()) if lines else want
    if width < want or (suffix == ".pts" and width not in (3, 4, 6, 7)):
        raise _err(path, f"the first point has {width} value(s); a {suffix} file has "
                         + ("3, 4, 6 or 7" if suffix == ".pts" else f"{want} or more"))
    first = 1 + (declared is not None)
    _check_rows(path, lines, width, lambda k: f"line {k + first}",
                lambda k, n, line: f"line {k + first} has {n} value(s), the first has "
                                   f"{width}: a cut or corrupt file ({line[:60]!r})")
    if declared is not None and declared != len(lines):
        raise _err(path, f"the first line declares {declared} points but the file has "
                         f"{len(lines)}")
    return len(lines)


# --- meshes ---------------------------------------------------------------------------

def _check_stl(path: Path) -> int:
    """The number of triangles of an STL file, after checking its size or its text."""
    size = path.stat().st_size
    with _open(path) as f:
        head = f.read(84)
    if len(head) == 84:
        n = int(np.frombuffer(head, "<u4", 1, 80)[0])
        if size == 84 + 50 * n:
            return n
    if not head.lstrip().lower().startswith(b"solid"):
        n_txt = f"{n} triangle(s) = {84 + 50 * n} bytes" if len(head) == 84 else "no header"
        raise _err(path, f"a corrupt or cut binary STL: its header declares {n_txt}, the file "
                         f"has {size} bytes")
    with _open(path) as f:
        text = f.read()
    lines = [ln.split() for ln in _nonblank_lines(text)]
    facets = sum(1 for t in lines if t and t[0].lower() == b"facet")
    verts = [t for t in lines if t and t[0].lower() == b"vertex"]
    if not any(t and t[0].lower() == b"endsolid" for t in lines):
        raise _err(path, "an ASCII STL without 'endsolid': a cut file")
    if len(verts) != 3 * facets:
        raise _err(path, f"an ASCII STL with {facets} facet(s) but {len(verts)} vertices")
    for k, t in enumerate(verts):
        if len(t) != 4:
            raise _err(path, f"STL vertex {k} has {len(t) - 1} coordinate(s), not 3")
        _floats(path, t[1:], f"STL vertex {k}")
    return facets


def _check_obj(path: Path) -> int:
    """The number of 'v' lines of an OBJ file, after checking each has 3 or more numbers."""
    with _open(path) as f:
        text = f.read()
    n = 0
    for k, line in enumerate(text.splitlines()):
        tok = line.split()
        if tok and tok[0] == b"v":
            if len(tok) < 4:
                raise _err(path, f"line {k + 1}: a vertex with {len(tok) - 1} coordinate(s): "
                                 "a cut or corrupt file")
            _floats(path, tok[1:4], f"line {k + 1}")
            n += 1
    return n


def _check_off(path: Path) -> tuple[int, int]:
    """(vertices, faces) of an OFF file, after checking the lines against its counts."""
    with _open(path) as f:
        text = f.read()
    lines = [ln for ln in (ln.split(b"#")[0] for ln in text.splitlines()) if ln.strip()]
    if not lines or not lines[0].split()[0].upper().endswith(b"OFF"):
        raise _err(path, "not an OFF file (the first line is not 'OFF')")
    first = lines[0].split()
    counts_tok = first[1:] if len(first) > 1 else (lines[1].split() if len(lines) > 1 else [])
    body = lines[1:] if len(first) > 1 else lines[2:]
    nv, nf = _int_token(counts_tok, 0), _int_token(counts_tok, 1)
    if nv is None or nf is None:
        raise _err(path, "the OFF counts line (vertices faces edges) is missing or garbled")
    if len(body) < nv + nf:
        raise _err(path, f"truncated: the header declares {nv} vertices and {nf} faces but the "
                         f"file has {len(body)} data line(s)")
    for k in range(nv):
        tok = body[k].split()
        if len(tok) < 3:
            raise _err(path, f"OFF vertex {k} has {len(tok)} coordinate(s), not 3")
        _floats(path, tok[:3], f"OFF vertex {k}")
    for k in range(nf):
        tok = body[nv + k].split()
        m = _int_token(tok, 0)
        if m is None or len(tok) < 1 + m:
            raise _err(path, f"OFF face {k} is cut or garbled: {body[nv + k][:60]!r}")
    return nv, nf


# --- entry points -----------------------------------------------------------------------

def is_mesh_file(path: str | os.PathLike) -> bool:
    """True for .obj .stl .off, and for a .ply whose header declares faces."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix in MESH_SUFFIXES:
        return True
    return suffix == ".ply" and read_ply_header(path).n_faces > 0


def check_file(path: str | os.PathLike) -> int:
    """Check a file against what its header promises; returns its vertex or point count.

    For a mesh in .stl the count is of triangles, in .obj of 'v' lines. Raises
    CloudFileError: missing path, a folder, an unsupported type, or a truncated, corrupt
    or lying file.
    """
    path = _existing(path)
    suffix = path.suffix.lower()
    if suffix == ".ply":
        return _check_ply(path).n_vertices
    if suffix == ".pcd":
        return _check_pcd(path)
    if suffix in _TEXT_COLUMNS:
        return _check_text(path)
    if suffix == ".stl":
        return _check_stl(path)
    if suffix == ".obj":
        return _check_obj(path)
    return _check_off(path)[0]


def read_mesh(path: str | os.PathLike):
    """Read a triangle mesh (.ply with faces, .obj, .stl, .off), checked first.

    Returns
    -------
    open3d.geometry.TriangleMesh with at least one vertex.
    """
    path = _existing(path)
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES + (".ply",):
        raise _err(path, f"not a mesh type ({suffix!r}); meshes are .ply, .obj, .stl, .off")
    declared = check_file(path)
    o3d = import_open3d()
    with _quiet(o3d):
        mesh = o3d.io.read_triangle_mesh(str(path))
    nv, nt = len(mesh.vertices), len(mesh.triangles)
    if nv == 0:
        if declared and suffix != ".stl":
            raise _err(path, f"Open3D read no vertices, the file declares {declared} (Open3D "
                             "reads no mesh without faces; a point cloud belongs in .ply)")
        raise _err(path, "the mesh has no vertices")
    if suffix in (".ply", ".off") and nv != declared:
        raise _err(path, f"Open3D read {nv} vertices, the header declares {declared}")
    if suffix == ".stl" and nt != declared:
        raise _err(path, f"Open3D read {nt} triangles, the file declares {declared}")
    return mesh


def read_cloud(path: str | os.PathLike, *, sample: int | None = None, seed: int = 0):
    """Read a point cloud, or the vertices or a surface sample of a mesh, checked first.

    Parameters
    ----------
    path : a cloud (.ply .pcd .xyz .xyzn .xyzrgb .pts) or a mesh (.ply with faces, .obj,
        .stl, .off).
    sample : int, optional
        For a mesh: this many points sampled uniformly by area from its triangles (with the
        triangles' normals, or the vertex normals interpolated); None = its vertices.
        Ignored for a point cloud.
    seed : the sampling seed (the same seed gives the same points).

    Returns
    -------
    open3d.t.geometry.PointCloud with ``positions`` (n, 3), n >= 1, and whatever else the
    file holds (normals, colours, other scalar fields).

    Raises
    ------
    CloudFileError : missing path, a folder, an unsupported type, a truncated, corrupt or
        lying file, no points, or ``sample`` given for a mesh without triangles.
    """
    path = _existing(path)
    o3d = import_open3d()
    if is_mesh_file(path):
        return _mesh_to_cloud(path, read_mesh(path), sample, seed)
    declared = check_file(path)
    with _quiet(o3d):
        if path.suffix.lower() in _TEXT_COLUMNS:
            # Open3D 0.20's tensor readers of the text formats drop the last line, or
            # corrupt the heap (.xyzn), when a file does not end with a newline; the legacy
            # readers are sound
            legacy = o3d.io.read_point_cloud(str(path))
            cloud = _tensor_from_legacy(o3d, legacy)
        else:
            cloud = o3d.t.io.read_point_cloud(str(path))
    n = cloud.point.positions.shape[0] if "positions" in cloud.point else 0
    if n == 0:
        raise _err(path, "the file holds no points")
    if n != declared:
        raise _err(path, f"Open3D read {n} points, the file declares {declared}")
    return cloud


def _tensor_from_legacy(o3d: Any, pc: Any):
    out = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.asarray(pc.points, dtype=np.float64)))
    if pc.has_normals():
        out.point["normals"] = o3d.core.Tensor(np.asarray(pc.normals, dtype=np.float64))
    if pc.has_colors():
        out.point["colors"] = o3d.core.Tensor(np.asarray(pc.colors, dtype=np.float64))
    return out


def _mesh_to_cloud(path: Path, mesh: Any, sample: int | None, seed: int):
    o3d = import_open3d()
    if path.suffix.lower() == ".stl" and sample is None:
        # STL repeats every vertex once per triangle: the cloud is the distinct corners
        mesh = mesh.remove_duplicated_vertices()
    v = np.asarray(mesh.vertices, dtype=np.float64)
    vn = np.asarray(mesh.vertex_normals) if mesh.has_vertex_normals() else None
    vc = np.asarray(mesh.vertex_colors) if mesh.has_vertex_colors() else None
    if sample is None:
        pts, nrm, col = v, vn, vc
    else:
        tri = np.asarray(mesh.triangles, dtype=np.int64)
        if tri.shape[0] == 0:
            raise _err(path, "the mesh has no triangles to sample points from")
        if tri.min() < 0 or tri.max() >= v.shape[0]:
            raise _err(path, "the mesh has triangle indices outside its vertices")
        pts, nrm, col = sample_surface(v, tri, sample, seed=seed, vertex_normals=vn,
                                       vertex_colors=vc)
    out = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.ascontiguousarray(pts)))
    if nrm is not None:
        out.point["normals"] = o3d.core.Tensor(np.ascontiguousarray(nrm))
    if col is not None:
        out.point["colors"] = o3d.core.Tensor(np.ascontiguousarray(col))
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
    """
    if n < 1:
        raise ValueError(f"sample must be a positive number of points, got {n}")
    rng = np.random.default_rng(seed)
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    cross = np.cross(b - a, c - a)
    area = np.linalg.norm(cross, axis=1)
    if not np.isfinite(area).all() or area.sum() <= 0:
        raise ValueError("the mesh has no surface area to sample")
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


def _plural(n: int, name: str) -> str:
    return f"{n} {name}" if n == 1 else f"{n} {'vertice' if name == 'vertex' else name}s"


def _nonblank_lines(body: bytes) -> list[bytes]:
    return [ln for ln in body.splitlines() if ln.strip()]


def _int_token(tok: list[bytes] | list[str], i: int) -> int | None:
    try:
        v = int(tok[i])
    except (IndexError, ValueError):
        return None
    return v if v >= 0 else None


def _floats(path: Path, tok: list[bytes], where: str) -> None:
    try:
        for t in tok:
            float(t)
    except ValueError:
        raise _err(path, f"{where}: {t[:30]!r} is not a number: a corrupt file") from None


class _quiet:
    """Silence Open3D's console warnings while reading: the checks above say what is wrong."""

    def __init__(self, o3d: Any) -> None:
        self._cm = o3d.utility.VerbosityContextManager(o3d.utility.VerbosityLevel.Error)

    def __enter__(self) -> None:
        self._cm.__enter__()

    def __exit__(self, *exc: Any) -> None:
        self._cm.__exit__(*exc)
