"""The summary CSV of a batch: one row per input (:data:`SUMMARY_FIELDS`), written
atomically by :func:`write_summary`, safe to open in a spreadsheet.
"""

from __future__ import annotations

import csv
import io as _io
import os
from pathlib import Path
from typing import Any, Iterable

from ..atomic import write_text
from .job import Outcome
from .paths import inside as _inside

__all__ = ["write_summary", "SUMMARY_FIELDS"]

SUMMARY_FIELDS = ("input", "output", "status", "points_in", "points_added", "seconds",
                  "error", "warnings", "note", "surfaces", "estimated_error")
#: A spreadsheet reads a cell starting with one of these as a formula.
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def _cell(v: Any) -> Any:
    """A spreadsheet never runs a cell as a formula: text starting with = + - @ (or a tab
    or carriage return) gets a leading single quote."""
    if isinstance(v, str) and v.startswith(_FORMULA_START):
        return "'" + v
    return v


def _row(o: Outcome, here: Path) -> dict[str, Any]:
    d = o.as_dict()
    if o.status not in ("done", "skipped"):
        d["output"] = ""                        # nothing was written for it
    elif d["output"]:
        out = Path(d["output"])
        if out.is_absolute() and _inside(str(out), str(here)):
            d["output"] = out.relative_to(here).as_posix()
    if d["seconds"] is not None:
        d["seconds"] = f"{d['seconds']:.3f}"
    return {k: _cell("" if d[k] is None else d[k]) for k in SUMMARY_FIELDS}


def write_summary(path: str | os.PathLike, outcomes: Iterable[Outcome]) -> Path:
    """The summary CSV (columns :data:`SUMMARY_FIELDS`), written atomically.

    ``output`` is relative to the summary's folder when it lies below it; text cells
    that a spreadsheet would read as a formula start with a single quote; a cell with a
    line break in it is quoted (rows end in CRLF, as RFC 4180 has them)."""
    path = Path(path)
    here = Path(os.path.abspath(path.parent))
    buf = _io.StringIO()
    # rows end in CRLF (RFC 4180), so that a cell holding a CR or a LF (a file name may)
    # is quoted instead of splitting its row
    w = csv.DictWriter(buf, fieldnames=list(SUMMARY_FIELDS), lineterminator="\r\n")
    w.writeheader()
    for o in outcomes:
        w.writerow(_row(o, here))
    write_text(path, buf.getvalue())
    return path
