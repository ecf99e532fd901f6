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

The index and its rows live in :mod:`o3d_cpun.review.index`, the thumbnail in
:mod:`o3d_cpun.review.thumbnail`; both are importable from here too.
"""

from __future__ import annotations

import base64
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..atomic import write_text
from ..adapter.colors import OBSERVED_COLOR, check_color
from ..core.result import CompletionResult
from ..errors import ConfigError
from ..optional import require
from .preview import view_axes
from .common import (_COLORSCALE, _STYLE, _check_destination, _check_result, _esc,
                     _fmt_count, _fmt_seconds, _num, _scale, _script_json)
from .index import _ROW_FORMAT, _ROW_ID, ROW_KEYS, batch_rows, page_row, write_review_index
from .thumbnail import THUMBNAIL_SIZE, thumbnail_png

__all__ = ["review_html", "write_plotly_js", "write_review_index", "review_row", "page_row",
           "batch_rows",
           "thumbnail_png", "ROW_KEYS", "PLOT_DIV_ID", "THUMBNAIL_SIZE"]

#: The id of the plotly figure's ``<div>`` in a review page.
PLOT_DIV_ID = "o3d-cpun-view"


# --- small helpers ----------------------------------------------------------------------

def _plotly():
    return require("plotly.graph_objects", "review", "plotly")


def write_plotly_js(path: str | os.PathLike) -> Path:
    """plotly's JavaScript (the installed plotly's) at ``path``, for pages that share it;
    rewritten only when it differs, atomically."""
    from plotly.offline import get_plotlyjs
    path = _check_destination(path, "plotly's script")
    text = get_plotlyjs()
    try:
        if path.read_text(encoding="utf-8") == text:
            return path
    except (OSError, UnicodeDecodeError):
        pass
    write_text(path, text)
    return path


def _shared_script(script: Path, page: Path) -> str:
    """The ``src`` a page at ``page`` gives the shared ``script`` (written if absent): its
    path relative to the page's folder, with forward slashes."""
    if not script.suffix == ".js":
        raise ConfigError(f"plotly_js must be a .js file, got {script}")
    if not script.is_file():
        write_plotly_js(script)
    rel = os.path.relpath(os.path.abspath(script), os.path.dirname(os.path.abspath(page)))
    return rel.replace(os.sep, "/")


def _input_colors(result: CompletionResult, n_observed: int) -> np.ndarray | None:
    """(n_observed, 3) float in [0, 1]: the observed points' own colours where the input
    cloud had colours (not the ones the adapter filled in), else None."""
    from ..adapter.clouds import input_colors
    c = input_colors(result)
    return c if c is not None and c.shape == (n_observed, 3) else None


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
    surface = {(h.get("piece"), h.get("region")): h.get("surface")
               for h in rep.get("holes") or [] if isinstance(h, dict)}
    parts = []
    for r in regions:
        d = r.get("direction")
        share = _num(r.get("solid_angle_fraction"))
        txt = "toward (" + ", ".join(f"{float(c):+.2f}" for c in d) + ")" if d else "a hole"
        if share is not None:
            txt += f", {100 * share:.1f} % of the directions"
        kind = surface.get((r.get("piece"), r.get("label")))
        if kind == "open":
            txt += ", left open (no surface predicts it)"
        elif kind:
            txt += f", filled by the {kind} surface"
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
                         "bounding-box diagonal; "
                         + ("measured on each hole's rim band" if err.get("measured")
                            else "a prior: no hole's rim band was measured") + ")</span>"))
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
                title: str | None = None, max_points: int = 50_000, seed: int = 0,
                observed_color: Sequence[float] = OBSERVED_COLOR,
                colorscale: str = _COLORSCALE,
                plotly_js: str | os.PathLike | None = None) -> Path:
    """Write one HTML page that reviews ``result``, atomically.

    The page opens offline (nothing is fetched): a 3-D view (drag to turn, scroll to zoom)
    of the observed points in the scan's own colours (``observed_color`` where it has
    none) and the completed points coloured by confidence (``colorscale``, 0 to 1, with a
    colour bar), buttons and legend entries that show or hide either layer, and a table of
    the report's main figures: points in / added / out, the missing regions, network,
    epochs, loss, seconds, pose, why nothing was completed, warnings. plotly's JavaScript
    (4.8 MB) is inlined, or with ``plotly_js`` read from that file (written there if it is
    not; ``batch --html`` shares one beside all its pages).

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
    plotly_js : None (inline), or the path of a ``plotly.min.js`` the page loads by its
        path relative to the page (so that the folder moves whole).

    Returns
    -------
    Path : ``path``.

    The view is turned as the PNG preview is (:func:`o3d_cpun.review.preview.view_axes`): the
    object's largest extent across, the completed side toward the viewer. The figure is
    the first ``.plotly-graph-div`` of the page (id :data:`PLOT_DIV_ID`); its trace 0 is
    the observed points, trace 1 the completed ones.
    """
    path = _check_destination(path, "a review page")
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
    rgb: Any = "rgb({:.0f},{:.0f},{:.0f})".format(*(255 * np.asarray(seen)))
    own = _input_colors(result, len(obs_all))
    if own is not None:                 # the scan's own colours, as #rrggbb
        c = np.clip(np.round(own[obs_i] * 255), 0, 255).astype(np.int64)  # rows 0..n-1
        rgb = [f"#{r:02x}{g:02x}{b:02x}" for r, g, b in c]
    dot = 2.0 if len(obs_i) + len(new_i) <= 20_000 else 1.2      # dense clouds: finer dots
    # float32 coordinates (plotly stores arrays in binary) halve the page; float64 where
    # float32 would move a point by 1e-5 of the object's size (offsets of 1e6, say), so that
    # the coordinates the page shows on hover stay the cloud's
    diag = float(np.linalg.norm(np.ptp(pts, axis=0)))
    shown_pts = pts.astype(np.float32)
    if not np.abs(shown_pts - pts).max() <= 1e-5 * diag:
        shown_pts = pts
    observed = go.Scatter3d(
        x=shown_pts[obs_i, 0], y=shown_pts[obs_i, 1], z=shown_pts[obs_i, 2], mode="markers",
        name=f"observed ({len(obs_all):,})", marker=dict(size=dot, color=rgb),
        hovertemplate="x %{x}<br>y %{y}<br>z %{z}<extra>observed</extra>")
    completed = go.Scatter3d(
        x=shown_pts[new_i, 0], y=shown_pts[new_i, 1], z=shown_pts[new_i, 2], mode="markers",
        name=f"completed ({len(new_all):,})",
        marker=dict(size=1.25 * dot, color=conf[new_i].astype(np.float32),
                    colorscale=colorscale, cmin=0.0,
                    cmax=1.0, showscale=bool(len(new_i)),
                    colorbar=dict(title=dict(text="confidence"), len=0.6)),
        hovertemplate=("x %{x}<br>y %{y}<br>z %{z}<br>confidence %{marker.color:.2f}"
                       "<extra>completed</extra>"))
    rot = view_axes(pts, toward=pts[new_all] if len(new_all) else None)
    right, up, out = rot
    # plotly scales the scene so that its longest side spans the view: the eye steps back
    # as the object stands taller than it is wide, so that a tall one is not cropped
    ext = np.ptp(pts @ rot.T, axis=0)
    tall = float(ext[1] / ext[0]) if ext[0] > 0 else 1.0
    eye = (1.9 * out + 0.35 * up) * max(1.0, min(tall, 8.0)) ** 0.7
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
    script: Any = True
    if plotly_js is not None:
        script = _shared_script(Path(plotly_js), path)
    plot = fig.to_html(full_html=False, include_plotlyjs=script, div_id=PLOT_DIV_ID,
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
