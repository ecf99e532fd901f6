"""Output-path safety: no output replaces an input, and every output can be written.

:func:`check_outputs` is the guard ``o3d-cpun complete``, ``o3d-cpun batch`` and every job
run before any work: no output may be an input (compared by real path, and by inode for
existing files), no two outputs may share a path, and every output's folder must exist or
be creatable and be writable.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from typing import Iterable

from ..errors import CompletionError
from ..io.common import special_kind

__all__ = ["OutputPathError", "check_outputs", "inside", "special_kind"]


class OutputPathError(CompletionError, ValueError):
    """An output would replace an input, two outputs would share a path, or an output
    cannot be written where it is asked for (a folder in the way, a read-only folder)."""


def check_outputs(inputs: Iterable[str | os.PathLike],
                  outputs: Iterable[tuple[str, str | os.PathLike]], *,
                  probe: bool = False) -> None:
    """Refuse, before any work, outputs that would replace an input or each other.

    Parameters
    ----------
    inputs : every file the run reads (clouds, a configuration file)
    outputs : (what, path) of every file the run writes; ``what`` names it in messages
        ("--report", "report")
    probe : also check that every output's folder is, or can be made, a writable folder
        (a temporary file is created and removed in its nearest existing folder)

    Raises
    ------
    OutputPathError : an output is an input (the same real path, or an existing file that
        is the same file: a hard link), two outputs share a real path, an output is a
        folder, a FIFO, a device or another file that is not a regular one (or a link to
        one, or to nothing), a file stands where an output's folder should be, or (``probe``) a folder
        is not writable.
    """
    by_key: dict[str, str] = {}
    by_inode: dict[tuple[int, int], str] = {}
    for p in inputs:
        p = os.fspath(p)
        by_key.setdefault(_key(p), p)
        with contextlib.suppress(OSError):
            st = os.stat(p)
            by_inode.setdefault((st.st_dev, st.st_ino), p)
    outs = [(what, os.fspath(p)) for what, p in outputs]
    folders: dict[str, tuple[str, str]] = {}
    for what, p in outs:
        k = _key(p)
        inp = by_key.get(k)
        if inp is None:
            with contextlib.suppress(OSError):
                st = os.stat(p)
                inp = by_inode.get((st.st_dev, st.st_ino))
        if inp is not None:
            how = "is" if _key(inp) == k else "is a hard link to"
            raise OutputPathError(f"{what} {p} {how} the input {inp}: an output never "
                                  "replaces an input; choose another output path")
        if os.path.isdir(p):
            raise OutputPathError(f"{what} {p} is a folder; it must be a file path")
        kind = special_kind(p)
        if kind:
            raise OutputPathError(f"{what} {p} is {kind}, not a regular file: an output "
                                  "only replaces a regular file (or writes through a link "
                                  "to one); choose a file path")
        folders.setdefault(os.path.dirname(os.path.abspath(p)), (what, p))
    insensitive = False
    if probe:
        probed: set[str] = set()
        for folder, (what, p) in folders.items():
            base = _existing_ancestor(folder, what, p)
            if base not in probed:
                probed.add(base)
                insensitive |= _probe(base, what, p)
    else:
        for folder, (what, p) in folders.items():
            _existing_ancestor(folder, what, p)
    seen: dict[str, tuple[str, str]] = {}
    for what, p in outs:
        k = _key(p)
        if insensitive:
            k = k.casefold()              # A.ply and a.ply are one file there
        if k in seen:
            w0, p0 = seen[k]
            raise OutputPathError(f"{w0} {p0} and {what} {p} are the same file: every output "
                                  "of a run needs its own path")
        seen[k] = (what, p)


def _key(p: str) -> str:
    return os.path.normcase(os.path.realpath(p))


def _existing_ancestor(folder: str, what: str, p: str) -> str:
    """The deepest existing folder at or above ``folder``; a file on the way is an error."""
    d = folder
    while not os.path.exists(d):
        parent = os.path.dirname(d)
        if parent == d:
            break
        d = parent
    if not os.path.isdir(d):
        raise OutputPathError(f"{what} {p}: {d} is a file, not a folder, so the output "
                              "cannot be written below it")
    return d


def _probe(folder: str, what: str, p: str) -> bool:
    """Create and remove a temporary file in ``folder`` (OutputPathError when that fails);
    returns whether the folder's file system ignores case."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".o3d-cpun-Probe.", dir=folder)
    except OSError as e:
        raise OutputPathError(f"{what} {p}: cannot write in {folder} "
                              f"({e.strerror or e})") from None
    try:
        os.close(fd)
        name = os.path.basename(tmp)
        other = os.path.join(folder, name.swapcase())
        return os.path.exists(other)
    finally:
        with contextlib.suppress(OSError):
            os.unlink(tmp)


def inside(p: str, folder: str) -> bool:
    """``p`` is ``folder`` or lies below it (lexically)."""
    try:
        return os.path.commonpath([p, folder]) == folder
    except ValueError:
        return False
