"""Atomic file writes: a temporary file in the target's folder, renamed into place.

A reader never sees a half-written file: it sees the old file or the new one. A writer
killed mid-way leaves only its temporary file (``.STEM.XXXXXXXX.SUFFIX``), never a cut
target.
"""

from __future__ import annotations

import contextlib
import errno
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

__all__ = ["atomic_path", "write_text", "write_json", "to_jsonable", "temp_beside"]


def _umask() -> int:
    """The process umask, read without changing it where possible (thread-safe)."""
    try:
        with open("/proc/self/status") as f:          # Linux: read it without changing it
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def temp_beside(path: str | os.PathLike) -> str:
    """A new empty file beside ``path`` (its folder made if missing) named
    ``.{stem}.XXXXXXXX{suffix}``: same suffix, so writers that choose the format by
    extension work, and on the same file system, so renaming it onto ``path`` is atomic."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    return tmp


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """Yield a temporary path beside ``path`` (same suffix, so writers that choose the
    format by extension work); on success it is fsynced, given the mode a plain ``open``
    would give (``mkstemp`` makes 0600), renamed over ``path`` and the folder fsynced.
    On any error the temporary file is removed and ``path`` is left as it was. A link to
    a file is written through (the file replaced, the link kept); a path that is there
    but is no regular file (a folder, a FIFO, a device) is an OSError before anything is
    written."""
    path = Path(path)
    if path.is_symlink():
        path = Path(os.path.realpath(path))        # written through, the link kept
    if path.exists() and not path.is_file():
        raise OSError(errno.EINVAL, f"{path} is not a regular file (a folder, a FIFO or a "
                      "device): an output only replaces a regular file")
    tmp = temp_beside(path)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
        with contextlib.suppress(OSError):
            dfd = os.open(path.parent, os.O_RDONLY)
            try:
                os.fsync(dfd)
            finally:
                os.close(dfd)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write ``text`` (UTF-8, newlines as given) to ``path`` atomically (:func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)


def to_jsonable(x: Any) -> Any:
    """``x`` as plain JSON values: NumPy scalars and arrays become Python numbers and lists,
    tuples lists, paths strings, and non-finite floats None (strict JSON has no NaN).

    Raises TypeError naming the type of a value JSON cannot hold."""
    if x is None or isinstance(x, (bool, str)):
        return x
    if isinstance(x, int):
        return int(x)                       # an int subclass (IntEnum) as a plain int
    if isinstance(x, float):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, dict):
        return {str(k): to_jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [to_jsonable(v) for v in x]
    if isinstance(x, os.PathLike):
        return os.fspath(x)
    item = getattr(x, "item", None)         # NumPy / torch scalars and 0-d arrays
    tolist = getattr(x, "tolist", None)     # NumPy arrays, torch tensors
    if tolist is not None and getattr(x, "ndim", 0) > 0:
        return to_jsonable(tolist())
    if item is not None:
        return to_jsonable(item())
    raise TypeError(f"a {type(x).__name__} value cannot be written as JSON: {x!r:.80}")


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write ``data`` as strict JSON (:func:`to_jsonable`, indented) atomically."""
    write_text(path, json.dumps(to_jsonable(data), indent=1, allow_nan=False) + "\n")
