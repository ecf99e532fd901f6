"""Review pages: one self-contained HTML file per completion, and an index for a batch.

:func:`review_html` writes a page that opens offline (plotly's JavaScript is inside it):
a 3-D view to turn and zoom, the observed points blue-grey, the completed points coloured
by their confidence with a colour bar, buttons and legend entries that show or hide
either layer, and the report's main figures. :func:`write_review_index` writes one page
that lists many scans with a thumbnail each, sortable by any column, each row a link to
its scan's page. Both are written atomically (:mod:`o3d_cpun.atomic`).

A page also carries its own index row (counts, time, thumbnail) in its ``<head>``, so a
batch can build its index from the pages its workers wrote (:func:`page_row`,
:func:`batch_rows`).
"""

from __future__ import annotations

import base64
import html
import json
import math
import os
import posixpath
import re
import struct
import zlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Iterable, Sequence
from urllib.parse import quote

import numpy as np

from .atomic import to_jsonable, write_text
from .colors import OBSERVED_COLOR, check_color
from .core.result import CompletionResult
from .errors import ConfigError, InputError
from .optional import require
from .preview import view_axes

__all__ = ["review_html", "write_review_index", "review_row", "page_row", "batch_rows",
           "thumbnail_png", "ROW_KEYS", "PLOT_DIV_ID"]

#: The keys of an index row (:func:`write_review_index`); ``note`` and ``error`` are
#: optional extras shown under the status.
ROW_KEYS = ("name", "page", "points_in", "points_added", "regions", "seconds", "status",
            "thumbnail_png_bytes")
#: The id of the plotly figure's ``<div>`` in a review page.
PLOT_DIV_ID = "o3d-cpun-view"
_ROW_ID = "o3d-cpun-review-row"
_ROW_FORMAT = "o3d-cpun review row 1"
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: A thumbnail's size in pixels (width, height).
THUMBNAIL_SIZE = (160, 120)
#: The colour scale of the confidence, 0 to 1 (the one of the PNG previews).
_COLORSCALE = "Plasma"

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.2em 2em; color: #222; }
h1 { font-size: 1.35em; margin: 0 0 .3em 0; }
p.display { color: #555; margin: .2em 0 .6em 0; }
#o3d-cpun-view { height: 72vh; min-height: 420px; border: 1px solid #ddd; }
table { border-collapse: collapse; margin-top: 1em; font-size: .92em; }
th, td { border: 1px solid #ddd; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #f3f4f6; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th[data-key] { cursor: pointer; user-select: none; }
th[aria-sort=ascending]::after { content: " \\25B2"; }
th[aria-sort=descending]::after { content: " \\25BC"; }
.warn { color: #a15c00; }
.failed { color: #b00020; }
.small { color: #666; font-size: .85em; }
"""


# --- small helpers ----------------------------------------------------------------------

def _plotly():
    return require("plotly.graph_objects", "review", "plotly")


def _esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _num(x: Any) -> float | None:
    """``x`` as a finite float, or None."""
    if x is None or isinstance(x, (bool, str)):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _fmt_seconds(s: Any) -> str:
    v = _num(s)
    if v is None:
        return "\u2014"
    return f"{v:.2f} s" if v < 100 else f"{v:.0f} s"


def _fmt_count(n: Any) -> str:
    v = _num(n)
    return "\u2014" if v is None else f"{int(v):,}"


def _script_json(data: Any) -> str:
    """JSON that is safe inside a ``<script>`` element (no ``</script>``, no ``<!--``)."""
    text = json.dumps(to_jsonable(data), allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _check_result(result: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    try:
        pts = np.asarray(result.points)
        mask = np.asarray(result.completed_mask)
        conf = np.asarray(result.confidence, dtype=np.float64)
        result.report
    except AttributeError as e:
        raise InputError(f"result must be a CompletionResult, got {type(result).__name__} "
                         f"({e})") from None
    n = pts.shape[0] if pts.ndim == 2 else -1
    if pts.ndim != 2 or pts.shape[1] != 3 or mask.shape != (n,) or conf.shape != (n,):
        raise InputError(f"result.points (n, 3), completed_mask (n,) and confidence (n,) "
                         f"must agree, got {pts.shape}, {mask.shape} and {conf.shape}")
    if n == 0:
        raise InputError("result holds no points to show")
    return pts.astype(np.float64, copy=False), mask.astype(bool, copy=False), conf


def _check_max_points(max_points: Any) -> int:
    if isinstance(max_points, (bool, np.bool_)) or not isinstance(max_points,
                                                                  (int, np.integer)):
        raise ConfigError(f"max_points must be a whole number >= 2, got {max_points!r}")
    if max_points < 2:
        raise ConfigError(f"max_points must be at least 2 (one observed and one completed "
                          f"point), got {max_points}")
    return int(max_points)


def _display_split(n_obs: int, n_new: int, max_points: int) -> tuple[int, int]:
    """How many observed and completed points a page shows: all when they fit, else the
    completed points get up to half of ``max_points`` and the observed ones the rest."""
    if n_obs + n_new <= max_points:
        return n_obs, n_new
    k_new = min(n_new, max(max_points // 2, max_points - n_obs))
    return min(n_obs, max_points - k_new), k_new


def _pick(idx: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    if idx.shape[0] <= k:
        return idx
    return np.sort(rng.choice(idx, k, replace=False))


def _hex_rgb(color: str) -> tuple[int, int, int]:
    c = color.lstrip("#")
    if c.startswith("rgb"):
        return tuple(int(float(v)) for v in re.findall(r"[\d.]+", c)[:3])  # type: ignore
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def _scale(colorscale: str) -> tuple[np.ndarray, np.ndarray]:
    """The stops (k,) and colours (k, 3) of a named plotly colour scale; ConfigError for
    a name plotly does not know."""
    colors = require("plotly.colors", "review", "plotly")
    try:
        pairs = colors.get_colorscale(colorscale)
    except Exception:                   # plotly raises its own PlotlyError
        raise ConfigError(f"colorscale must name a plotly colour scale (such as "
                          f"'Plasma' or 'Viridis'), got {colorscale!r}") from None
    stops = np.array([float(p) for p, _ in pairs])
    rgb = np.array([_hex_rgb(c) for _, c in pairs], dtype=np.float64)
    return stops, rgb


def _scale_rgb(values: np.ndarray, colorscale: str) -> np.ndarray:
    """(k,) values in [0, 1] -> (k, 3) uint8 colours of the plotly colour scale."""
    stops, rgb = _scale(colorscale)
    t = np.clip(np.nan_to_num(values, nan=0.0), 0.0, 1.0)
    out = np.stack([np.interp(t, stops, rgb[:, i]) for i in range(3)], axis=1)
    return np.round(out).astype(np.uint8)


# --- the thumbnail ----------------------------------------------------------------------

def _png(rgb: np.ndarray) -> bytes:
    """(h, w, 3) uint8 -> the bytes of an 8-bit RGB PNG."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    return (_PNG_SIGNATURE + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def thumbnail_png(result: CompletionResult, size: tuple[int, int] = THUMBNAIL_SIZE, *,
                  observed_color: Sequence[float] = OBSERVED_COLOR,
                  colorscale: str = _COLORSCALE, max_points: int = 50_000) -> bytes:
    """A small PNG of ``result`` (the bytes), seen as :func:`o3d_cpun.preview.view_axes`
    orients it: observed points in ``observed_color``, lighter further back; completed
    points on top, coloured by confidence (the plotly ``colorscale``, 0 to 1). Drawn with
    NumPy alone; ``max_points`` bounds the points drawn (a seeded subsample)."""
    pts, mask, conf = _check_result(result)
    seen = np.asarray(check_color("observed_color", observed_color)) * 255.0
    w, h = (int(size[0]), int(size[1]))
    if w < 8 or h < 8 or w > 2000 or h > 2000:
        raise ConfigError(f"size must be two whole numbers from 8 to 2000, got {size!r}")
    rot = view_axes(pts, toward=pts[mask] if mask.any() else None)
    v = (pts - pts.mean(axis=0)) @ rot.T
    rng = np.random.default_rng(0)
    keep = np.sort(rng.choice(len(v), max_points, replace=False)) if len(v) > max_points \
        else np.arange(len(v))
    lo, hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
    span = np.maximum(hi - lo, 1e-300)
    scale = min((w - 4) / span[0], (h - 4) / span[1])
    px = np.clip(((v[:, 0] - lo[0]) * scale + (w - span[0] * scale) / 2).astype(int), 0, w - 1)
    py = np.clip(((hi[1] - v[:, 1]) * scale + (h - span[1] * scale) / 2).astype(int), 0, h - 1)
    dz = v[:, 2]
    depth = (dz - dz.min()) / max(float(np.ptp(dz)), 1e-300)     # 0 back, 1 front
    img = np.full((h, w, 3), 255, dtype=np.uint8)
    obs = keep[~mask[keep]]
    obs = obs[np.argsort(dz[obs], kind="stable")]                # back first
    fade = (0.55 * (1 - depth[obs]))[:, None]
    img[py[obs], px[obs]] = np.round(seen * (1 - fade) + 255.0 * fade).astype(np.uint8)
    new = keep[mask[keep]]
    new = new[np.argsort(dz[new], kind="stable")]
    if new.shape[0]:
        col = _scale_rgb(conf[new], colorscale)
        for dy in (0, 1):                                        # 2 x 2 dots, on top
            for dx in (0, 1):
                img[np.minimum(py[new] + dy, h - 1), np.minimum(px[new] + dx, w - 1)] = col
    return _png(img)


# --- one scan's page --------------------------------------------------------------------

def _report_rows(rep: Mapping) -> list[tuple[str, str]]:
    """(label, HTML) pairs of the report's main figures."""
    rows: list[tuple[str, str]] = []
    ins = _fmt_count(rep.get("points_in"))
    extra = []
    if rep.get("points_dropped_invalid"):
        extra.append(f"{_fmt_count(rep['points_dropped_invalid'])} invalid dropped")
    if rep.get("points_at_centre"):
        extra.append(f"{_fmt_count(rep['points_at_centre'])} at the centre")
    rows.append(("Points in", ins + (f" <span class=small>({_esc(', '.join(extra))})</span>"
                                     if extra else "")))
    rows.append(("Points added", _fmt_count(rep.get("points_added"))))
    rows.append(("Points out", _fmt_count(rep.get("points_out"))))
    regions = rep.get("regions") or []
    parts = []
    for r in regions:
        d = r.get("direction")
        share = _num(r.get("solid_angle_fraction"))
        txt = "toward (" + ", ".join(f"{float(c):+.2f}" for c in d) + ")" if d else "a hole"
        if share is not None:
            txt += f", {100 * share:.1f} % of the directions"
        parts.append(_esc(txt))
    rows.append(("Missing regions", str(len(regions)) + (
        "<br><span class=small>" + "<br>".join(parts) + "</span>" if parts else "")))
    fit = rep.get("fit") or {}
    cfg = rep.get("config") or {}
    if fit:
        layers = fit.get("layers")
        net = _esc(fit.get("network", "?"))
        if layers:
            engine = _esc(fit.get("engine", "?"))
            net += f" <span class=small>(layers {_esc(layers)}, engine {engine})</span>"
        rows.append(("Network", net))
        ep = f"{_fmt_count(fit.get('epochs_run'))}"
        if cfg.get("epochs") is not None:
            ep += f" of {_fmt_count(cfg.get('epochs'))}"
        if cfg.get("restarts") is not None:
            ep += f", {_fmt_count(cfg.get('restarts'))} restart(s)"
        rows.append(("Epochs", ep))
        loss = _num(fit.get("final_loss"))
        if loss is not None:
            rows.append(("Final loss", f"{loss:.4g}"))
        err = fit.get("error_estimate") or {}
        if _num(err.get("median")) is not None:
            rows.append(("Estimated error", f"median {float(err['median']):.3g}, 90 % below "
                         f"{float(err.get('p90') or 0):.3g} <span class=small>(of the "
                         "bounding-box diagonal; a prior, not calibrated)</span>"))
    else:
        rows.append(("Network", f"{_esc(cfg.get('network', '?'))} <span class=small>(no fit: "
                     "nothing was missing)</span>"))
    secs = rep.get("seconds") or {}
    stages = ", ".join(f"{_esc(k)} {float(v):.2f}" for k, v in secs.items()
                       if k != "total" and _num(v) is not None)
    rows.append(("Seconds", _fmt_seconds(secs.get("total")) + (
        f" <span class=small>({stages})</span>" if stages else "")))
    pose = rep.get("pose") or {}
    if pose.get("mode"):
        rows.append(("Pose", _esc(pose["mode"])))
    nothing = rep.get("nothing_completed")
    rows.append(("Nothing completed", "no" if not nothing else
                 f"<span class=warn>{_esc(nothing)}</span>"))
    warns = rep.get("warnings") or []
    rows.append(("Warnings", "none" if not warns else "<br>".join(
        f"<span class=warn>{_esc(w)}</span>" for w in warns)))
    vers = rep.get("versions") or {}
    if rep.get("seed") is not None or vers:
        rows.append(("Seed, version", f"{_esc(rep.get('seed'))}, o3d_cpun "
                     f"{_esc(vers.get('o3d_cpun', '?'))}"))
    return rows


def review_row(result: CompletionResult, name: str, page: str | os.PathLike | None = None,
               *, status: str = "done", seconds: float | None = None,
               thumbnail: bool = True, observed_color: Sequence[float] = OBSERVED_COLOR,
               colorscale: str = _COLORSCALE) -> dict[str, Any]:
    """An index row (:func:`write_review_index`) for ``result``.

    ``name`` names the scan, ``page`` is its review page (a path; None: no link),
    ``seconds`` the time to show (the report's total by default); ``thumbnail=False``
    leaves the thumbnail out (:func:`thumbnail_png` draws it in ``observed_color`` and
    ``colorscale``). The row's ``note`` says why nothing was completed."""
    rep = result.report
    secs = seconds if seconds is not None else (rep.get("seconds") or {}).get("total")
    return {"name": str(name), "page": None if page is None else os.fspath(page),
            "points_in": rep.get("points_in"), "points_added": rep.get("points_added"),
            "regions": len(rep.get("regions") or []), "seconds": _num(secs),
            "status": status, "note": rep.get("nothing_completed") or "",
            "thumbnail_png_bytes": (thumbnail_png(result, observed_color=observed_color,
                                                  colorscale=colorscale)
                                    if thumbnail else None)}


def review_html(result: CompletionResult, path: str | os.PathLike, *,
                title: str | None = None, max_points: int = 200_000, seed: int = 0,
                observed_color: Sequence[float] = OBSERVED_COLOR,
                colorscale: str = _COLORSCALE) -> Path:
    """Write one self-contained HTML page that reviews ``result``, atomically.

    The page opens offline (plotly's JavaScript is inlined, nothing is fetched): a 3-D
    view (drag to turn, scroll to zoom) of the observed points in ``observed_color`` and
    the completed points coloured by confidence (``colorscale``, 0 to 1, with a colour
    bar), buttons and legend entries that show or hide either layer, and a table of the
    report's main figures: points in / added / out, the missing regions, network, epochs,
    loss, seconds, pose, why nothing was completed, warnings.

    Parameters
    ----------
    result : CompletionResult
    path : where the page goes (``.html``); replaced atomically.
    title : the page's heading (default "Completion review").
    max_points : int >= 2
        The view shows at most this many points: a cloud above it is subsampled for
        display (seeded by ``seed``; the completed points get up to half), and the page
        says so ("showing k of n observed points"). The table counts every point.
    seed : the seed of that subsample (the same seed gives the same page).
    observed_color : (r, g, b) in [0, 1] of the observed points.
    colorscale : a plotly colour scale name for the confidence.

    Returns
    -------
    Path : ``path``.

    The view is turned as the PNG preview is (:func:`o3d_cpun.preview.view_axes`): the
    object's largest extent across, the completed side toward the viewer. The figure is
    the first ``.plotly-graph-div`` of the page (id :data:`PLOT_DIV_ID`); its trace 0 is
    the observed points, trace 1 the completed ones.
    """
    go = _plotly()
    pts, mask, conf = _check_result(result)
    k_max = _check_max_points(max_points)
    seen = check_color("observed_color", observed_color)
    _scale(colorscale)                  # a bad name: ConfigError before any work
    if title is not None and not isinstance(title, str):
        raise ConfigError(f"title must be a string or None, got {type(title).__name__}")
    heading = title or "Completion review"
    rep = result.report

    obs_all, new_all = np.flatnonzero(~mask), np.flatnonzero(mask)
    k_obs, k_new = _display_split(len(obs_all), len(new_all), k_max)
    rng = np.random.default_rng(seed)
    obs_i, new_i = _pick(obs_all, k_obs, rng), _pick(new_all, k_new, rng)
    rgb = "rgb({:.0f},{:.0f},{:.0f})".format(*(255 * np.asarray(seen)))
    dot = 2.0 if len(obs_i) + len(new_i) <= 20_000 else 1.2      # dense clouds: finer dots
    observed = go.Scatter3d(
        x=pts[obs_i, 0], y=pts[obs_i, 1], z=pts[obs_i, 2], mode="markers",
        name=f"observed ({len(obs_all):,})", marker=dict(size=dot, color=rgb),
        hovertemplate="x %{x}<br>y %{y}<br>z %{z}<extra>observed</extra>")
    completed = go.Scatter3d(
        x=pts[new_i, 0], y=pts[new_i, 1], z=pts[new_i, 2], mode="markers",
        name=f"completed ({len(new_all):,})",
        marker=dict(size=1.25 * dot, color=conf[new_i], colorscale=colorscale, cmin=0.0,
                    cmax=1.0, showscale=bool(len(new_i)),
                    colorbar=dict(title=dict(text="confidence"), len=0.6)),
        hovertemplate=("x %{x}<br>y %{y}<br>z %{z}<br>confidence %{marker.color:.2f}"
                       "<extra>completed</extra>"))
    rot = view_axes(pts, toward=pts[new_all] if len(new_all) else None)
    right, up, out = rot
    eye = 1.9 * out + 0.35 * up
    fig = go.Figure([observed, completed])
    fig.update_layout(
        margin=dict(l=0, r=0, t=10, b=0),
        legend=dict(x=0.01, y=0.99, itemsizing="constant",
                    title=dict(text="click to show / hide")),
        scene=dict(aspectmode="data",
                   camera=dict(up=dict(zip("xyz", map(float, up))),
                               eye=dict(zip("xyz", map(float, eye))))),
        updatemenus=[dict(type="buttons", direction="right", x=0.01, xanchor="left",
                          y=0.01, yanchor="bottom", showactive=True, buttons=[
                              dict(label="both", method="restyle",
                                   args=[{"visible": [True, True]}]),
                              dict(label="observed", method="restyle",
                                   args=[{"visible": [True, False]}]),
                              dict(label="completed", method="restyle",
                                   args=[{"visible": [False, True]}])])])
    plot = fig.to_html(full_html=False, include_plotlyjs=True, div_id=PLOT_DIV_ID,
                       default_height="100%", default_width="100%",
                       config=dict(displaylogo=False, responsive=True,
                                   toImageButtonOptions=dict(filename="review")))

    shown = (f"showing {len(obs_i):,} of {len(obs_all):,} observed points and "
             f"{len(new_i):,} of {len(new_all):,} completed points")
    if len(obs_i) < len(obs_all) or len(new_i) < len(new_all):
        shown += (f" (a seeded subsample for display, at most {k_max:,} points; the table "
                  "and the saved cloud count every point)")
    table = "\n".join(f"<tr><th>{_esc(k)}</th><td>{v}</td></tr>"
                      for k, v in _report_rows(rep))
    row = review_row(result, heading, observed_color=seen, colorscale=colorscale)
    embedded = {"format": _ROW_FORMAT, **{k: v for k, v in row.items()
                                           if k not in ("page", "thumbnail_png_bytes")},
                "thumbnail_png_base64": base64.b64encode(row["thumbnail_png_bytes"]).decode()}
    page = f"""<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<meta name="generator" content="o3d-cpun">
<title>{_esc(heading)}</title>
<script type="application/json" id="{_ROW_ID}">{_script_json(embedded)}</script>
<style>{_STYLE}</style>
</head>
<body>
<h1>{_esc(heading)}</h1>
<p class="display">{_esc(shown)}. Drag to turn, scroll to zoom; the colour of a completed
point is its confidence (0 to 1).</p>
{plot}
<table class="report">
{table}
</table>
</body>
</html>
"""
    path = Path(path)
    write_text(path, page)
    return path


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
    """Index rows for a batch: one per outcome (``o3d_cpun.batch.Outcome``: ``input``,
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
