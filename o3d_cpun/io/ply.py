"""PLY bodies: ascii and binary (either byte order) elements, list properties, the vertex
element as a cloud (with this library's ``scalar_<name>`` / ``quality`` copies folded
back) and the face element as triangles."""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import CloudFileError
from .common import (_COPY_PREFIX, _MAX_HEADER, _MAX_PADDING, CloudArrays, CloudFileWarning,
                     _err, _extra_bytes, _plural)
from .meshes import _fans
from .ply_header import (_FACE_LISTS, _PLY_VECTORS, PlyElement, PlyHeader, PlyProperty,
                         _parse_ply_header, read_ply_header)
from .text import _as_type, _check_chars, _nonblank_lines, _one, _table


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
        if k < 0 or off + cd.itemsize + k * np.dtype(p.dtype).itemsize > len(data):
            ok = False                   # the walk below names the problem (a huge length)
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


def check_ply_size(path: Path) -> None:
    """Refuse, before the body is read, a binary PLY whose size its header cannot explain:
    shorter than its elements need (truncated), or, where no element has lists, longer by
    more than padding (a 3 GB file declaring three vertices is not read into memory)."""
    hdr = read_ply_header(path)
    if hdr.format == "ascii":
        return
    size = path.stat().st_size
    need = hdr.data_offset
    exact = True
    for e in hdr.elements:
        row = sum(np.dtype(p.count_dtype or p.dtype).itemsize for p in e.properties)
        need += e.count * row            # with lists: their counts, each at least empty
        exact = exact and not e.has_lists
    if size < need:
        raise _err(path, f"truncated: the header declares {_ply_what(hdr)} ({need} bytes with "
                         f"the header) but the file has {size} bytes")
    if exact and size > need + _MAX_PADDING:
        raise _err(path, f"the header declares {_ply_what(hdr)} ({need} bytes with the header) "
                         f"but the file has {size} bytes: the header does not describe the "
                         "data")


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


#: The normals as PCL writes them to PLY (``nx ny nz`` are read first where both are).
_PCL_NORMALS = ("normal_x", "normal_y", "normal_z")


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
        if key == "normals" and not set(group) <= names and set(_PCL_NORMALS) <= names:
            group = _PCL_NORMALS             # PCL's (and PCD's) names, as Open3D reads them
        if set(group) <= names:
            v = _vector(rows, group)
            if key == "normals" and v.dtype.kind != "f":
                v = v.astype(np.float64)
            out[key] = v
            used |= set(group)
    attrs = {n: np.ascontiguousarray(rows[n]).reshape(-1, 1) for n in rows.dtype.names
             if n not in used}
    return CloudArrays(pos, out.get("normals"), out.get("colors"), _fold_copies(attrs))


#: The fields this library writes under ``scalar_<name>`` in a PLY.
_OWN_FIELDS = ("completed", "confidence", "estimated_error")


def _fold_copies(attrs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """This library's fields under their plain names: ``scalar_completed``,
    ``scalar_confidence`` and ``scalar_estimated_error`` (the names a PLY stores them
    under, for CloudCompare) lose the prefix; a ``quality`` (MeshLab's copy) that repeats
    ``confidence`` bit for bit, and a ``scalar_<name>`` that repeats ``<name>`` (older
    files held both), are dropped. Other attributes keep their names."""
    def same(a: np.ndarray, b: np.ndarray | None) -> bool:
        return b is not None and a.dtype == b.dtype and a.tobytes() == b.tobytes()

    out: dict[str, np.ndarray] = {}
    for k, v in attrs.items():
        plain = k[len(_COPY_PREFIX):] if k.startswith(_COPY_PREFIX) else None
        if plain is not None and same(v, attrs.get(plain)):
            continue
        if plain in _OWN_FIELDS and plain not in attrs:
            k = plain
        out[k] = v
    conf = out.get("confidence")
    if "quality" in out and same(out["quality"], conf):
        del out["quality"]
    return out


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
