"""Readers of the files laser-scanning pipelines hand over: LAS / LAZ and E57.

Optional: ``pip install 'o3d-cpun[las]'`` (laspy with its lazrs backend, for .las and
.laz) and ``pip install 'o3d-cpun[e57]'`` (pye57, for .e57). The packages are imported
inside the readers; a missing one raises an ImportError naming the extra.

The rules of :mod:`o3d_cpun.io` hold here too: a file is returned exactly as written, or
refused with :class:`~o3d_cpun.errors.CloudFileError` naming the file and the cause.

LAS / LAZ

* positions : (n, 3) float64, ``X * scale + offset`` as the header declares (what
  laspy's ``las.x`` gives);
* colours (point formats 2, 3, 5, 7, 8, 10): the 16-bit red, green, blue divided by
  65535, float64 in [0, 1]; where no value exceeds 255 a :class:`CloudFileWarning` says
  the colours look 8-bit (they are still read as the standard says, 16-bit);
* attributes ``intensity`` (n, 1) uint16 and ``classification`` (n, 1) uint8, and every
  registered extra-bytes dimension under its name (scaled ones as float64; a name a PLY
  header cannot hold gets ``_`` for its spaces, with a warning); extra dimensions
  ``NormalX/Y/Z``, ``normal_x/y/z`` or ``nx/ny/nz`` (any case) are the normals;
* refused: a file that does not begin with ``LASF``, a point block shorter than the
  header declares (a cut file), more than 4096 bytes of non-padding after it that no
  extended record accounts for, a LAZ stream that does not decompress.

E57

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
  page checksum that does not match, a scan that yields fewer records than it declares.
"""

from __future__ import annotations

import os
import re
import sys
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .io import _MAX_PADDING, _PADDING, CloudArrays, CloudFileWarning, _err, _open
from .optional import require

__all__ = ["read_scan", "read_las", "read_e57"]

#: Extra-bytes names (lower case) that are the three components of a normal.
_LAS_NORMALS = (("normalx", "normaly", "normalz"), ("normal_x", "normal_y", "normal_z"),
                ("nx", "ny", "nz"))
_HEADER_NAME = re.compile(r"[!-~]+")
#: Bytes of the smallest LAS header (versions 1.0 to 1.2).
_LAS_HEADER = 227
#: Points copied from libE57 per read call (bounds the buffer memory of huge scans).
_E57_CHUNK = 1 << 20


def read_scan(path: str | os.PathLike) -> CloudArrays:
    """A .las, .laz or .e57 file as :class:`~o3d_cpun.io.CloudArrays` (see the module's
    rules); :func:`o3d_cpun.io.read_arrays` and :func:`~o3d_cpun.io.read_cloud` call it."""
    path = Path(path)
    if path.suffix.lower() == ".e57":
        return read_e57(path)
    return read_las(path)


# --- LAS / LAZ ------------------------------------------------------------------------

def _laspy() -> Any:
    return require("laspy", "las", "laspy", " (with the lazrs backend, for .laz)")


def read_las(path: str | os.PathLike) -> CloudArrays:
    """The points of a LAS or LAZ file.

    Returns
    -------
    CloudArrays with positions (n, 3) float64, colours (n, 3) float64 in [0, 1] or None,
    normals (n, 3) or None, attributes ``intensity`` (n, 1) uint16, ``classification``
    (n, 1) uint8 and the extra-bytes dimensions.

    Raises
    ------
    ImportError : laspy (or, for compressed points, a LAZ backend) is not installed.
    CloudFileError : not a LAS file, a cut or corrupt one.
    """
    path = Path(path)
    laspy = _laspy()
    with _open(path) as f:
        size = os.fstat(f.fileno()).st_size
        if f.read(4) != b"LASF":
            raise _err(path, "not a LAS file (it does not begin with 'LASF')")
        if size < _LAS_HEADER:
            raise _err(path, f"truncated: a LAS header has {_LAS_HEADER} bytes or more, the file "
                             f"{size}")
        f.seek(0)
        try:
            hdr = laspy.LasHeader.read_from(f)
        except Exception as e:                     # laspy's parse of a corrupt header
            raise _err(path, f"a corrupt LAS header ({_one_line(e)})") from None
        n = int(hdr.point_count)
        if hdr.are_points_compressed:
            if not laspy.LazBackend.detect_available():
                raise ImportError("reading compressed LAS points (LAZ) needs lazrs: pip install "
                                  "'o3d-cpun[las]'")
            _laz_chunks(path, f, size, hdr, n)
        else:
            _las_sizes(path, f, size, hdr, n)
        f.seek(0)
        try:
            las = laspy.read(f, closefd=False)
        except Exception as e:                     # a LAZ stream that does not decompress
            what = "LAZ data" if hdr.are_points_compressed else "LAS file"
            raise _err(path, f"cut or corrupt {what} ({_one_line(e)})") from None
    if len(las.points) != n:
        raise _err(path, f"truncated: the header declares {n} points but {len(las.points)} "
                         "were read")
    return _las_arrays(path, las, hdr)


def _las_sizes(path: Path, f: Any, size: int, hdr: Any, n: int) -> None:
    """Refuse an uncompressed point block that is cut, or followed by more than padding
    before the next structure the header declares (extended records, waveforms)."""
    start, rec = int(hdr.offset_to_point_data), int(hdr.point_format.size)
    end = start + n * rec
    if size < end:
        raise _err(path, f"truncated: the header declares {n} points of {rec} bytes from byte "
                         f"{start} ({end} bytes) but the file has {size} bytes")
    nxt = size
    for at in (getattr(hdr, "start_of_first_evlr", 0) if hdr.number_of_evlrs else 0,
               getattr(hdr, "start_of_waveform_data_packet_record", 0) or 0):
        if at and end <= at < nxt:
            nxt = int(at)
    if nxt - end > 0:
        f.seek(end)
        tail = f.read(min(nxt - end, _MAX_PADDING + 1))
        if len(tail) > _MAX_PADDING or tail.strip(_PADDING):
            raise _err(path, f"the header declares {n} points ({end} bytes with the header) but "
                             f"{nxt - end} more bytes follow them: the header does not "
                             "describe the data")


def _laz_chunks(path: Path, f: Any, size: int, hdr: Any, n: int) -> None:
    """Refuse LAZ data whose LASzip record or chunk table does not match the header: a
    decompressor handed such a table allocates what it declares (tens of gigabytes for a
    few shifted bytes) and aborts the process, where no exception can be caught."""
    vlr = next((v for v in hdr.vlrs if getattr(v, "record_id", None) == 22204
                and getattr(v, "user_id", "") == "laszip encoded"), None)
    if vlr is None:
        raise _err(path, "the header declares compressed points but the file has no LASzip "
                         "record (a corrupt file)")
    if n == 0:
        return
    try:
        lazrs = __import__("lazrs")
    except ImportError:                          # another backend: it does its own checks
        return
    try:
        laz = lazrs.LazVlr(bytes(vlr.record_data))
        rec, per = int(laz.item_size()), int(laz.chunk_size())
        variable = bool(laz.uses_variable_size_chunks())
    except Exception as e:                       # lazrs's parse of a corrupt record
        raise _err(path, f"a corrupt LASzip record ({_one_line(e)})") from None
    if rec != int(hdr.point_format.size):
        raise _err(path, f"the LASzip record describes points of {rec} bytes, the header "
                         f"{int(hdr.point_format.size)}: a corrupt file")
    start = int(hdr.offset_to_point_data)
    f.seek(start)
    at = int.from_bytes(f.read(8), "little", signed=True)
    if at == -1 and size >= 8:                   # written last by a streaming writer
        f.seek(size - 8)
        at = int.from_bytes(f.read(8), "little", signed=True)
    if not start + 8 <= at <= size - 8:
        raise _err(path, f"cut or corrupt LAZ data (its chunk table would begin at byte {at}; "
                         f"the points begin at {start}, the file has {size} bytes)")
    f.seek(at)
    version, count = (int.from_bytes(f.read(4), "little") for _ in range(2))
    want = f"1 to {n}" if variable else str(-(-n // max(per, 1)))
    if version != 0 or (not 1 <= count <= n if variable else count != int(want)):
        raise _err(path, f"cut or corrupt LAZ data (its chunk table lists {count} chunk(s) "
                         f"where {n} points make {want})")
    f.seek(start)
    try:
        table = lazrs.read_chunk_table(f, laz)
    except Exception as e:                       # a chunk table that does not decode
        raise _err(path, f"cut or corrupt LAZ data ({_one_line(e)})") from None
    packed = sum(int(b) for _, b in table)
    points = sum(int(k) for k, _ in table)
    if packed != at - start - 8 or (variable and points != n):
        raise _err(path, f"cut or corrupt LAZ data (its chunk table lists {packed} bytes"
                         + (f" of {points} points" if variable else "")
                         + f" where the file has {at - start - 8}"
                         + (f" and the header declares {n} points)" if variable else ")"))


def _las_arrays(path: Path, las: Any, hdr: Any) -> CloudArrays:
    n = len(las.points)
    pos = np.empty((n, 3), np.float64)
    for j, raw in enumerate((las.X, las.Y, las.Z)):
        pos[:, j] = np.asarray(raw).astype(np.float64) * float(hdr.scales[j]) \
            + float(hdr.offsets[j])
    _las_bounds(path, pos, hdr)
    names = set(las.point_format.dimension_names)
    colors = None
    if {"red", "green", "blue"} <= names:
        rgb = np.stack([np.asarray(las[c]) for c in ("red", "green", "blue")], axis=1)
        top = int(rgb.max()) if n else 0
        if 0 < top <= 255:
            _warn(f"{path}: the colours use only 0..{top} of their 16 bits (8-bit values "
                  "in a LAS file?); read as 16-bit as the standard says, so they come out "
                  "dark")
        colors = rgb.astype(np.float64) / 65535.0
    attrs: dict[str, np.ndarray] = {
        "intensity": np.asarray(las.intensity).astype(np.uint16).reshape(n, 1),
        "classification": np.asarray(las.classification).astype(np.uint8).reshape(n, 1)}
    extra = {}
    for dim in las.point_format.extra_dimensions:
        if dim.name == "ExtraBytes" and "Un-registered" in (dim.description or ""):
            _warn(f"{path}: {dim.num_elements} extra byte(s) per point without a declared "
                  "type (no extra-bytes record) are not read")
            continue
        extra[dim.name] = np.asarray(las[dim.name])
    normals = None
    lower = {k.lower(): k for k in extra}
    for group in _LAS_NORMALS:
        if all(g in lower for g in group):
            cols = [extra.pop(lower[g]) for g in group]
            normals = np.stack(cols, axis=1)
            if normals.dtype.kind != "f":
                normals = normals.astype(np.float64)
            break
    for name, v in extra.items():
        key = name if _HEADER_NAME.fullmatch(name) else \
            re.sub(r"[^!-~]", "_", name).strip("_") or "extra"
        while key in attrs:
            key += "_extra"
        if key != name:
            _warn(f"{path}: the extra dimension {name!r} is read as {key!r} (a name PLY "
                  "and PCD headers can hold)")
        attrs[key] = v.reshape(n, -1)
    return CloudArrays(pos, normals, colors, attrs)


def _las_bounds(path: Path, pos: np.ndarray, hdr: Any) -> None:
    """Warn where points lie outside the bounds the header declares (a stale header, or
    a corrupt point block that still parsed)."""
    if pos.shape[0] == 0:
        return
    lo, hi = np.asarray(hdr.mins, np.float64), np.asarray(hdr.maxs, np.float64)
    tol = np.abs(np.asarray(hdr.scales, np.float64)) + 1e-9 * np.maximum(np.abs(lo),
                                                                         np.abs(hi))
    out = (pos.min(axis=0) < lo - tol) | (pos.max(axis=0) > hi + tol)
    if out.any():
        axes = ", ".join("xyz"[k] for k in np.nonzero(out)[0])
        _warn(f"{path}: points lie outside the bounds the header declares ({axes}): a "
              "stale header or a corrupt file")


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
        scans = _e57_scans(path, lib, imf)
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


def _e57_scans(path: Path, lib: Any, imf: Any) -> list[dict[str, Any]]:
    root = imf.root()
    if not root.isDefined("data3D"):
        return []
    data3d = lib.VectorNode(root.get("data3D"))
    return [_e57_scan(path, lib, imf, lib.StructureNode(data3d.get(i)), i)
            for i in range(data3d.childCount())]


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


def _e57_scan(path: Path, lib: Any, imf: Any, scan: Any, index: int) -> dict[str, Any]:
    points = lib.CompressedVectorNode(scan.get("points"))
    proto = lib.StructureNode(points.prototype())
    fields = {proto.get(i).elementName(): proto.get(i) for i in range(proto.childCount())}
    n = int(points.childCount())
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


def _warn(message: str) -> None:
    """A CloudFileWarning attributed to the first caller outside the readers."""
    level, frame = 2, sys._getframe(1)
    while frame is not None and os.path.basename(frame.f_code.co_filename) in _READERS \
            and os.path.dirname(frame.f_code.co_filename) == _HERE:
        level, frame = level + 1, frame.f_back
    warnings.warn(message, CloudFileWarning, stacklevel=level)


_HERE = os.path.dirname(os.path.abspath(__file__))
_READERS = ("io.py", "io_scanners.py")


def _one_line(e: BaseException) -> str:
    """The first line of an exception's text (libE57's run to many)."""
    text = str(e).strip().split("\n", 1)[0].strip()
    return text or type(e).__name__
