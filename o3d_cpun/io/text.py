"""Numbers in text, and the headerless text formats .xyz .xyzn .xyzrgb .pts.

The value rules of :mod:`o3d_cpun.io` for every text body (PLY ascii, PCD ascii and the
formats here): one row per line, the declared number of values on each, decimal numbers
or ``nan`` / ``inf`` / ``infinity``, integers finite, integral and in range. A row with
fewer or more values, or a token Python's ``float`` would take but the rules do not
(``1_5``, hexadecimal), is refused."""

from __future__ import annotations

import io as _io
import re
import warnings
from pathlib import Path

import numpy as np

from .common import CloudArrays, _err


#: Values of the first line of each headerless text format (x y z, then extras).
_TEXT_COLUMNS = {".xyz": 3, ".xyzn": 6, ".xyzrgb": 6, ".pts": 3}


#: Bytes a number may be made of; anything else must be a nan/inf word.
_NUMBER_CHARS = b"0123456789+-.eE"
_SPACE_CHARS = b" \t\r\n"
_WORDS = {b"nan", b"inf", b"infinity"}
#: A token (split at space, tab, CR, LF only) with a byte no number has.
_WORDISH = re.compile(rb"[^ \t\r\n]*[^ \t\r\n0-9+\-.eE][^ \t\r\n]*")
_DECIMAL = re.compile(rb"[+-]?(?:[0-9]+(?:\.[0-9]*)?|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")


# --- numbers in text ------------------------------------------------------------------

def _line_of(body: bytes, pos: int) -> int:
    """1-based line number (within ``body``) of byte ``pos``."""
    return body.count(b"\n", 0, pos) + 1


def _check_chars(path: Path, body: bytes, where: str) -> int:
    """Refuse any token that is neither made of number characters nor a nan/inf word;
    return how many nan/inf words the text holds."""
    if not body.translate(None, _NUMBER_CHARS + _SPACE_CHARS):
        return 0
    n = 0
    for m in _WORDISH.finditer(body):
        w = m.group().lower().lstrip(b"+-")
        if w not in _WORDS or len(m.group()) - len(w) > 1:
            raise _err(path, f"{where} data, line {_line_of(body, m.start())}: "
                             f"{m.group()[:30]!r} is not a number: a corrupt file")
        n += 1
    return n


def _bad_token(tok: bytes) -> bool:
    """True where ``tok`` is not a number by the rules above (the slow, per-token check)."""
    if _DECIMAL.fullmatch(tok):
        return False
    w = tok.lower()
    if w[:1] in (b"+", b"-"):
        w = w[1:]
    return w not in _WORDS


def _table(path: Path, body: bytes, rows: int | None, width: int | None,
           where: str) -> np.ndarray:
    """(rows, width) float64 parsed from whitespace-separated text, one row per nonblank
    line. ``rows`` / ``width`` None: whatever the text has (width: the first line's).
    Overflowing numbers are refused; nan/inf words are returned as such."""
    if b"\r" in body:
        body = body.replace(b"\r", b" ")
    words = _check_chars(path, body, where)
    if not body.strip(_SPACE_CHARS):
        arr = np.empty((0, width or 0))
    else:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                arr = np.loadtxt(_io.BytesIO(body), dtype=np.float64, comments=None,
                                 ndmin=2, encoding="latin-1")
        except ValueError:
            arr = None
        if arr is None or (width is not None and arr.shape[1] != width):
            _diagnose(path, body, width, where)
            raise _err(path, f"{where}: unreadable numbers")         # pragma: no cover
    if rows is not None and arr.shape[0] != rows:
        if arr.shape[0] < rows:
            raise _err(path, f"truncated: the header declares {rows} {where} row(s) but the "
                             f"file has {arr.shape[0]}")
        raise _err(path, f"more data than the header declares: {arr.shape[0]} {where} rows, "
                         f"the header declares {rows}: the header does not describe the data")
    bad = ~np.isfinite(arr)
    if bad.sum() != words:
        # a finite-looking number that parsed to inf: find it for the message
        r, c = (int(v[0]) for v in np.nonzero(bad & _not_word_mask(body, arr.shape, bad)))
        raise _err(path, f"{where} row {r + 1}, value {c + 1}: a number out of range of a "
                         "double (a corrupt file)")
    return arr


def _not_word_mask(body: bytes, shape: tuple[int, int], bad: np.ndarray) -> np.ndarray:
    """Where a non-finite value does not come from a nan/inf word (slow; errors only)."""
    out = np.zeros(shape, dtype=bool)
    lines = _nonblank_lines(body)
    for r, c in zip(*np.nonzero(bad)):
        tok = lines[r].split()[c]
        out[r, c] = tok.lower().lstrip(b"+-") not in _WORDS
    return out


def _diagnose(path: Path, body: bytes, width: int | None, where: str) -> None:
    """Raise the precise error for a table that did not parse (the slow path)."""
    want = width
    k = 0
    for line in body.split(b"\n"):
        tok = line.split()
        if not tok:
            continue
        k += 1
        if want is None:
            want = len(tok)
        if len(tok) != want:
            raise _err(path, f"{where} row {k} has {len(tok)} value(s), "
                             + (f"the header declares {want}" if width is not None else
                                f"the first has {want}")
                             + f": a cut or corrupt file ({line.strip()[:60]!r})")
        for t in tok:
            if _bad_token(t):
                raise _err(path, f"{where} row {k}: {t[:30]!r} is not a number: a corrupt "
                                 "file")
    raise _err(path, f"{where}: the values could not be read as numbers")


def _as_type(path: Path, values: np.ndarray, code: str, what: str) -> np.ndarray:
    """float64 text values -> the field's type, refusing values the type cannot hold."""
    dt = np.dtype(code)
    if dt.kind == "f":
        if dt.itemsize == 8:
            return values
        with np.errstate(over="ignore"):
            out = values.astype(dt)
        over = np.isinf(out) & np.isfinite(values)
        if over.any():
            i = int(np.argmax(over.any(axis=-1) if over.ndim > 1 else over))
            raise _err(path, f"{what} row {i + 1}: a value too large for a 32-bit float "
                             "(a corrupt file)")
        return out
    info = np.iinfo(dt)
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(values) & (values == np.floor(values)) & (values >= info.min) \
            & (values <= info.max)
    if not ok.all():
        flat = ok.reshape(ok.shape[0], -1).all(axis=1) if ok.ndim > 1 else ok
        i = int(np.argmin(flat))
        v = float(values[i] if values.ndim == 1 else values[i][~ok[i]][0])
        raise _err(path, f"{what} row {i + 1}: {v:g} is not an integer of type {dt.name} "
                         "(a corrupt file)")
    return values.astype(dt)


def _nonblank_lines(body: bytes) -> list[bytes]:
    """The lines of a text body (split at LF) that hold more than spaces, tabs and CRs."""
    return [ln for ln in body.split(b"\n") if ln.strip(_SPACE_CHARS)]


def _one(path: Path, tok: bytes, code: str, where: str) -> float | int:
    """One text value of type ``code`` (the slow path's parse, with the same rules)."""
    if _bad_token(tok):
        raise _err(path, f"{where}: {tok[:30]!r} is not a number: a corrupt file")
    v = float(tok)
    if np.isinf(v) and tok.lower().lstrip(b"+-") not in _WORDS:
        raise _err(path, f"{where}: {tok[:30]!r} is out of range of a double")
    return _as_type(path, np.array([v]), code, where)[0]


# --- text formats: .xyz .xyzn .xyzrgb .pts -------------------------------------------------

def _read_text(path: Path, data: bytes) -> CloudArrays:
    suffix = path.suffix.lower()
    want = _TEXT_COLUMNS[suffix]
    body = data.replace(b"\r", b" ") if b"\r" in data else data
    _check_chars(path, body, "line")
    declared = None
    if suffix == ".pts":
        start = 0
        while True:                      # the first nonblank line: a count, or a point
            end = body.find(b"\n", start)
            line = body[start:] if end < 0 else body[start:end]
            if line.strip(_SPACE_CHARS) or end < 0:
                break
            start = end + 1
        tok = line.split()
        if len(tok) == 1:
            if not (tok[0].isdigit() and tok[0].isascii()):
                raise _err(path, f"the first line of a .pts file should be the point count, "
                                 f"got {line.strip()[:60]!r}")
            declared = int(tok[0])
            body = b"" if end < 0 else body[end + 1:]
    vals = _table(path, body, None, None, "point")
    n, width = vals.shape
    if n == 0:
        raise _err(path, "the file holds no points")
    if width < want or (suffix == ".pts" and width not in (3, 4, 6, 7)):
        raise _err(path, f"the first point has {width} value(s); a {suffix} file has "
                         + ("3, 4, 6 or 7" if suffix == ".pts" else f"{want} or more"))
    if declared is not None and declared != n:
        raise _err(path, f"the first line declares {declared} points but the file has {n}")
    pos = vals[:, :3].copy()
    nrm = col = None
    attrs: dict[str, np.ndarray] = {}
    if suffix == ".xyzn":
        nrm = vals[:, 3:6].copy()
    elif suffix == ".xyzrgb":
        col = vals[:, 3:6].copy()
    elif suffix == ".pts":
        if width in (4, 7):
            attrs["intensity"] = vals[:, 3:4].copy()
        if width in (6, 7):
            col = _as_type(path, vals[:, width - 3:], "u1", "colour")
    return CloudArrays(pos, nrm, col, attrs)
