"""Headless figures of a completion: observed points blue-grey (:mod:`o3d_cpun.adapter.colors`),
completed points coloured by their confidence, the object turned to face the viewer.

The view follows the object, not the file's axes (:func:`view_axes`): the cloud's
largest extent runs across the picture and its smallest points at the viewer, unless the
file's z axis is one of the object's own axes (an upright scan), which then stays up.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from ..atomic import atomic_path
from ..adapter.colors import OBSERVED_COLOR, check_color
from ..core.result import CompletionResult
from ..errors import ConfigError, InputError
from ..optional import require

__all__ = ["save_preview", "preview_figure", "view_axes", "UP_AXES", "CONFIDENCE_CMAP"]

#: The named ``up`` choices of :func:`view_axes` besides "auto" and a vector.
UP_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
           "-x": (-1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "-z": (0.0, 0.0, -1.0)}
#: The colour map of the confidence (0 dark blue, 1 yellow; distinct from the blue-grey).
CONFIDENCE_CMAP = "plasma"
#: With ``up="auto"``, z stays up when it lies within this angle of the object's largest
#: or middle axis (a scan whose coordinates already stand the object up).
UPRIGHT_TOLERANCE_DEG = 10.0
#: The axes are estimated from at most this many points (a seeded subsample).
AXES_MAX_POINTS = 100_000


def _pyplot():
    matplotlib = require("matplotlib", "viz", "matplotlib")
    matplotlib.use("Agg")
    return require("matplotlib.pyplot", "viz", "matplotlib")


def _unit(v: Any, what: str) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        a = np.zeros(0)
    norm = float(np.linalg.norm(a)) if a.shape == (3,) and np.isfinite(a).all() else 0.0
    if norm == 0.0:
        raise ConfigError(f"{what} must be 'auto', one of {sorted(UP_AXES)} or three finite "
                          f"numbers not all zero, got {v!r}")
    return a / norm


def _signed(v: np.ndarray) -> np.ndarray:
    """``v`` with its largest component positive (a deterministic sign for an axis)."""
    return v if v[np.argmax(np.abs(v))] >= 0 else -v


def view_axes(points: np.ndarray, up: str | Sequence[float] = "auto",
              toward: np.ndarray | None = None) -> np.ndarray:
    """The directions a picture of ``points`` uses, as the rows of a rotation.

    Parameters
    ----------
    points : (n, 3) float array, n >= 1 (NaN rows are ignored).
    up : "auto", "x", "y", "z", "-x", "-y", "-z" or (3,) floats
        "auto": the principal axes of the cloud: the largest horizontal, the middle up,
        the smallest toward the viewer; but when z lies within
        :data:`UPRIGHT_TOLERANCE_DEG` of the largest or the middle axis, z is up (the
        coordinates already stand the object up) and the larger of the other two extents
        runs across. A named axis or a vector is up as given, the largest extent across it
        horizontal.
    toward : (k, 3) float array or None
        Points that should face the viewer (the completed ones): when their mean lies
        behind the cloud's, the view turns half round about the up axis.

    Returns
    -------
    (3, 3) float64, rows ``right``, ``up``, ``out`` (toward the viewer), orthonormal and
    right-handed (``out = right x up``): a point ``p`` appears at ``(p @ right, p @ up)``.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise InputError(f"points must have shape (n, 3), got {p.shape}")
    p = p[np.isfinite(p).all(axis=1)]
    if p.shape[0] == 0:
        raise InputError("points hold no finite point to orient a view by")
    if p.shape[0] > AXES_MAX_POINTS:
        p = p[np.random.default_rng(0).choice(p.shape[0], AXES_MAX_POINTS, replace=False)]
    mean = p.mean(axis=0)
    q = p - mean
    # the scale first, so that clouds at 1e-200 or 1e200 give the same axes
    q = q / max(float(np.abs(q).max()), np.finfo(np.float64).tiny)
    vals, vecs = np.linalg.eigh(q.T @ q)
    axes = vecs[:, np.argsort(vals)[::-1]].T          # rows: largest, middle, smallest

    if isinstance(up, str) and up == "auto":
        cos_tol = np.cos(np.radians(UPRIGHT_TOLERANCE_DEG))
        upright = np.abs(axes[:2, 2]).max() >= cos_tol
        u = np.array([0.0, 0.0, 1.0]) if upright else None
    elif isinstance(up, str):
        if up not in UP_AXES:
            raise ConfigError(f"up must be 'auto', one of {sorted(UP_AXES)} or three "
                              f"numbers, got {up!r}")
        u = np.array(UP_AXES[up])
    else:
        u = _unit(up, "up")

    if u is None:
        right, u = _signed(axes[0]), _signed(axes[1])
    else:
        # the largest extent in the plane across the up axis runs horizontal
        flat = q - np.outer(q @ u, u)
        w, v = np.linalg.eigh(flat.T @ flat)
        right = v[:, np.argmax(w)]
        right = _signed(right - (right @ u) * u)
        right /= np.linalg.norm(right)
    out = np.cross(right, u)
    if toward is not None:
        t = np.asarray(toward, dtype=np.float64).reshape(-1, 3)
        t = t[np.isfinite(t).all(axis=1)]
        if t.shape[0] and (t.mean(axis=0) - mean) @ out < 0:
            right, out = -right, -out                 # half a turn about up
    return np.stack([right, u, out])


def _subsample(n: int, k: int, rng: np.random.Generator) -> np.ndarray:
    """Sorted indices of at most ``k`` of ``n`` rows (all when n <= k)."""
    if n <= k:
        return np.arange(n)
    return np.sort(rng.choice(n, k, replace=False))


def preview_figure(result: CompletionResult, title: str = "",
                   views: Sequence[tuple[float, float]] = ((10, 0), (10, 180)),
                   max_points: int = 30000, truth: np.ndarray | None = None, *,
                   up: str | Sequence[float] = "auto",
                   completed_color: Sequence[float] | None = None,
                   observed_color: Sequence[float] = OBSERVED_COLOR,
                   cmap: str = CONFIDENCE_CMAP) -> Any:
    """The matplotlib Figure that :func:`save_preview` writes (close it when done)."""
    seen = check_color("observed_color", observed_color)
    done = None if completed_color is None else check_color("completed_color",
                                                              completed_color)
    if not views:
        raise ConfigError("views must hold at least one (elevation, azimuth) pair")
    if int(max_points) < 1:
        raise ConfigError(f"max_points must be at least 1, got {max_points!r}")
    plt = _pyplot()
    pts = np.asarray(result.points, dtype=np.float64)
    mask = np.asarray(result.completed_mask, dtype=bool)
    conf = np.asarray(result.confidence, dtype=np.float64)
    rot = view_axes(pts, up, toward=pts[mask] if mask.any() else None)
    centre = (pts.min(0) + pts.max(0)) / 2

    def to_view(a: np.ndarray) -> np.ndarray:
        # matplotlib's 3-D axes keep z vertical and look from -y at azimuth -90:
        # picture-right -> x, out of the picture -> -y, up -> z (a proper rotation)
        v = (a - centre) @ rot.T
        return np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)

    rng = np.random.default_rng(0)
    obs_i = np.flatnonzero(~mask)[_subsample(int((~mask).sum()), int(max_points), rng)]
    new_i = np.flatnonzero(mask)[_subsample(int(mask.sum()), int(max_points), rng)]
    obs, new = to_view(pts[obs_i]), to_view(pts[new_i])
    # a box fitted to the object (not a cube), so that it fills the picture
    extent = np.abs(to_view(pts)).max(axis=0)
    half = np.maximum(extent, 0.05 * float(extent.max()) or 1.0)
    with_bar = done is None and new.shape[0] > 0
    fig = plt.figure(figsize=(5.2 * len(views) + (0.9 if with_bar else 0.0), 5.0), dpi=110)
    axs = []
    scatter = None
    for k, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), k + 1, projection="3d", proj_type="ortho")
        ax.computed_zorder = False      # draw in call order: completed points on top
        ax.scatter(*obs.T, s=0.4, c=[seen], label=f"observed ({int((~mask).sum())})",
                   depthshade=False)
        if truth is not None and len(truth):
            tr = np.asarray(truth, dtype=np.float64).reshape(-1, 3)
            tr = tr[_subsample(tr.shape[0], max(int(max_points) // 6, 1), rng)]
            # faint and sparse, so the completed points stay visible through it
            ax.scatter(*to_view(tr).T, s=0.3, c=[(0.55, 0.55, 0.55)], alpha=0.25,
                       label="removed (truth)", depthshade=False)
        if new.shape[0]:
            label = f"completed ({int(mask.sum())})"
            if done is None:
                scatter = ax.scatter(*new.T, s=0.8, c=conf[new_i], cmap=cmap, vmin=0.0,
                                     vmax=1.0, label=label, depthshade=False)
            else:
                ax.scatter(*new.T, s=0.8, c=[done], label=label, depthshade=False)
        for setlim, h in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), half):
            setlim(-h, h)
        ax.view_init(elev=float(elev), azim=float(azim) - 90.0)
        ax.set_box_aspect(tuple(half), zoom=1.15)
        ax.set_axis_off()
        if k == 0:
            # plain dots: a colour-mapped legend marker would take one point's colour
            from matplotlib.lines import Line2D
            keys = [Line2D([], [], ls="", marker="o", ms=5, alpha=c.get_alpha() or 1.0,
                           color=(plt.get_cmap(cmap)(0.85) if c is scatter
                                  else c.get_facecolor()[0]), label=c.get_label())
                    for c in ax.collections]
            ax.legend(handles=keys, loc="upper left", fontsize=8)
        axs.append(ax)
    fig.subplots_adjust(left=0.01, right=0.9 if with_bar else 0.99, bottom=0.02,
                        top=0.92 if title else 0.98, wspace=0.02)
    if with_bar:
        cax = fig.add_axes((0.92, 0.2, 0.018, 0.6), label="<colorbar>")
        bar = fig.colorbar(scatter, cax=cax)
        bar.set_label("confidence of the completed points")
    if title:
        fig.suptitle(title)
    return fig


def save_preview(result: CompletionResult, path: str | os.PathLike, title: str = "",
                 views: Sequence[tuple[float, float]] = ((10, 0), (10, 180)),
                 max_points: int = 30000, truth: np.ndarray | None = None, *,
                 up: str | Sequence[float] = "auto",
                 completed_color: Sequence[float] | None = None,
                 observed_color: Sequence[float] = OBSERVED_COLOR,
                 cmap: str = CONFIDENCE_CMAP) -> Path:
    """Write a PNG of ``result`` with one 3-D scatter per view, atomically.

    Parameters
    ----------
    result : CompletionResult
    path : where the PNG goes (replaced atomically; never a half-written file).
    title : drawn above the views.
    views : (elevation, azimuth) pairs in degrees about the object's own axes
        (:func:`view_axes`): (0, 0) looks along the smallest axis with the largest
        horizontal, azimuth 180 from behind, elevation 90 from above. The view is turned
        so that the completed points face the viewer at azimuth 0.
    max_points : at most this many observed and this many completed points are drawn
        (a seeded subsample).
    truth : (k, 3) float array or None, drawn faint grey (the removed ground truth).
    up : "auto", an axis name ("x", "-y", ...) or a vector: see :func:`view_axes`.
    completed_color : None (default) colours the completed points by their confidence
        with a colour bar (0 to 1, ``cmap``); an (r, g, b) in [0, 1] colours them all so.
    observed_color : (r, g, b) in [0, 1] of the observed points.
    cmap : the matplotlib colour map of the confidence.

    Layers are drawn in order, observed, truth, completed, so completed points are never
    hidden behind observed ones: a review figure, not a depth-correct rendering.
    """
    from .common import _check_destination
    path = _check_destination(path, "a preview")
    fig = preview_figure(result, title, views, max_points, truth, up=up,
                         completed_color=completed_color, observed_color=observed_color,
                         cmap=cmap)
    plt = _pyplot()
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
    return path
