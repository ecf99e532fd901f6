"""``network="auto"``: choose the radial model per cloud by how well it extrapolates.

Which model completes best depends on the object. The choice is made on the observed
points alone: a pseudo-hole the shape of each detected region is moved onto observed
surface beside it (shifted in phi by the region's width, to the side where it covers the
fewest missing cells), its points are hidden, every candidate
is fitted on the rest, and each is scored by the MSE of r on the hidden points (its
prediction there carried through the same rim correction as the completion, from the
observed points that stay visible). The CPUN is kept unless another candidate's score is
lower by more than ``auto_margin`` standard errors of the paired difference
(:func:`paired_margin`, over the pseudo-hole's grid cells); of those that are, the
lowest score wins. The choice is then refitted on every observed point. Where no shifted
copy lands on observed surface (a polar cap or a band all around), the hidden points are
the band of observed cells nearest the hole.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import numpy as np

from ...config import CompletionConfig
from ...optional import import_torch
from ..geometry.grid import Detection
from .regressor import RadialRegressor
from .surface import CompletedSurface
from ..geometry.pose import missing_cell_samples
from ..geometry.spherical import SphericalSamples, unit_directions

__all__ = ["CANDIDATES", "REFERENCE", "copy_step", "pseudo_hole", "visible_samples",
           "hidden_prediction", "paired_margin", "choose", "select_network"]

#: The models ``network="auto"`` chooses among (the CPUN is itself a median ensemble of
#: its restarts). The spline is supported by the points around the hole it is asked to
#: fill: the pseudo-hole's while scoring, the detected holes' when refitted.
CANDIDATES = ("cpun", "nn", "nn-l", "sh", "spline")
#: The candidate ``network="auto"`` keeps unless another beats it clearly (``auto_margin``):
#: the library's model.
REFERENCE = "cpun"
#: A pseudo-hole must hide at least this share of the observed points to be scored on.
MIN_HIDDEN = 0.02


def _rim_band(det: Detection, i: np.ndarray, j: np.ndarray, fraction: float) -> np.ndarray:
    from scipy import ndimage
    w = det.grid.n_phi
    padded = np.pad(~det.missing, ((1, 1), (w, w)), mode="wrap")
    padded[0], padded[-1] = True, True          # the poles are not edges
    dist = ndimage.distance_transform_cdt(padded, metric="chessboard")[1:-1, w:-w]
    d = dist[i, j]
    for band in range(1, int(d.max(initial=0)) + 1):
        mask = d <= band
        if mask.mean() >= fraction:
            if mask.mean() > 0.5:
                # a coarse grid: one band is most of the cloud; hide a seeded share of it
                idx = np.flatnonzero(mask)
                keep = np.random.default_rng(0).choice(
                    idx, size=int(round(fraction * i.shape[0])), replace=False)
                mask = np.zeros(i.shape[0], dtype=bool)
                mask[keep] = True
            return mask
    return np.zeros(i.shape[0], dtype=bool)


def copy_step(width: int, n_phi: int) -> int | None:
    """How many columns :func:`pseudo_hole` moves a region ``width`` columns wide on a grid
    of ``n_phi`` columns (its width: the copy touches the region), or None where the copy
    has no room: the region spans half the columns or more."""
    if width >= n_phi // 2:
        return None                             # all around: no room beside it
    return max(int(width), 1)


def pseudo_hole(det: Detection, theta: np.ndarray, phi: np.ndarray,
                fraction: float = 0.1) -> tuple[np.ndarray, str]:
    """Observed points (n,) bool to hide, and how they were chosen ("shifted" or "rim").

    Each region's cells are shifted in phi by the region's width in columns, in the
    direction whose copy overlaps fewer missing cells; cells that are missing themselves
    are left out of the copy. A region gets no copy where :func:`copy_step` finds no room.
    """
    i, j = det.grid.cell_of(theta, phi)
    n_phi = det.grid.n_phi
    hole = np.zeros(det.missing.shape, dtype=bool)
    for reg in det.regions:
        rows, cols = reg.cells[:, 0], reg.cells[:, 1]
        step = copy_step(np.unique(cols).shape[0], n_phi)
        if step is None:
            continue
        best = None
        for sign in (1, -1):
            c2 = (cols + sign * step) % n_phi
            overlap = det.missing[rows, c2].mean()
            if best is None or overlap < best[0]:
                best = (overlap, c2)
        if best[0] < 0.5:
            hole[rows, best[1]] = True
    hole &= ~det.missing
    mask = hole[i, j]
    if mask.mean() >= MIN_HIDDEN and mask.mean() <= 0.5:
        return mask, "shifted"
    return _rim_band(det, i, j, max(fraction, MIN_HIDDEN)), "rim"


def visible_samples(theta: np.ndarray, phi: np.ndarray, r: np.ndarray,
                    seen: np.ndarray) -> SphericalSamples:
    """The observed points that stay visible (``seen``, (n,) bool) as samples about the
    origin, what the rim correction and the confidence terms of a pseudo-hole use."""
    return SphericalSamples(theta[seen], phi[seen], r[seen], np.flatnonzero(seen),
                            np.zeros(0, dtype=np.int64), np.zeros(3))


def hidden_prediction(model: RadialRegressor, theta: np.ndarray, phi: np.ndarray,
                      r: np.ndarray, hidden: np.ndarray) -> np.ndarray:
    """What a completion with ``model`` would put at the hidden directions: the model's
    radius, moved by the rim correction (the residual spline supported by the band around
    the hidden directions) computed from the visible points only, capped predictions left
    at their cap, as the completion does for a real hole."""
    surface = CompletedSurface(model, visible_samples(theta, phi, r, ~hidden),
                               unit_directions(theta[hidden], phi[hidden]))
    return surface(theta[hidden], phi[hidden])


def paired_margin(sq_err: np.ndarray, sq_ref: np.ndarray,
                  cells: np.ndarray) -> tuple[float, float]:
    """The difference of two candidates' MSE on the same hidden points, ``mean(sq_err -
    sq_ref)``, and its standard error with the points' grid cells (``cells``, (n,) ints)
    as the independent blocks: neighbouring points of one hole err together, so a standard
    error over points would call a difference that one corner of the pseudo-hole makes
    significant. (0, 0) without points; the error is 0 with a single cell; non-finite
    squared errors give a non-finite pair, which :func:`choose` never counts as clear
    (``select_network`` scores such a candidate None and leaves it out)."""
    if sq_err.shape[0] == 0:
        return 0.0, 0.0
    d = sq_err - sq_ref
    _, inv = np.unique(cells, return_inverse=True)
    n = np.bincount(inv).astype(float)
    total = np.bincount(inv, weights=d)          # each cell's sum of differences
    mean = float(d.mean())
    # the ratio estimator's variance: cells as the sampling units, sizes as weights
    k = n.shape[0]
    se = (math.sqrt(k / max(k - 1, 1) * float(np.sum((total - n * mean) ** 2)))
          / float(n.sum()) if k > 1 else 0.0)
    return mean, se


def choose(scores: dict[str, float | None], margins: dict[str, tuple[float, float]],
           margin: float, reference: str = REFERENCE) -> str:
    """The candidate ``network="auto"`` keeps: ``reference`` unless others beat it by more
    than ``margin`` standard errors (``margins``: :func:`paired_margin` against it, per
    candidate; a standard error of 0, one cell, never counts as clear), then the lowest
    score among those; with ``margin`` 0, or without a usable reference score, the lowest
    score. ``reference`` when nothing scored."""
    valid = {k: v for k, v in scores.items() if v is not None}
    if not valid:
        return reference
    if margin <= 0 or reference not in valid:
        return min(valid, key=valid.get)
    # a difference without a measurable spread (one cell) is not a clear one
    better = {k: v for k, v in valid.items() if k != reference and k in margins
              and margins[k][1] > 0 and margins[k][0] < -margin * margins[k][1]}
    return min(better, key=better.get) if better else reference


def select_network(theta: np.ndarray, phi: np.ndarray, r: np.ndarray, det: Detection,
                   cfg: CompletionConfig,
                   progress: Callable[[int, int, float], None] | None = None
                   ) -> tuple[RadialRegressor, dict[str, Any]]:
    """Fit every candidate without the pseudo-hole, refit the chosen one on all points.

    Returns the fitted model and a report: ``scores`` (MSE of r on the hidden points per
    candidate, after the rim correction of :func:`hidden_prediction`; None where it
    failed), ``margins_se`` (each scored candidate's score minus the CPUN's, in standard
    errors of :func:`paired_margin`, negative: better; None where the error is 0; empty
    when the CPUN itself was not scored), ``choice`` (:func:`choose` with
    ``cfg.auto_margin``), ``hidden_points``, ``pseudo_hole`` ("shifted" or "rim", as
    :func:`pseudo_hole` chose them), ``auto_margin``, ``seconds`` per candidate and
    ``errors`` (why a candidate failed). With no usable pseudo-hole, the CPUN is fitted
    and ``scores`` is empty.
    """
    # the candidates include the ReLU networks: without torch the choice would silently
    # be among fewer models, so the same seed could choose differently
    import_torch()
    hidden, how = pseudo_hole(det, theta, phi, cfg.validation_fraction or 0.1)
    scores: dict[str, float | None] = {}
    sq: dict[str, np.ndarray] = {}
    secs: dict[str, float] = {}
    errors: dict[str, str] = {}
    if hidden.any() and (~hidden).sum() >= cfg.min_points:
        for name in CANDIDATES:
            t = time.perf_counter()
            try:
                support = (unit_directions(theta[hidden], phi[hidden]) if name == "spline"
                           else None)
                m = RadialRegressor(cfg.replace(network=name, layers=None)).fit(
                    theta[~hidden], phi[~hidden], r[~hidden], support=support)
                pred = hidden_prediction(m, theta, phi, r, hidden)
                sq[name] = (pred - r[hidden]) ** 2
                err = float(np.mean(sq[name]))
                scores[name] = err if math.isfinite(err) else None
            except Exception as exc:  # a candidate that cannot fit is not chosen
                scores[name] = None
                errors[name] = f"{type(exc).__name__}: {exc}"
            secs[name] = time.perf_counter() - t
    margins: dict[str, tuple[float, float]] = {}
    if scores.get(REFERENCE) is not None:
        i, j = det.grid.cell_of(theta[hidden], phi[hidden])
        cells = i * det.grid.n_phi + j
        margins = {k: paired_margin(sq[k], sq[REFERENCE], cells)
                   for k, v in scores.items() if v is not None and k != REFERENCE}
    choice = choose(scores, margins, cfg.auto_margin, REFERENCE)
    model = RadialRegressor(cfg.replace(network=choice, layers=None)).fit(
        theta, phi, r, progress=progress,
        support=missing_cell_samples(det) if choice == "spline" else None)
    return model, {"choice": choice, "scores": scores, "hidden_points": int(hidden.sum()),
                   "pseudo_hole": how, "auto_margin": cfg.auto_margin,
                   # each candidate's MSE minus the CPUN's, in standard errors
                   "margins_se": {k: (d / se if se > 0 else None)
                                  for k, (d, se) in margins.items()},
                   "seconds": secs, "errors": errors}
