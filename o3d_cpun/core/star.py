"""How far a cloud is from star-shaped about its centre."""

from __future__ import annotations

import numpy as np

from .detect import make_grid

__all__ = ["non_star_share"]


def non_star_share(theta: np.ndarray, phi: np.ndarray, r: np.ndarray,
                   points_per_cell: float = 12.0, gap: float = 0.2,
                   min_count: int = 4) -> float:
    """Share (0..1) of occupied directions whose observed radii disagree.

    Directions are binned on a fine equal-area grid; a cell holding at least ``min_count``
    points disagrees when its sorted radii have a gap larger than ``gap`` times their
    median, that is two separate surfaces along the same directions (a mug handle, the
    far side of an ear). A smooth surface seen at a grazing angle spreads its radii
    without such a gap, so it is not counted.
    """
    if r.shape[0] == 0:
        return 0.0
    g = make_grid(r.shape[0], 0, points_per_cell)
    i, j = g.cell_of(theta, phi)
    cell = i * g.n_phi + j
    order = np.lexsort((r, cell))
    c, rs = cell[order], r[order]
    start = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    counts = np.diff(np.r_[start, c.shape[0]])
    big = counts >= min_count
    if not big.any():
        return 0.0
    steps = np.diff(rs)
    same = c[1:] == c[:-1]
    steps = np.where(same, steps, 0.0)
    # largest gap within each cell, relative to the cell's median radius
    cell_id = np.repeat(np.arange(start.shape[0]), counts)
    max_gap = np.zeros(start.shape[0])
    np.maximum.at(max_gap, cell_id[1:], steps)
    med = rs[start + counts // 2]
    disagree = (max_gap > gap * med) & big
    return float(disagree.sum() / big.sum())
