"""Headless figures in the style of the paper's Fig. 5: observed blue-grey, completed orange
(the colours of :mod:`o3d_cpun.colors`)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Sequence

import numpy as np

from .atomic import atomic_path
from .colors import COMPLETED_COLOR, OBSERVED_COLOR, check_color
from .core.result import CompletionResult
from .optional import require

__all__ = ["save_preview"]


def _pyplot():
    matplotlib = require("matplotlib", "viz", "matplotlib")
    matplotlib.use("Agg")
    return require("matplotlib.pyplot", "viz", "matplotlib")


def save_preview(result: CompletionResult, path: str | os.PathLike, title: str = "",
                 views: Sequence[tuple[float, float]] = ((20, -60), (20, 120)),
                 max_points: int = 30000, truth: np.ndarray | None = None, *,
                 completed_color: Sequence[float] = COMPLETED_COLOR,
                 observed_color: Sequence[float] = OBSERVED_COLOR) -> Path:
    """Write a PNG with one 3-D scatter per view (elevation, azimuth), atomically.

    ``completed_color`` / ``observed_color``: (r, g, b) in [0, 1] of the two layers.

    ``truth`` (k, 3), when given, is drawn faint grey (the removed ground truth). Layers
    are drawn in order, observed, truth, completed, so completed points are never hidden
    behind observed ones: a review figure, not a depth-correct rendering.
    """
    done = check_color("completed_color", completed_color)
    seen = check_color("observed_color", observed_color)
    plt = _pyplot()
    pts = np.asarray(result.points, dtype=np.float64)
    mask = result.completed_mask
    rng = np.random.default_rng(0)

    def sub(a: np.ndarray) -> np.ndarray:
        if a.shape[0] > max_points:
            return a[rng.choice(a.shape[0], max_points, replace=False)]
        return a

    obs, new = sub(pts[~mask]), sub(pts[mask])
    fig = plt.figure(figsize=(5.2 * len(views), 5.0), dpi=110)
    lo, hi = pts.min(0), pts.max(0)
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2
    for k, (elev, azim) in enumerate(views):
        ax = fig.add_subplot(1, len(views), k + 1, projection="3d")
        ax.computed_zorder = False      # draw in call order: completed points on top
        ax.scatter(*obs.T, s=0.4, c=[seen], label=f"observed ({(~mask).sum()})",
                   depthshade=False)
        if truth is not None and len(truth):
            # faint and sparse, so the completed points stay visible through it
            ax.scatter(*sub(np.asarray(truth))[: max_points // 6].T, s=0.3,
                       c=[(0.55, 0.55, 0.55)], alpha=0.25, label="removed (truth)",
                       depthshade=False)
        if new.shape[0]:
            ax.scatter(*new.T, s=0.8, c=[done], label=f"completed ({mask.sum()})",
                       depthshade=False)
        for setlim, m in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
            setlim(m - half, m + half)
        ax.view_init(elev=elev, azim=azim)
        ax.set_box_aspect((1, 1, 1))
        ax.set_xticklabels([])
        ax.set_yticklabels([])
        ax.set_zticklabels([])
        if k == 0:
            ax.legend(loc="upper left", markerscale=12, fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
    return path
