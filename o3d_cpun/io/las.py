"""Reading LAS and LAZ files with laspy (optional extra ``las``).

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
"""

from __future__ import annotations

import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..optional import require
from .common import _MAX_PADDING, _PADDING, CloudArrays, _err, _one_line, _open, _warn


#: Extra-bytes names (lower case) that are the three components of a normal.
_LAS_NORMALS = (("normalx", "normaly", "normalz"), ("normal_x", "normal_y", "normal_z"),
                ("nx", "ny", "nz"))
_HEADER_NAME = re.compile(r"[!-~]+")
#: Bytes of the smallest LAS header (versions 1.0 to 1.2).
_LAS_HEADER = 227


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
    scales = np.asarray(hdr.scales, np.float64)
    offsets = np.asarray(hdr.offsets, np.float64)
    if not (np.isfinite(scales).all() and (scales != 0).all()):
        raise _err(path, f"the LAS header's scales are {scales.tolist()}: each must be a "
                         "finite number other than 0 (a corrupt header)")
    if not np.isfinite(offsets).all():
        raise _err(path, f"the LAS header's offsets are {offsets.tolist()}: each must be "
                         "finite (a corrupt header)")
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
