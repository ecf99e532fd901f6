"""The index page of a batch's review pages: its rows (:func:`review_row
<o3d_cpun.review.page.review_row>`, :func:`page_row` from the row a page carries in its
``<head>``, :func:`batch_rows` for a batch's outcomes) and :func:`write_review_index`, one
self-contained HTML page that lists the scans with a thumbnail each, sortable by any
column, each row a link to its scan's page."""

from __future__ import annotations

import base64
import json
import os
import posixpath
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Iterable
from urllib.parse import quote

from ..atomic import write_text
from ..errors import InputError
from .common import _STYLE, _esc, _fmt_count, _num
from .thumbnail import _PNG_SIGNATURE, THUMBNAIL_SIZE

__all__ = ["write_review_index", "page_row", "batch_rows", "ROW_KEYS"]

#: The keys of an index row (:func:`write_review_index`); ``note`` and ``error`` are
#: optional extras shown under the status.
ROW_KEYS = ("name", "page", "points_in", "points_added", "regions", "seconds", "status",
            "thumbnail_png_bytes")
_ROW_ID = "o3d-cpun-review-row"
_ROW_FORMAT = "o3d-cpun review row 1"


# --- reading a page's row back ----------------------------------------------------------

def page_row(page: str | os.PathLike, *, name: str | None = None) -> dict[str, Any]:
    """The index row a page written by :func:`review_html` carries (``page`` set to the
    page's absolute path, ``status`` "done"; ``name`` replaces the page's title when
    given).

    Raises InputError when the file cannot be read or was not written by
    :func:`review_html`."""
    head = b""
    try:
        with open(page, "rb") as f:
            while b"</head>" not in head and len(head) < (8 << 20):
                block = f.read(1 << 16)
                if not block:
                    break
                head += block
    except OSError as e:
        raise InputError(f"{page}: the review page cannot be read ({e.strerror or e})") \
            from None
    m = re.search(rb'<script type="application/json" id="' + _ROW_ID.encode()
                  + rb'">(.*?)</script>', head, re.S)
    try:
        data = json.loads(m.group(1)) if m else None
    except ValueError:
        data = None
    if not isinstance(data, dict) or data.get("format") != _ROW_FORMAT:
        raise InputError(f"{page}: not a review page written by o3d_cpun.review_html (its "
                         "index row is missing or damaged)")
    thumb = data.pop("thumbnail_png_base64", None)
    data.pop("format")
    data["thumbnail_png_bytes"] = base64.b64decode(thumb) if thumb else None
    data["page"] = os.path.abspath(page)     # so that the index links it from anywhere
    if name is not None:
        data["name"] = str(name)
    return data


def batch_rows(outcomes: Iterable[Any], pages: Iterable[str | os.PathLike | None],
               names: Iterable[str] | None = None) -> list[dict[str, Any]]:
    """Index rows for a batch: one per outcome (``o3d_cpun.batch.runner.Outcome``: ``input``,
    ``status``, ``points_in``, ``points_added``, ``seconds``, ``error``, ``note``), with
    the regions and thumbnail of its page (``pages``, one per outcome, None where none was
    written) when that page exists and is readable. ``names`` (one per outcome) name the
    rows; the outcome's input otherwise."""
    outcomes = list(outcomes)
    pages = list(pages)
    names = [None] * len(outcomes) if names is None else list(names)
    if not (len(pages) == len(names) == len(outcomes)):
        raise InputError(f"batch_rows needs one page and one name per outcome, got "
                         f"{len(outcomes)} outcomes, {len(pages)} pages, {len(names)} names")
    rows = []
    for o, p, n in zip(outcomes, pages, names):
        row: dict[str, Any] = {"name": n or getattr(o, "input", "?"), "page": None,
                               "regions": None, "thumbnail_png_bytes": None}
        if p is not None and getattr(o, "status", "") in ("done", "skipped") \
                and os.path.isfile(p):
            try:
                row.update(page_row(p, name=row["name"]))
            except InputError:
                pass                            # listed without its page's extras
        row.update(status=getattr(o, "status", "?"), points_in=getattr(o, "points_in", None),
                   points_added=getattr(o, "points_added", None),
                   seconds=getattr(o, "seconds", None), error=getattr(o, "error", ""),
                   note=getattr(o, "note", "") or row.get("note", ""))
        rows.append(row)
    return rows


# --- the index --------------------------------------------------------------------------

_SORT_JS = """
(function () {
  var table = document.getElementById("scans");
  var body = table.tBodies[0];
  Array.prototype.forEach.call(body.rows, function (r, i) { r.dataset.i = i; });
  table.querySelectorAll("th[data-key]").forEach(function (th) {
    th.addEventListener("click", function () {
      var col = th.cellIndex, num = th.dataset.type === "number";
      var dir = th.getAttribute("aria-sort") === "ascending" ? -1 : 1;
      table.querySelectorAll("th[data-key]").forEach(function (h) {
        h.removeAttribute("aria-sort"); });
      th.setAttribute("aria-sort", dir === 1 ? "ascending" : "descending");
      var rows = Array.prototype.slice.call(body.rows);
      rows.sort(function (a, b) {
        var x = a.cells[col].dataset.v, y = b.cells[col].dataset.v, c;
        if (num) {
          var fx = x === "" ? NaN : parseFloat(x), fy = y === "" ? NaN : parseFloat(y);
          if (isNaN(fx) || isNaN(fy)) {          // empty cells last, either way
            c = isNaN(fx) - isNaN(fy);
            return c || (a.dataset.i - b.dataset.i);
          }
          c = fx - fy;
        } else {
          c = x.localeCompare(y);
        }
        return dir * c || (a.dataset.i - b.dataset.i);
      });
      rows.forEach(function (r) { body.appendChild(r); });
    });
  });
})();
"""

_COLUMNS = (("name", "scan", "text"), ("status", "status", "text"),
            ("points_in", "points in", "number"), ("points_added", "points added", "number"),
            ("regions", "regions", "number"), ("seconds", "seconds", "number"))


def _href(page: str | os.PathLike, folder: Path) -> str:
    p = os.fspath(page)
    if os.path.isabs(p):
        p = os.path.relpath(p, os.path.abspath(folder))
    p = p.replace(os.sep, "/")
    return quote(posixpath.normpath(p), safe="/")


def write_review_index(rows: Iterable[Mapping[str, Any]], path: str | os.PathLike, *,
                       title: str | None = None) -> Path:
    """Write one HTML page that lists many scans (a batch), atomically.

    Parameters
    ----------
    rows : mappings with the keys :data:`ROW_KEYS`:
        ``name`` (str, required), ``page`` (the scan's review page as a file path,
        relative to the index's folder or absolute; None: no link), ``points_in``,
        ``points_added``, ``regions`` (a count), ``seconds``, ``status`` ("done",
        "skipped", "failed", ...), ``thumbnail_png_bytes`` (PNG bytes or None); optional
        ``note`` and ``error`` are shown under the status. Missing values show as a dash.
        :func:`review_row`, :func:`page_row` and :func:`batch_rows` make them.
    path : where the index goes (``.html``); replaced atomically.
    title : the heading (default "Completion review: N scans").

    The page needs no network: thumbnails are inline data URIs and a few lines of inline
    JavaScript sort the table when a column header is clicked (again: the other way).
    Rows link to their pages relative to the index, so the folder can be moved whole.
    """
    path = Path(path)
    folder = path.parent
    rows = list(rows)
    body = []
    n_status: dict[str, int] = {}
    for i, r in enumerate(rows):
        if not isinstance(r, Mapping):
            raise InputError(f"rows[{i}] must be a mapping with keys {ROW_KEYS}, got "
                             f"{type(r).__name__}")
        if not isinstance(r.get("name"), str) or not r.get("name"):
            raise InputError(f"rows[{i}] needs a non-empty 'name' string, got "
                             f"{r.get('name')!r}")
        thumb = r.get("thumbnail_png_bytes")
        if thumb is not None and not (isinstance(thumb, (bytes, bytearray))
                                      and bytes(thumb[:8]) == _PNG_SIGNATURE):
            raise InputError(f"rows[{i}] ({r['name']}): thumbnail_png_bytes must be the "
                             "bytes of a PNG file or None")
        status = str(r.get("status") or "")
        n_status[status] = n_status.get(status, 0) + 1
        img = (f'<img src="data:image/png;base64,{base64.b64encode(bytes(thumb)).decode()}"'
               f' width="{THUMBNAIL_SIZE[0]}" height="{THUMBNAIL_SIZE[1]}" alt="">'
               if thumb is not None else "")
        page = r.get("page")
        name = _esc(r["name"])
        link = f'<a href="{_esc(_href(page, folder))}">{name}</a>' if page else name
        extra = [f"<br><span class=small>{_esc(r[k])}</span>" for k in ("note", "error")
                 if r.get(k)]
        cls = ' class="failed"' if status == "failed" else ""
        cells = [f"<td>{img}</td>", f'<td data-v="{name}">{link}</td>',
                 f'<td data-v="{_esc(status)}"><span{cls}>{_esc(status) or "&mdash;"}'
                 f"</span>{''.join(extra)}</td>"]
        for key in ("points_in", "points_added", "regions", "seconds"):
            v = _num(r.get(key))
            shown = f"{v:.2f}" if key == "seconds" and v is not None else _fmt_count(v)
            cells.append(f'<td class="num" data-v="{"" if v is None else repr(v)}">'
                         f"{shown}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    heading = title or f"Completion review: {len(rows)} scan{'s' if len(rows) != 1 else ''}"
    counts = ", ".join(f"{n} {_esc(s or 'no status')}" for s, n in sorted(n_status.items()))
    added = sum(int(v) for v in (_num(r.get("points_added")) for r in rows) if v is not None)
    heads = "".join(f'<th data-key="{k}" data-type="{t}" title="sort by {_esc(label)}">'
                    f"{_esc(label)}</th>" for k, label, t in _COLUMNS)
    page = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="generator" content="o3d-cpun">
<title>{_esc(heading)}</title>
<style>{_STYLE}</style>
</head>
<body>
<h1>{_esc(heading)}</h1>
<p class="display">{counts or "no scans"}; {added:,} points added in all. Click a column
header to sort by it; click a scan to open its review page.</p>
<table id="scans">
<thead><tr><th>view</th>{heads}</tr></thead>
<tbody>
{chr(10).join(body)}
</tbody>
</table>
<script>{_SORT_JS}</script>
</body>
</html>
"""
    write_text(path, page)
    return path
