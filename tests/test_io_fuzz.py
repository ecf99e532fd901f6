"""Fuzzing the readers: seeded PLY (ascii, binary little- and big-endian), PCD (ascii,
binary, binary_compressed) and text (.xyz .xyzn .xyzrgb .pts) files, valid ones and ones
with mutated headers and bodies. For every file :func:`o3d_cpun.io.read_arrays` either
refuses it with CloudFileError (never another exception) or returns exactly the points
that the reference parse below finds in it.

The reference is written for obviousness, not speed: ``struct`` for binary bodies, a loop
over lines and tokens for text, a byte-by-byte LZF decoder. It implements the rules in
the :mod:`o3d_cpun.io` docstring. The longer run is ``python -m benchmarks.fuzz_readers``.
"""

from __future__ import annotations

import math
import re
import struct
import warnings
from pathlib import Path

import numpy as np
import pytest

from o3d_cpun.errors import CloudFileError
from o3d_cpun.io import CloudFileWarning, read_arrays

#: The cases the test suite runs (a few seconds); the benchmark runs more.
CASES = 200
KINDS = ("ply_ascii", "ply_le", "ply_be", "pcd_ascii", "pcd_binary", "pcd_compressed",
         "xyz", "xyzn", "xyzrgb", "pts")
SUFFIX = {"ply_ascii": ".ply", "ply_le": ".ply", "ply_be": ".ply", "pcd_ascii": ".pcd",
          "pcd_binary": ".pcd", "pcd_compressed": ".pcd", "xyz": ".xyz", "xyzn": ".xyzn",
          "xyzrgb": ".xyzrgb", "pts": ".pts"}


class Refused(Exception):
    """The reference finds the file invalid."""


class Mismatch(AssertionError):
    """The reader and the reference disagree."""


# --- the reference parse --------------------------------------------------------------

PLY_TYPES = {b"char": "b", b"int8": "b", b"uchar": "B", b"uint8": "B", b"short": "h",
             b"int16": "h", b"ushort": "H", b"uint16": "H", b"int": "i", b"int32": "i",
             b"uint": "I", b"uint32": "I", b"float": "f", b"float32": "f", b"double": "d",
             b"float64": "d"}
INT_RANGE = {"b": (-128, 127), "B": (0, 255), "h": (-2**15, 2**15 - 1), "H": (0, 2**16 - 1),
             "i": (-2**31, 2**31 - 1), "I": (0, 2**32 - 1), "q": (-2**63, 2**63 - 1),
             "Q": (0, 2**64 - 1)}
DECIMAL = re.compile(rb"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
PADDING = b" \t\r\n\x00"


def ref_number(tok: bytes) -> float:
    """A text value: a decimal number (not overflowing a double) or a nan/inf word."""
    if DECIMAL.fullmatch(tok):
        v = float(tok)
        if math.isinf(v):
            raise Refused(f"{tok!r} overflows")
        return v
    word = tok.lower()
    if word[:1] in (b"+", b"-"):
        word = word[1:]
    if word in (b"nan", b"inf", b"infinity"):
        return float(tok)
    raise Refused(f"{tok!r} is not a number")


def ref_value(tok: bytes, code: str):
    """A text value of a field of struct type ``code``."""
    if code in "qQ" and re.fullmatch(rb"[+-]?[0-9]+", tok):
        v = int(tok)
    else:
        v = ref_number(tok)
        if code == "d":
            return v
        if code == "f":
            try:
                return struct.unpack("<f", struct.pack("<f", v))[0]
            except OverflowError:
                raise Refused(f"{tok!r} overflows a float") from None
        if not math.isfinite(v) or v != int(v) or (code in "qQ" and abs(v) > 2.0**53):
            raise Refused(f"{tok!r} is not an integer")
        v = int(v)
    lo, hi = INT_RANGE[code]
    if not lo <= v <= hi:
        raise Refused(f"{tok!r} is outside {code}")
    return v


def text_lines(body: bytes) -> list[list[bytes]]:
    """The token lists of the nonblank lines (CR is a space; tokens split at space/tab)."""
    out = []
    for line in body.replace(b"\r", b" ").split(b"\n"):
        tok = [t for t in re.split(rb"[ \t]+", line) if t]
        if tok:
            out.append(tok)
    return out


def check_tail(data: bytes, pos: int) -> None:
    if pos > len(data):
        raise Refused("truncated")
    tail = data[pos:]
    if len(tail) > 4096 or tail.strip(PADDING):
        raise Refused("data after the declared body")


def vector_dtype(codes: list[str]) -> np.dtype:
    if all(c == "f" for c in codes):
        return np.dtype(np.float32)
    return np.dtype(np.float64)


def ref_ply(data: bytes) -> np.ndarray:
    lines = data.split(b"\n")
    if lines[0].rstrip(b"\r \t") != b"ply":
        raise Refused("not ply")
    end = None
    for i, line in enumerate(lines[1:], start=1):
        if line.rstrip(b" \t\r") == b"end_header":
            end = i
            break
    if end is None or sum(len(ln) + 1 for ln in lines[:end + 1]) > len(data) \
            or sum(len(ln) + 1 for ln in lines[:end]) > 1 << 20:
        raise Refused("no end_header")
    offset = sum(len(ln) + 1 for ln in lines[:end + 1])
    fmt, elements = None, []                     # elements: [name, count, [props]]
    for line in lines[1:end]:
        if not line.isascii():
            raise Refused("not ascii")
        tok = line.split()
        if not tok or tok[0] in (b"comment", b"obj_info"):
            continue
        if tok[0] == b"format":
            if fmt is not None or len(tok) != 3 or tok[2] != b"1.0" or tok[1] not in (
                    b"ascii", b"binary_little_endian", b"binary_big_endian"):
                raise Refused("format")
            fmt = tok[1]
        elif tok[0] == b"element":
            if len(tok) != 3 or not tok[2].isdigit() or any(e[0] == tok[1] for e in elements):
                raise Refused("element")
            elements.append([tok[1], int(tok[2]), []])
        elif tok[0] == b"property":
            if not elements:
                raise Refused("property before element")
            if len(tok) == 5 and tok[1] == b"list":
                if tok[2] not in PLY_TYPES or tok[3] not in PLY_TYPES \
                        or PLY_TYPES[tok[2]] in "fd":
                    raise Refused("list types")
                prop = (tok[4], PLY_TYPES[tok[3]], PLY_TYPES[tok[2]])
            elif len(tok) == 3 and tok[1] in PLY_TYPES:
                prop = (tok[2], PLY_TYPES[tok[1]], None)
            else:
                raise Refused("property")
            if any(p[0] == prop[0] for p in elements[-1][2]):
                raise Refused("duplicate property")
            elements[-1][2].append(prop)
        else:
            raise Refused("keyword")
    if fmt is None or any(c and not p for _, c, p in elements):
        raise Refused("format or empty element")
    vertex = next((e for e in elements if e[0] == b"vertex"), None)
    if vertex is None:
        raise Refused("no vertex")
    props = {p[0]: p for p in vertex[2]}
    if not {b"x", b"y", b"z"} <= set(props):
        raise Refused("no xyz")
    for n in (b"x", b"y", b"z", b"nx", b"ny", b"nz", b"red", b"green", b"blue"):
        if n in props and props[n][2] is not None:
            raise Refused("a list coordinate")
    rows = {}                                    # element name -> list of {prop: value}
    if fmt == b"ascii":
        lines_ = text_lines(data[offset:])
        for row in lines_:
            for t in row:
                ref_number(t)                    # every token is a number
        at = 0
        for name, count, eprops in elements:
            rows[name] = []
            for _ in range(count):
                if at >= len(lines_):
                    raise Refused("truncated")
                tok, at, j, row = lines_[at], at + 1, 0, {}
                for pname, code, ccode in eprops:
                    if j >= len(tok):
                        raise Refused("short row")
                    if ccode is None:
                        row[pname] = ref_value(tok[j], code)
                        j += 1
                        continue
                    k = ref_value(tok[j], ccode)
                    if k < 0 or j + 1 + k > len(tok):
                        raise Refused("short list")
                    row[pname] = [ref_value(t, code) for t in tok[j + 1:j + 1 + k]]
                    j += 1 + k
                if j != len(tok):
                    raise Refused("long row")
                rows[name].append(row)
        if at != len(lines_):
            raise Refused("extra lines")
    else:
        e = "<" if fmt == b"binary_little_endian" else ">"
        pos = offset
        for name, count, eprops in elements:
            rows[name] = []
            for _ in range(count):
                row = {}
                for pname, code, ccode in eprops:
                    if ccode is None:
                        if pos + struct.calcsize(code) > len(data):
                            raise Refused("truncated")
                        row[pname] = struct.unpack_from(e + code, data, pos)[0]
                        pos += struct.calcsize(code)
                        continue
                    if pos + struct.calcsize(ccode) > len(data):
                        raise Refused("truncated")
                    k = struct.unpack_from(e + ccode, data, pos)[0]
                    pos += struct.calcsize(ccode)
                    if k < 0 or pos + k * struct.calcsize(code) > len(data):
                        raise Refused("bad list")
                    row[pname] = list(struct.unpack_from(e + code * k, data, pos))
                    pos += k * struct.calcsize(code)
                rows[name].append(row)
        check_tail(data, pos)
    face = next((x for x in elements if x[0] == b"face"), None)
    nv = vertex[1]
    if face is not None and face[1]:
        lists = [p for p in face[2] if p[2] is not None]
        name = next((n for n in (b"vertex_indices", b"vertex_index")
                     if any(p[0] == n for p in lists)), None)
        if name is None or next(p for p in lists if p[0] == name)[1] in "fd":
            raise Refused("no face indices")
        for row in rows[b"face"]:
            if any(not 0 <= i < nv for i in row[name]):
                raise Refused("face index")
    if nv == 0:
        raise Refused("no points")
    codes = [props[n][1] for n in (b"x", b"y", b"z")]
    return np.array([[r[b"x"], r[b"y"], r[b"z"]] for r in rows[b"vertex"]],
                    dtype=vector_dtype(codes)).reshape(-1, 3)


PCD_KEYS = (b"VERSION", b"FIELDS", b"SIZE", b"TYPE", b"COUNT", b"WIDTH", b"HEIGHT",
            b"VIEWPOINT", b"POINTS", b"DATA")
PCD_CODE = {(b"F", 4): "f", (b"F", 8): "d", (b"I", 1): "b", (b"I", 2): "h", (b"I", 4): "i",
            (b"I", 8): "q", (b"U", 1): "B", (b"U", 2): "H", (b"U", 4): "I", (b"U", 8): "Q"}


def lzf_decompress(src: bytes, size: int) -> bytes | None:
    out = bytearray()
    i = 0
    while i < len(src):
        c = src[i]
        i += 1
        if c < 32:
            if i + c + 1 > len(src):
                return None
            out += src[i:i + c + 1]
            i += c + 1
        else:
            length = c >> 5
            if length == 7:
                if i >= len(src):
                    return None
                length += src[i]
                i += 1
            if i >= len(src):
                return None
            ref = len(out) - ((c & 31) << 8) - src[i] - 1
            i += 1
            if ref < 0:
                return None
            for k in range(length + 2):
                out.append(out[ref + k])
        if len(out) > size:
            return None
    return bytes(out) if len(out) == size else None


def ref_pcd(data: bytes) -> np.ndarray:
    keys, pos = {}, 0
    while True:
        end = data.find(b"\n", pos)
        if end < 0 or end >= 1 << 20:
            raise Refused("no DATA line")
        line, pos = data[pos:end], end + 1
        if not line.isascii():
            raise Refused("not ascii")
        tok = line.split()
        if not tok or tok[0].startswith(b"#"):
            continue
        key = tok[0].upper()
        if key not in PCD_KEYS or key in keys:
            raise Refused("key")
        keys[key] = tok[1:]
        if key == b"DATA":
            break

    def number(t: bytes) -> int:
        if not t.isdigit():
            raise Refused("not a count")
        return int(t)

    def single(v: list) -> bytes:
        if len(v) != 1:
            raise Refused("not one value")
        return v[0]

    if b"FIELDS" not in keys or b"SIZE" not in keys or b"TYPE" not in keys \
            or b"WIDTH" not in keys:
        raise Refused("missing key")
    names = keys[b"FIELDS"]
    size = [number(s) for s in keys[b"SIZE"]]
    types = keys[b"TYPE"]
    count = [number(c) for c in keys[b"COUNT"]] if b"COUNT" in keys else [1] * len(names)
    width = number(single(keys[b"WIDTH"]))
    height = number(single(keys[b"HEIGHT"])) if b"HEIGHT" in keys else 1
    points = number(single(keys[b"POINTS"])) if b"POINTS" in keys else width * height
    kind = single(keys[b"DATA"]).lower()
    if not names or not len(names) == len(size) == len(types) == len(count) \
            or points != width * height:
        raise Refused("inconsistent")
    codes = []
    for t, s, c in zip(types, size, count):
        if (t, s) not in PCD_CODE or c < 1:
            raise Refused("type")
        codes.append(PCD_CODE[(t, s)])
    real = [n for n in names if n != b"_"]
    if len(set(real)) != len(real) or not {b"x", b"y", b"z"} <= set(real):
        raise Refused("fields")
    for n in (b"x", b"y", b"z", b"normal_x", b"normal_y", b"normal_z"):
        if n in names and count[names.index(n)] != 1:
            raise Refused("count")
    if kind not in (b"ascii", b"binary", b"binary_compressed"):
        raise Refused("kind")
    values = {n: [] for n in (b"x", b"y", b"z")}
    row_bytes = sum(struct.calcsize(c) * k for c, k in zip(codes, count))
    if kind == b"ascii":
        lines = text_lines(data[pos:])
        for row in lines:
            for t in row:
                ref_number(t)
        if len(lines) != points or any(len(r) != sum(count) for r in lines):
            raise Refused("rows")
        for row in lines:
            j = 0
            for n, c, k in zip(names, codes, count):
                vals = [ref_value(t, c) for t in row[j:j + k]]
                j += k
                if n in values:
                    values[n].append(vals[0])
    elif kind == b"binary":
        check_tail(data, pos + points * row_bytes)
        at = pos
        for _ in range(points):
            for n, c, k in zip(names, codes, count):
                vals = struct.unpack_from("<" + c * k, data, at)
                at += struct.calcsize(c) * k
                if n in values:
                    values[n].append(vals[0])
    else:
        if len(data) < pos + 8:
            raise Refused("no sizes")
        comp, raw = struct.unpack_from("<II", data, pos)
        if raw != points * row_bytes:
            raise Refused("raw size")
        check_tail(data, pos + 8 + comp)
        plain = lzf_decompress(data[pos + 8:pos + 8 + comp], raw) if raw else b""
        if plain is None:
            raise Refused("lzf")
        at = 0
        for n, c, k in zip(names, codes, count):
            vals = struct.unpack_from("<" + c * (points * k), plain, at)
            at += struct.calcsize(c) * k * points
            if n in values:
                values[n] = list(vals)
    if points == 0:
        raise Refused("no points")
    dt = vector_dtype([codes[names.index(n)] for n in (b"x", b"y", b"z")])
    return np.array([values[b"x"], values[b"y"], values[b"z"]], dtype=dt).T.copy()


def ref_text(data: bytes, suffix: str) -> np.ndarray:
    lines = text_lines(data)
    for row in lines:
        for t in row:
            ref_number(t)
    declared = None
    if suffix == ".pts" and lines and len(lines[0]) == 1:
        if not lines[0][0].isdigit():
            raise Refused("pts count")
        declared = int(lines[0][0])
        lines = lines[1:]
    if not lines:
        raise Refused("no points")
    width = len(lines[0])
    if any(len(r) != width for r in lines):
        raise Refused("ragged")
    need = {".xyz": 3, ".xyzn": 6, ".xyzrgb": 6, ".pts": 3}[suffix]
    if width < need or (suffix == ".pts" and width not in (3, 4, 6, 7)):
        raise Refused("width")
    if declared is not None and declared != len(lines):
        raise Refused("pts count differs")
    vals = [[ref_value(t, "d") for t in r] for r in lines]
    if suffix == ".pts" and width in (6, 7):
        for r in lines:
            for t in r[width - 3:]:
                ref_value(t, "B")
    return np.array([v[:3] for v in vals], dtype=np.float64)


def reference(suffix: str, data: bytes) -> np.ndarray:
    """The positions the file holds, or Refused."""
    if not data:
        raise Refused("empty")
    if suffix == ".ply":
        return ref_ply(data)
    if suffix == ".pcd":
        return ref_pcd(data)
    return ref_text(data, suffix)


# --- the generator --------------------------------------------------------------------

PLY_NAMES = {"b": "char", "B": "uchar", "h": "short", "H": "ushort", "i": "int",
             "I": "uint", "f": "float", "d": "double"}
WEIRD = [b"inf", b"-inf", b"nan", b"NaN", b"+Infinity", b"1e999", b"-1e400", b"1_5", b"0x10",
         b"1e", b"--1", b".", b"+", b"1.2.3", b"nanx", b"\x0b", b"", b"1d5", "\u0663".encode(),
         b"3.4e38", b"3.5e38", b"256", b"-1", b"1.5", b"4294967296", b"9223372036854775808",
         b"1e2", b"0", b"-0", b"1.", b".5", b"\x00", b"#", b"1e-400", b"65536", b"2147483648"]


def rand_value(rng: np.random.Generator, code: str, binary: bool):
    if code in "fd":
        r = rng.random()
        if r < 0.04:
            return float("nan")
        if r < 0.07:
            return float("inf") * (1 if rng.random() < 0.5 else -1)
        v = float(rng.normal() * 10 ** rng.uniform(-3, 3))
        return float(np.float32(v)) if code == "f" else v
    lo, hi = INT_RANGE[code]
    if rng.random() < 0.2:                        # the ends of the range, 2**53 + 1
        return [lo, hi, 0, min(hi, 2**53 + 1)][int(rng.integers(0, 4))]
    return int(rng.integers(max(lo, -1000), min(hi, 1000), endpoint=True))


def fmt_value(v, code: str) -> bytes:
    if code in "fd":
        return repr(float(v)).encode()
    return str(int(v)).encode()


def gen_ply(rng: np.random.Generator, kind: str) -> bytes:
    binary = kind != "ply_ascii"
    e = ">" if kind == "ply_be" else "<"
    n = int(rng.integers(0, 9)) if rng.random() < 0.9 else 0
    if rng.random() < 0.7:
        xyz = [rng.choice(["f", "d"])] * 3
    else:
        xyz = list(rng.choice(list("bBhHiIfd"), 3))
    vprops = [(b"x", xyz[0], None), (b"y", xyz[1], None), (b"z", xyz[2], None)]
    if rng.random() < 0.3:
        vprops += [(b"nx", "f", None), (b"ny", "f", None), (b"nz", "f", None)]
    if rng.random() < 0.3:
        vprops += [(b"red", "B", None), (b"green", "B", None), (b"blue", "B", None)]
    for name in rng.choice([b"intensity", b"label", b"quality", b"scalar_a", b"confidence"],
                           int(rng.integers(0, 3)), replace=False):
        vprops.append((bytes(name), str(rng.choice(list("bBhHiIfd"))), None))
    if rng.random() < 0.1:
        vprops.append((b"tags", "i", "B"))
    order = list(range(len(vprops)))
    rng.shuffle(order)
    vprops = [vprops[i] for i in order]
    elements = []
    if rng.random() < 0.15:
        elements.append((b"camera", 1, [(b"fx", "f", None), (b"fy", "d", None)]))
    elements.append((b"vertex", n, vprops))
    if n and rng.random() < 0.3:
        elements.append((b"face", int(rng.integers(0, 4)), [(b"vertex_indices", "i", "B")]))
    head = [b"ply", b"format " + {"ply_ascii": b"ascii", "ply_le": b"binary_little_endian",
                                  "ply_be": b"binary_big_endian"}[kind] + b" 1.0",
            b"comment fuzz"]
    for name, count, props in elements:
        head.append(b"element %s %d" % (name, count))
        for pname, code, ccode in props:
            if ccode is None:
                head.append(b"property %s %s" % (PLY_NAMES[code].encode(), pname))
            else:
                head.append(b"property list %s %s %s" % (PLY_NAMES[ccode].encode(),
                                                         PLY_NAMES[code].encode(), pname))
    out = bytearray(b"\n".join(head) + b"\nend_header\n")
    square = rng.random() < 0.5                  # all faces triangles (the fast path)
    for name, count, props in elements:
        for _ in range(count):
            row = []
            for pname, code, ccode in props:
                if ccode is None:
                    v = rand_value(rng, code, binary)
                    row.append(struct.pack(e + code, v) if binary else fmt_value(v, code))
                    continue
                k = 3 if square else int(rng.integers(0, 5))
                if name == b"face":
                    items = [int(i) for i in rng.integers(0, n, k)]
                else:
                    items = [int(i) for i in rng.integers(-5, 5, k)]
                if binary:
                    row.append(struct.pack(e + ccode + code * k, k, *items))
                else:
                    row.append(b" ".join([str(k).encode()] + [str(i).encode() for i in items]))
            out += b"".join(row) if binary else b" ".join(row) + b"\n"
    return bytes(out)


def lzf_compress(data: bytes) -> bytes:
    """A plain LZF encoder (greedy matches of 3+ bytes), for generating compressed PCDs."""
    out, lit, table, i = bytearray(), bytearray(), {}, 0

    def flush():
        if lit:
            out.append(len(lit) - 1)
            out.extend(lit)
            lit.clear()

    while i < len(data):
        match = None
        if i + 2 < len(data):
            key = data[i:i + 3]
            j = table.get(key)
            table[key] = i
            if j is not None and i - j - 1 < 8192:
                length = 3
                while i + length < len(data) and length < 264 and \
                        data[j + length] == data[i + length]:
                    length += 1
                match = (i - j - 1, length)
        if match is None:
            lit.append(data[i])
            i += 1
            if len(lit) == 32:
                flush()
            continue
        flush()
        off, length = match
        if length - 2 < 7:
            out += bytes([((length - 2) << 5) | (off >> 8), off & 255])
        else:
            out += bytes([(7 << 5) | (off >> 8), length - 9, off & 255])
        i += length
    flush()
    return bytes(out)


def gen_pcd(rng: np.random.Generator, kind: str) -> bytes:
    n = int(rng.integers(0, 9)) if rng.random() < 0.9 else 0
    xyz = rng.choice(["f", "d"]) if rng.random() < 0.8 else str(rng.choice(list("bhiBHI")))
    fields = [(b"x", xyz, 1), (b"y", xyz, 1), (b"z", xyz, 1)]
    extras = [(b"normal_x", "f", 1), (b"rgb", "I", 1), (b"rgba", "f", 1), (b"intensity", "f", 1),
              (b"label", "I", 1), (b"ring", "H", 1), (b"t", "d", 1), (b"id", "q", 1),
              (b"_", "B", 3), (b"fpfh", "f", 3), (b"uid", "Q", 1)]
    for i in rng.choice(len(extras), int(rng.integers(0, 4)), replace=False):
        fields.append(extras[i])
    order = list(range(len(fields)))
    rng.shuffle(order)
    fields = [fields[i] for i in order]
    size = {"f": 4, "d": 8, "b": 1, "B": 1, "h": 2, "H": 2, "i": 4, "I": 4, "q": 8, "Q": 8}
    tcode = {"f": b"F", "d": b"F", "b": b"I", "h": b"I", "i": b"I", "q": b"I", "B": b"U",
             "H": b"U", "I": b"U", "Q": b"U"}
    width, height = n, 1
    if n in (4, 6, 8) and rng.random() < 0.3:
        width, height = 2, n // 2
    dkind = {"pcd_ascii": b"ascii", "pcd_binary": b"binary",
             "pcd_compressed": b"binary_compressed"}[kind]
    head = [b"# .PCD v0.7 - fuzz", b"VERSION 0.7",
            b"FIELDS " + b" ".join(f[0] for f in fields),
            b"SIZE " + b" ".join(str(size[f[1]]).encode() for f in fields),
            b"TYPE " + b" ".join(tcode[f[1]] for f in fields),
            b"COUNT " + b" ".join(str(f[2]).encode() for f in fields),
            b"WIDTH %d" % width, b"HEIGHT %d" % height, b"VIEWPOINT 0 0 0 1 0 0 0",
            b"POINTS %d" % n, b"DATA " + dkind]
    out = b"\n".join(head) + b"\n"
    vals = [[[rand_value(rng, c, True) for _ in range(k)] for _, c, k in fields]
            for _ in range(n)]
    if dkind == b"ascii":
        rows = [b" ".join(fmt_value(v, c) for (_, c, _), vs in zip(fields, r) for v in vs)
                for r in vals]
        return out + b"".join(r + b"\n" for r in rows)
    if dkind == b"binary":
        return out + b"".join(struct.pack("<" + c * k, *vs) for r in vals
                              for (_, c, k), vs in zip(fields, r))
    soa = b"".join(struct.pack("<" + c * (k * n), *[v for r in vals for v in r[j]])
                   for j, (_, c, k) in enumerate(fields))
    comp = lzf_compress(soa) if soa else b""
    return out + struct.pack("<II", len(comp), len(soa)) + comp


def gen_text(rng: np.random.Generator, kind: str) -> bytes:
    n = int(rng.integers(1, 9))
    width = {"xyz": int(rng.integers(3, 6)), "xyzn": 6, "xyzrgb": 6,
             "pts": int(rng.choice([3, 4, 6, 7]))}[kind]
    rows = []
    for _ in range(n):
        row = [fmt_value(rand_value(rng, "d", False), "d") for _ in range(width)]
        if kind == "pts" and width in (6, 7):
            row[width - 3:] = [str(int(v)).encode() for v in rng.integers(0, 256, 3)]
        rows.append(b"\t".join(row) if rng.random() < 0.2 else b" ".join(row))
    if kind == "pts" and rng.random() < 0.6:
        rows.insert(0, str(n).encode())
    end = b"\r\n" if rng.random() < 0.2 else b"\n"
    body = end.join(rows)
    return body + (end if rng.random() < 0.8 else b"")


def generate(rng: np.random.Generator, kind: str) -> bytes:
    if kind.startswith("ply"):
        return gen_ply(rng, kind)
    if kind.startswith("pcd"):
        return gen_pcd(rng, kind)
    return gen_text(rng, kind)


def _header_end(data: bytes) -> int:
    for marker in (b"end_header\n", b"\nDATA "):
        i = data.find(marker)
        if i >= 0:
            j = data.find(b"\n", i + 1)
            return j + 1 if j >= 0 else len(data)
    return 0


def mutate(rng: np.random.Generator, data: bytes) -> bytes:
    """One random change to the header or the body."""
    cut = _header_end(data)
    op = int(rng.integers(0, 14))
    if op < 5 and cut:                                         # the header, line by line
        lines = data[:cut].split(b"\n")[:-1]
        i = int(rng.integers(0, len(lines)))
        tok = lines[i].split()
        if op == 0 and tok:                                    # a number in it changes
            nums = [k for k, t in enumerate(tok) if t.isdigit()]
            if nums:
                k = int(rng.choice(nums))
                tok[k] = str(max(0, int(tok[k]) + int(rng.choice([-1, 1, 2, -2, 1000000]))
                                 )).encode() if rng.random() < 0.8 else b"0"
                lines[i] = b" ".join(tok)
        elif op == 1 and tok:                                  # a word changes
            k = int(rng.integers(0, len(tok)))
            tok[k] = bytes(rng.choice([b"list", b"uchar", b"float", b"double", b"int", b"x",
                                       b"F", b"U", b"I", b"8", b"1", b"ascii", b"vertex",
                                       b"face", b"binary", b"z", b"short", b"uint"]))
            lines[i] = b" ".join(tok)
        elif op == 2:                                          # a line repeated
            lines.insert(i, lines[i])
        elif op == 3:                                          # a line dropped
            del lines[i]
        else:                                                  # two lines swapped
            j = int(rng.integers(0, len(lines)))
            lines[i], lines[j] = lines[j], lines[i]
        return b"\n".join(lines) + b"\n" + data[cut:]
    if op < 5:
        op = 5
    body = bytearray(data)
    pos = int(rng.integers(cut, len(body) + 1)) if len(body) >= cut else len(body)
    if op == 5 and body:                                       # a bit flips
        k = int(rng.integers(cut, len(body))) if len(body) > cut else 0
        body[k] ^= 1 << int(rng.integers(0, 8))
    elif op == 6 and body:                                     # a byte changes
        k = int(rng.integers(0, len(body)))
        body[k] = int(rng.integers(0, 256))
    elif op == 7:                                              # cut short
        del body[pos:]
    elif op == 8:                                              # bytes appended
        body += bytes(rng.choice([b"\n", b"\x00" * 5, b" ", b"1 2 3\n", b"\x01\x02"]))
    elif op == 9:                                              # a chunk inserted
        body[pos:pos] = bytes(rng.integers(0, 256, int(rng.integers(1, 9)), dtype=np.uint8))
    elif op == 10:                                             # a chunk deleted
        del body[pos:pos + int(rng.integers(1, 9))]
    else:                                                      # a token replaced (text)
        spans = [m.span() for m in re.finditer(rb"[^ \t\r\n]+", bytes(body[cut:]))]
        if spans:
            a, b = spans[int(rng.integers(0, len(spans)))]
            new = bytes(rng.choice(WEIRD)) if op != 13 else b"\n"
            body[cut + a:cut + b] = new
    return bytes(body)


def make_case(seed: int, index: int) -> tuple[str, bytes]:
    """Case ``index`` of the run seeded ``seed``: (suffix, file bytes)."""
    rng = np.random.default_rng([seed, index])
    kind = KINDS[index % len(KINDS)]
    data = generate(rng, kind)
    for _ in range(int(rng.choice([0, 1, 1, 2, 3]))):
        data = mutate(rng, data)
    return SUFFIX[kind], data


def check_case(path: Path, data: bytes, read=read_arrays) -> str:
    """Write ``data`` to ``path`` and read it: 'accepted' or 'refused' where the reader and
    the reference agree; Mismatch where they do not; any other exception of the reader
    propagates."""
    path.write_bytes(data)
    try:
        want = reference(path.suffix, data)
    except Refused as e:
        want, why = None, str(e)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            warnings.simplefilter("ignore", CloudFileWarning)
            got = read(path).positions
    except CloudFileError as e:
        if want is not None:
            raise Mismatch(f"the reader refused a file the reference reads: {e}") from None
        return "refused"
    if want is None:
        raise Mismatch(f"the reader accepted a file the reference refuses ({why}): "
                       f"{got!r}")
    if got.dtype != want.dtype or got.shape != want.shape or \
            not np.array_equal(got, want, equal_nan=True):
        raise Mismatch(f"the reader returned {got!r}, the file holds {want!r}")
    return "accepted"


def run(seed: int, cases: int, folder: Path, start: int = 0) -> tuple[dict, list]:
    """Counts of each outcome and the failures (index, suffix, message) of a run."""
    counts = {"accepted": 0, "refused": 0, "failures": 0}
    failures = []
    for i in range(start, start + cases):
        suffix, data = make_case(seed, i)
        try:
            counts[check_case(folder / f"case{suffix}", data)] += 1
        except Exception as e:                       # noqa: BLE001 - a failure to report
            counts["failures"] += 1
            failures.append((i, suffix, f"{type(e).__name__}: {e}"[:400]))
    return counts, failures


# --- the tests --------------------------------------------------------------------------

def test_every_generated_file_is_refused_or_read_exactly(tmp_path):
    counts, failures = run(0, CASES, tmp_path)
    assert not failures, "\n".join(f"case {i} ({s}): {m}" for i, s, m in failures[:5])
    # both outcomes are exercised, so the comparison is not vacuous
    assert counts["accepted"] >= CASES // 5 and counts["refused"] >= CASES // 5, counts


def test_every_format_and_mutation_kind_is_generated():
    kinds = {make_case(0, i)[0] for i in range(CASES)}
    assert kinds == set(SUFFIX.values())
    valid = sum(1 for i in range(CASES) if _reference_ok(*make_case(0, i)))
    assert 0 < valid < CASES


def _reference_ok(suffix: str, data: bytes) -> bool:
    try:
        reference(suffix, data)
    except Refused:
        return False
    return True


@pytest.mark.parametrize("bad", ["garbage", "refuses", "crashes"])
def test_the_check_catches_a_reader_that_lies_refuses_or_crashes(tmp_path, bad):
    # the suite can fail: a reader with each kind of fault is caught on the first files
    def reader(path):
        got = read_arrays(path)
        if bad == "garbage":
            pos = got.positions.copy()
            pos[-1, 0] = 12345.0
            return type(got)(pos)
        if bad == "refuses":
            raise CloudFileError("no")
        raise IndexError("a crash")

    data = b"ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\n" \
           b"property float z\nend_header\n1 2 3\n4 5 6\n"
    with pytest.raises(Mismatch if bad != "crashes" else IndexError):
        check_case(tmp_path / "a.ply", data, read=reader)


def test_the_lzf_encoder_and_decoders_agree():
    from o3d_cpun.io.pcd import _lzf_decompress
    rng = np.random.default_rng(1)
    for _ in range(20):
        raw = bytes(rng.integers(0, 4, int(rng.integers(1, 3000)), dtype=np.uint8))
        comp = lzf_compress(raw)
        assert len(comp) < len(raw) or len(raw) < 64          # it does compress
        assert lzf_decompress(comp, len(raw)) == raw == _lzf_decompress(comp, len(raw))
