"""PCD files: the header, ascii, binary and binary_compressed (LZF) bodies, 64-bit
integer fields read exactly, and the fields as a cloud."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .common import (_MAX_HEADER, _MAX_PADDING, CloudArrays, _err, _extra_bytes, _open,
                     _plural)
from .ply import _fold_copies
from .text import _as_type, _nonblank_lines, _table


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


def check_pcd_size(path: Path) -> None:
    """Refuse, before the body is read, a binary PCD whose size its header cannot explain
    (shorter than its points need, or longer by more than padding), and a compressed one
    whose size words say more than the file holds."""
    with _open(path) as f:
        head = f.read(_MAX_HEADER)
    hdr = _parse_pcd_header(path, head)
    size = path.stat().st_size
    what = _plural(hdr.points, "point")
    if hdr.kind == "binary":
        need = hdr.data_offset + hdr.points * hdr.row_bytes
    elif hdr.kind == "binary_compressed" and len(head) >= hdr.data_offset + 8:
        comp = int(np.frombuffer(head, "<u4", 1, hdr.data_offset)[0])
        need = hdr.data_offset + 8 + comp
    else:
        return
    if size < need:
        raise _err(path, f"truncated: the header declares {what} ({need} bytes with the "
                         f"header) but the file has {size} bytes")
    if size > need + _MAX_PADDING:
        raise _err(path, f"the header declares {what} ({need} bytes with the header) but the "
                         f"file has {size} bytes: the header does not describe the data")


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
