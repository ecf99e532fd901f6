"""The PLY header: its elements and properties, parsed and checked (every name once;
coordinates, normals and colours scalar properties)."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

from .common import _MAX_HEADER, _err, _open


#: NumPy type code of each PLY scalar type.
_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
              "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
              "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
              "float64": "f8"}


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
