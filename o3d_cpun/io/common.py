"""What the readers return and share: the suffixes, :class:`CloudArrays`,
:class:`MeshArrays`, :class:`CloudFileWarning`, the binary-body size rule (exactly the
declared bytes, then at most 4096 bytes of padding) and file access with typed errors."""

from __future__ import annotations

import os
import stat
import sys
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import CloudFileError


#: Scanner formats, read by :mod:`o3d_cpun.io.scanners` (optional extras ``las``, ``e57``).
SCAN_SUFFIXES = (".las", ".laz", ".e57")
#: Point-cloud formats (a .ply with faces is read as a mesh).
CLOUD_SUFFIXES = (".ply", ".pcd", ".xyz", ".xyzn", ".xyzrgb", ".pts") + SCAN_SUFFIXES
#: Mesh formats: their vertices, or points sampled from their surface.
MESH_SUFFIXES = (".obj", ".stl", ".off")
INPUT_SUFFIXES = CLOUD_SUFFIXES + MESH_SUFFIXES
OUTPUT_SUFFIXES = (".ply", ".pcd")


#: Bytes after the data that do not count as extra data (a trailing newline, padding).
_PADDING = b" \t\r\n\x00"
_MAX_PADDING = 4096
_MAX_HEADER = 1 << 20


#: The prefix under which a PLY stores this library's fields for CloudCompare
#: (``scalar_<name>``; MeshLab gets the confidence again as ``quality``).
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


# --- helpers --------------------------------------------------------------------------

def special_kind(p: str | os.PathLike) -> str:
    """What ``p`` is when it is there but not a regular file, nor a link to one ("a FIFO",
    "a character device", "a link to nothing", ...); "" otherwise (also when absent)."""
    try:
        mode = os.stat(p).st_mode
    except FileNotFoundError:
        return "a link to nothing" if os.path.islink(p) else ""
    except OSError:
        return ""
    for test, kind in ((stat.S_ISREG, ""), (stat.S_ISDIR, "a folder"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def _existing(path: str | os.PathLike) -> Path:
    path = Path(path)
    if not path.exists():
        raise _err(path, "no such file")
    if path.is_dir():
        raise _err(path, "is a folder, not a file")
    kind = special_kind(path)
    if kind:
        raise _err(path, f"is {kind}, not a regular file: the readers take files only")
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


def _warn(message: str) -> None:
    """A CloudFileWarning attributed to the first caller outside the readers."""
    level, frame = 2, sys._getframe(1)
    while frame is not None and os.path.dirname(frame.f_code.co_filename) == _HERE:
        level, frame = level + 1, frame.f_back
    warnings.warn(message, CloudFileWarning, stacklevel=level)


#: The folder of the readers (this package): their frames are skipped.
_HERE = os.path.dirname(os.path.abspath(__file__))


def _one_line(e: BaseException) -> str:
    """The first line of an exception's text (libE57's run to many)."""
    text = str(e).strip().split("\n", 1)[0].strip()
    return text or type(e).__name__
