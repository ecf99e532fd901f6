"""Reading E57 files with pye57's libE57 (optional extra ``e57``).

* every scan of ``data3D``, in order, in the file's coordinate frame: each scan's pose
  (its unit quaternion and translation) is applied to its points and normals; spherical
  coordinates (range, azimuth, elevation) are converted to cartesian. A file of several
  scans gives one cloud and a :class:`CloudFileWarning` saying so;
* points whose ``cartesianInvalidState`` / ``sphericalInvalidState`` is not 0 (no
  measured point there) are left out, with a warning giving their count;
* positions : (n, 3) float64; colours ``colorRed/Green/Blue`` scaled by the scan's
  ``colorLimits`` (else the limits of the fields) to float64 in [0, 1] (a value outside
  them is refused); ``intensity`` as an (n, 1) attribute as written (float32 for
  single-precision fields); normals from the ``nor:normalX/Y/Z`` extension fields;
* a field only some scans have is not read (with a warning);
* refused: no ``ASTM-E57`` signature, a length other than the header's (a cut file), a
  page checksum that does not match, a scan that yields fewer records than it declares,
  a record count that is no plain number (``"300x"``, ``"3e99"``) or that is smaller than
  the records its data holds.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from ..optional import require
from .common import CloudArrays, _err, _one_line, _open, _warn


#: Points copied from libE57 per read call (bounds the buffer memory of huge scans).
_E57_CHUNK = 1 << 20


# --- E57 ------------------------------------------------------------------------------

def _libe57() -> Any:
    return require("pye57.libe57", "e57", "pye57")


def read_e57(path: str | os.PathLike) -> CloudArrays:
    """The points of every scan of an E57 file, in the file's coordinate frame.

    Returns
    -------
    CloudArrays with positions (n, 3) float64, colours (n, 3) float64 in [0, 1] or None,
    normals (n, 3) float64 or None, attribute ``intensity`` (n, 1) where every scan has
    it.

    Raises
    ------
    ImportError : pye57 is not installed.
    CloudFileError : not an E57 file, a cut or corrupt one, a scan without coordinates.
    """
    path = Path(path)
    lib = _libe57()
    with _open(path) as f:
        if f.read(8) != b"ASTM-E57":
            raise _err(path, "not an E57 file (it does not begin with 'ASTM-E57')")
    # libE57 itself, not pye57.E57: that reads colours as uint8 and intensity as float32
    # whatever the file's types, and refuses fields it does not know (the normals)
    try:
        imf = lib.ImageFile(str(path), "r")
    except lib.E57Exception as e:
        raise _err(path, _e57_problem(e)) from None
    try:
        declared = _e57_declared(path)
        scans = _e57_scans(path, lib, imf, declared)
    except lib.E57Exception as e:
        raise _err(path, _e57_problem(e)) from None
    finally:
        imf.close()
    return _e57_merge(path, scans)


def _e57_problem(e: Exception) -> str:
    msg = _one_line(e)
    if "ErrorBadFileLength" in msg:
        return "truncated or padded: the file's length is not the one its header declares"
    if "ErrorBadChecksum" in msg:
        return "a corrupt E57 file (a page checksum does not match)"
    if "ErrorBadFileSignature" in msg:
        return "not an E57 file (its signature is wrong)"
    return f"a corrupt E57 file (libE57: {msg})"


def _e57_scans(path: Path, lib: Any, imf: Any,
               declared: list[tuple[str, int]]) -> list[dict[str, Any]]:
    root = imf.root()
    if not root.isDefined("data3D"):
        return []
    data3d = lib.VectorNode(root.get("data3D"))
    return [_e57_scan(path, lib, imf, lib.StructureNode(data3d.get(i)), i,
                      declared[i] if i < len(declared) else None)
            for i in range(data3d.childCount())]


# --- what the file declares, checked against its data ---------------------------------
# libE57 takes a record count of "300x" as 300 and "3e99" as 3, and reads only as many
# records as declared: a header that under-declares its points would drop the rest. The
# XML's counts are therefore read here, and each scan's binary section is walked packet
# by packet (E57 standard, section 9) to count the records its data holds.

_PAGE, _PAGE_DATA = 1024, 1020


def _logical(f: Any, offset: int, size: int) -> bytes:
    """``size`` bytes of the file's logical stream (every page without its 4-byte
    checksum) from the logical ``offset``."""
    out = bytearray()
    while size > 0:
        page, within = divmod(offset, _PAGE_DATA)
        f.seek(page * _PAGE + within)
        chunk = f.read(min(size, _PAGE_DATA - within))
        if not chunk:
            break
        out += chunk
        offset += len(chunk)
        size -= len(chunk)
    return bytes(out)


def _to_logical(physical: int) -> int:
    page, within = divmod(physical, _PAGE)
    return page * _PAGE_DATA + within


def _e57_declared(path: Path) -> list[tuple[str, int]]:
    """(recordCount as written, the binary section's physical offset) of each compressed
    vector of points, in the XML's order (the order of ``data3D``). A count that is not
    a plain decimal number is refused."""
    import re
    with _open(path) as f:
        head = _logical(f, 0, 48)
        if len(head) < 48:
            raise _err(path, "truncated: shorter than an E57 header")
        xml_at, xml_len = int.from_bytes(head[24:32], "little"), \
            int.from_bytes(head[32:40], "little")
        if xml_len > (1 << 30):
            raise _err(path, f"a corrupt E57 header (an XML section of {xml_len} bytes)")
        xml = _logical(f, _to_logical(xml_at), xml_len)
    out = []
    for i, tag in enumerate(re.findall(rb"<points\b[^>]*>", xml)):
        if b'"CompressedVector"' not in tag:
            continue
        count = re.search(rb'recordCount="([^"]*)"', tag)
        offset = re.search(rb'fileOffset="([^"]*)"', tag)
        text = count.group(1).decode("utf-8", "replace") if count else ""
        if not re.fullmatch(r"[0-9]{1,19}", text):
            raise _err(path, f"E57 scan {len(out)} declares recordCount={text!r}: not a count "
                             "of points (a corrupt header)")
        off = offset.group(1).decode("ascii", "replace") if offset else ""
        out.append((text, int(off) if off.isdigit() else -1))
    return out


def _e57_records_in_data(path: Path, section: int, bits: list[int]) -> int | None:
    """The records the binary section at physical offset ``section`` holds: its data
    packets' bytestreams summed per field, divided by each field's bits per record
    (``bits``, in the prototype's order; 0 where unknown); the most any field holds.
    None where the section cannot be walked (then libE57's own checks stand)."""
    totals = [0] * len(bits)
    with _open(path) as f:
        start = _to_logical(section)
        head = _logical(f, start, 32)
        if len(head) < 32 or head[0] != 1:
            return None
        length = int.from_bytes(head[8:16], "little")
        pos = _to_logical(int.from_bytes(head[16:24], "little"))
        end = start + length
        while pos < end:
            ph = _logical(f, pos, 6)
            if len(ph) < 6:
                return None
            kind, size = ph[0], int.from_bytes(ph[2:4], "little") + 1
            if kind == 1:                                  # a data packet
                streams = int.from_bytes(ph[4:6], "little")
                lens = _logical(f, pos + 6, 2 * streams)
                if streams != len(bits) or len(lens) < 2 * streams:
                    return None
                for k in range(streams):
                    totals[k] += int.from_bytes(lens[2 * k:2 * k + 2], "little")
            elif kind not in (0, 2):                       # index, empty packets
                return None
            pos += size
    counts = [8 * t // b for t, b in zip(totals, bits) if b >= 8]
    return max(counts) if counts else None


def _typed(lib: Any, node: Any) -> Any:
    """The node as its own class (FloatNode, IntegerNode...)."""
    cast = {lib.NodeType.E57_FLOAT: lib.FloatNode, lib.NodeType.E57_INTEGER: lib.IntegerNode,
            lib.NodeType.E57_SCALED_INTEGER: lib.ScaledIntegerNode,
            lib.NodeType.E57_STRUCTURE: lib.StructureNode}
    return cast[node.type()](node) if node.type() in cast else node


def _number(lib: Any, node: Any) -> float:
    n = _typed(lib, node)
    if isinstance(n, lib.ScaledIntegerNode):
        return float(n.scaledValue())
    return float(n.value())


def _field_buffer(lib: Any, node: Any) -> tuple[np.dtype, np.dtype]:
    """(type libE57 fills, type returned) for a prototype field."""
    n = _typed(lib, node)
    if isinstance(n, lib.FloatNode):
        single = n.precision() == lib.FloatPrecision.E57_SINGLE
        return (np.dtype(np.float32),) * 2 if single else (np.dtype(np.float64),) * 2
    if isinstance(n, lib.IntegerNode):
        lo, hi = int(n.minimum()), int(n.maximum())
        out = next((np.dtype(t) for t in (np.uint8, np.uint16, np.int32)
                    if np.iinfo(t).min <= lo and hi <= np.iinfo(t).max), np.dtype(np.int64))
        # 'q': the binding reads NumPy's int64 ('l') as a 32-bit long
        return np.dtype(np.longlong), out
    return np.dtype(np.float64), np.dtype(np.float64)     # scaled integers, scaled


def _e57_scan(path: Path, lib: Any, imf: Any, scan: Any, index: int,
              declared: tuple[str, int] | None = None) -> dict[str, Any]:
    points = lib.CompressedVectorNode(scan.get("points"))
    proto = lib.StructureNode(points.prototype())
    fields = {proto.get(i).elementName(): proto.get(i) for i in range(proto.childCount())}
    n = int(points.childCount())
    if declared is not None:
        if int(declared[0]) != n:
            raise _err(path, f"E57 scan {index} declares recordCount={declared[0]!r}, read by "
                             f"libE57 as {n}: a corrupt header")
        if declared[1] >= 0:
            bits = [_field_bits(lib, proto.get(i)) for i in range(proto.childCount())]
            held = _e57_records_in_data(path, declared[1], bits)
            if held is not None and held > n:
                raise _err(path, f"E57 scan {index} declares {n} points but its data holds "
                                 f"{held}: a corrupt header (the rest would be dropped)")
    if {"cartesianX", "cartesianY", "cartesianZ"} <= set(fields):
        coords, state = ("cartesianX", "cartesianY", "cartesianZ"), "cartesianInvalidState"
    elif {"sphericalRange", "sphericalAzimuth", "sphericalElevation"} <= set(fields):
        coords = ("sphericalRange", "sphericalAzimuth", "sphericalElevation")
        state = "sphericalInvalidState"
    else:
        raise _err(path, f"E57 scan {index} has neither cartesian nor spherical coordinates "
                         f"(its fields: {sorted(fields)})")
    _e57_plausible(path, lib, [fields[c] for c in coords], n, index)
    wanted = list(coords)
    optional = {"colors": ("colorRed", "colorGreen", "colorBlue"), "intensity": ("intensity",),
                "normals": ("nor:normalX", "nor:normalY", "nor:normalZ")}
    for group in optional.values():
        if all(g in fields for g in group):
            wanted += group
    wanted += [f for f in (state, "isColorInvalid", "isIntensityInvalid") if f in fields]
    arrays = _e57_read(path, lib, imf, points, fields, wanted, n, index)

    keep = arrays[state] == 0 if state in arrays else np.ones(n, bool)
    out: dict[str, Any] = {"index": index, "n": n, "dropped": int(n - keep.sum()),
                           "has": {k for k, g in optional.items() if g[0] in arrays}}
    c = [arrays[k][keep].astype(np.float64) for k in coords]
    if coords[0] == "sphericalRange":
        r, az, el = c
        c = [r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el)]
    pos = np.stack(c, axis=1)
    rot, shift = _e57_pose(path, lib, scan, index)
    if rot is not None:
        pos = pos @ rot.T
    if shift is not None:
        pos = pos + shift
    out["positions"] = pos
    if "normals" in out["has"]:
        nrm = np.stack([arrays[k][keep].astype(np.float64) for k in optional["normals"]],
                       axis=1)
        out["normals"] = nrm @ rot.T if rot is not None else nrm
    if "colors" in out["has"]:
        out["colors"] = np.stack([_e57_color(path, lib, scan, fields, arrays[k][keep], k,
                                             index) for k in optional["colors"]], axis=1)
    if "intensity" in out["has"]:
        out["intensity"] = arrays["intensity"][keep]
    for flag in ("isColorInvalid", "isIntensityInvalid"):
        if flag in arrays and (arrays[flag][keep] != 0).any():
            _warn(f"{path}: E57 scan {index}: {int((arrays[flag][keep] != 0).sum())} "
                  f"point(s) are marked {flag}; their values are read as written")
    return out


def _field_bits(lib: Any, node: Any) -> int:
    """Bits a record of the field ``node`` takes in its bytestream (0 where not known)."""
    c = _typed(lib, node)
    if isinstance(c, lib.FloatNode):
        return 32 if c.precision() == lib.FloatPrecision.E57_SINGLE else 64
    if isinstance(c, (lib.IntegerNode, lib.ScaledIntegerNode)):
        return int(c.maximum() - c.minimum()).bit_length()
    return 0


def _e57_plausible(path: Path, lib: Any, coords: list[Any], n: int, index: int) -> None:
    """Refuse a record count the file is too short to hold (a corrupt count would be
    allocated before libE57 finds the data missing)."""
    bits = 0
    for node in coords:
        c = _typed(lib, node)
        if isinstance(c, lib.FloatNode):
            bits += 32 if c.precision() == lib.FloatPrecision.E57_SINGLE else 64
        elif isinstance(c, (lib.IntegerNode, lib.ScaledIntegerNode)):
            bits += int(c.maximum() - c.minimum()).bit_length()
    size = path.stat().st_size
    if bits and n * bits > 8 * size:
        raise _err(path, f"truncated or corrupt: E57 scan {index} declares {n} points of "
                         f"{bits} coordinate bits, more than the file's {size} bytes hold")


def _e57_read(path: Path, lib: Any, imf: Any, points: Any, fields: dict[str, Any],
              wanted: list[str], n: int, index: int) -> dict[str, np.ndarray]:
    """The ``wanted`` fields of a scan's n records, read in chunks."""
    types = {k: _field_buffer(lib, fields[k]) for k in wanted}
    out = {k: np.empty(n, types[k][1]) for k in wanted}
    if n == 0:
        return out
    cap = min(n, _E57_CHUNK)
    bufs = {k: np.empty(cap, types[k][0]) for k in wanted}
    vec = lib.VectorSourceDestBuffer()
    for k in wanted:
        vec.append(lib.SourceDestBuffer(imf, k, bufs[k], cap, True, True))
    reader = points.reader(vec)
    got = 0
    try:
        while got < n:
            k = int(reader.read())
            if k <= 0:
                break
            k = min(k, n - got)
            for name in wanted:
                out[name][got:got + k] = bufs[name][:k]
            got += k
    finally:
        reader.close()
    if got != n:
        raise _err(path, f"truncated: E57 scan {index} declares {n} points but {got} could be "
                         "read")
    return out


def _e57_pose(path: Path, lib: Any, scan: Any, index: int
              ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """(rotation matrix or None for none, translation or None) of a scan's pose."""
    if not scan.isDefined("pose"):
        return None, None
    pose = lib.StructureNode(scan.get("pose"))
    rot = shift = None
    if pose.isDefined("rotation"):
        q = lib.StructureNode(pose.get("rotation"))
        w, x, y, z = (_number(lib, q.get(k)) if q.isDefined(k) else 0.0
                      for k in ("w", "x", "y", "z"))
        norm = float(np.sqrt(w * w + x * x + y * y + z * z))
        if not np.isfinite(norm) or norm < 1e-12:
            raise _err(path, f"E57 scan {index}: the pose's rotation quaternion is "
                             f"({w}, {x}, {y}, {z}), not a rotation")
        if (x, y, z) != (0.0, 0.0, 0.0):            # the identity leaves the bits alone
            w, x, y, z = w / norm, x / norm, y / norm, z / norm
            rot = np.array([
                [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    if pose.isDefined("translation"):
        t = lib.StructureNode(pose.get("translation"))
        v = np.array([_number(lib, t.get(k)) if t.isDefined(k) else 0.0 for k in "xyz"])
        if not np.isfinite(v).all():
            raise _err(path, f"E57 scan {index}: the pose's translation {v.tolist()} is not "
                             "finite")
        if v.any():
            shift = v
    return rot, shift


def _e57_color(path: Path, lib: Any, scan: Any, fields: dict[str, Any], v: np.ndarray,
               name: str, index: int) -> np.ndarray:
    """One colour channel scaled to [0, 1] by the scan's colorLimits (else the field's)."""
    lo = hi = None
    if scan.isDefined("colorLimits"):
        lim = lib.StructureNode(scan.get("colorLimits"))
        if lim.isDefined(name + "Minimum") and lim.isDefined(name + "Maximum"):
            lo, hi = (_number(lib, lim.get(name + s)) for s in ("Minimum", "Maximum"))
    if lo is None:
        node = _typed(lib, fields[name])
        if isinstance(node, lib.ScaledIntegerNode):
            lo, hi = float(node.scaledMinimum()), float(node.scaledMaximum())
        else:
            lo, hi = float(node.minimum()), float(node.maximum())
    if not (np.isfinite(lo) and np.isfinite(hi) and hi > lo):
        raise _err(path, f"E57 scan {index}: the {name} limits [{lo:g}, {hi:g}] are empty")
    f = v.astype(np.float64)
    if f.size and (f.min() < lo or f.max() > hi):
        raise _err(path, f"E57 scan {index}: {name} values from {f.min():g} to {f.max():g} lie "
                         f"outside the scan's limits [{lo:g}, {hi:g}]")
    return (f - lo) / (hi - lo)


def _e57_merge(path: Path, scans: list[dict[str, Any]]) -> CloudArrays:
    dropped = sum(s["dropped"] for s in scans)
    if dropped:
        _warn(f"{path}: {dropped} point(s) marked invalid (cartesianInvalidState or "
              "sphericalInvalidState not 0) are not read")
    full = [s for s in scans if s["positions"].shape[0]]
    if len(full) > 1:
        _warn(f"{path}: {len(full)} scans read into one cloud of "
              f"{sum(s['positions'].shape[0] for s in full)} points, in the file's "
              "coordinate frame (each scan's pose applied)")
    if not full:
        return CloudArrays(np.empty((0, 3)))
    common = set.intersection(*(s["has"] for s in full))
    for key in sorted(set.union(*(s["has"] for s in full)) - common):
        k = sum(key in s["has"] for s in full)
        _warn(f"{path}: {key} in {k} of the {len(full)} scans only: not read")

    def cat(key: str) -> np.ndarray | None:
        return np.concatenate([s[key] for s in full]) if key in common or key == "positions" \
            else None

    attrs = {}
    if "intensity" in common:
        attrs["intensity"] = np.concatenate(
            [s["intensity"] for s in full]).astype(
                np.result_type(*(s["intensity"].dtype for s in full))).reshape(-1, 1)
    return CloudArrays(cat("positions"), cat("normals"), cat("colors"), attrs)
