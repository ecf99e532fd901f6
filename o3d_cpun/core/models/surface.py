"""The rim of a hole: the observed points next to each completed direction.

A completion starts where the observed surface stops. :func:`rim_neighbours` finds, for
each completed direction, the observed points whose directions are nearest and how badly
the model fits them. The completed surface (:class:`CompletedSurface`) carries that misfit
into the hole as a thin-plate spline through the residuals of the band around each hole
(:func:`fit_residual_spline`), fading over ``RIM_FADE_DEG``; where the spline cannot be
fitted, the weighted mean of the nearest residuals (:func:`rim_correction`) stands in.
Used by the pipeline and by ``network="auto"``, which scores its candidates on what the
completion will produce.
"""

from __future__ import annotations

import math

import numpy as np

from .regressor import R_CAP_FACTOR, RadialRegressor
from ..geometry.spherical import chord_angle, nearest_angle, unit_directions

__all__ = ["rim_neighbours", "rim_correction", "spline_residuals", "corrected_radius",
           "fit_residual_spline", "CompletedSurface", "SplineFitError", "NEIGHBOURS",
           "RIM_FADE_DEG"]

#: Observed neighbours of each completed direction (the rim correction and the confidence).
NEIGHBOURS = 20
#: The rim correction fades as ``exp(-angle / RIM_FADE_DEG)`` with the angle from the
#: nearest observed direction.
RIM_FADE_DEG = 180.0


def rim_neighbours(model: RadialRegressor, sph, theta: np.ndarray, phi: np.ndarray,
                   k: int = NEIGHBOURS, tree=None) -> tuple[np.ndarray, np.ndarray]:
    """The ``k`` observed points whose directions are nearest to each direction
    ``(theta, phi)``: their signed fit residuals ``r - r_model`` (m, k), in the units of
    ``sph.r``, and their angles from the direction (m, k) in radians, nearest first.
    ``tree``: a ``cKDTree`` of ``sph``'s unit directions, when the caller has one."""
    from scipy.spatial import cKDTree
    m = theta.shape[0]
    if m == 0 or len(sph) == 0:
        return np.zeros((m, 0)), np.zeros((m, 0))
    k = min(k, len(sph))
    if tree is None:
        tree = cKDTree(unit_directions(sph.theta, sph.phi))
    chord, j = tree.query(unit_directions(theta, phi), k=k)
    chord, j = chord.reshape(m, k), j.reshape(m, k)
    # only the observed points that are someone's neighbour are predicted
    used, inv = np.unique(j, return_inverse=True)
    resid = (sph.r[used] - model.predict(sph.theta[used], sph.phi[used]))[inv]
    return resid.reshape(m, k), chord_angle(chord)


def rim_correction(resid: np.ndarray, angle: np.ndarray, decay: float) -> np.ndarray:
    """``rim_correction``: the radial correction (m,) of completed directions from their
    nearest observed points' signed residuals and angles (:func:`rim_neighbours`).

    The inverse-angle weighted mean of the residuals, faded by ``exp(-angle_nearest /
    decay)`` (radians): next to the rim the completed surface meets the observed one
    where the model misfits it, deep in a hole the model's own prediction takes over.
    """
    if resid.shape[1] == 0:
        return np.zeros(resid.shape[0])
    w = 1.0 / np.maximum(angle, 1e-9)
    corr = (resid * w).sum(axis=1) / w.sum(axis=1)
    return corr * np.exp(-angle[:, 0] / decay)


def spline_residuals(model: RadialRegressor, sph, targets: np.ndarray, theta: np.ndarray,
                     phi: np.ndarray, nearest: np.ndarray, decay: float) -> np.ndarray:
    """The rim correction (m,) of the completed directions
    ``(theta, phi)`` from a thin-plate spline through the signed residuals ``r - r_model``
    of the observed points around the holes (the band, thinning and smoothing of
    ``network="spline"``: ``spline_band``, ``spline_points``, ``spline.SMOOTHING``;
    ``targets``: the missing cells' sample directions, ``pose.missing_cell_samples``).

    Where the nearest-residual mean (:func:`rim_correction`) carries the misfit only a
    few degrees into a hole, the spline continues its trend across the hole with least
    bending: the model gives the shape, the spline the local departure from it. Faded
    by ``exp(-nearest / decay)`` like the other (``nearest``: the angle in radians from
    each direction to the nearest observed one). Unlike the nearest mean it can leave
    the range of the residuals it was fitted on: that is how it continues a trend
    (:func:`corrected_radius` keeps the result within the model's cap). Observed points
    whose prediction was capped are left out. Raises
    :class:`SplineFitError` when the spline cannot be fitted (too few or coplanar
    support directions).
    """
    if theta.shape[0] == 0 or len(sph) == 0:
        return np.zeros(theta.shape[0])
    fit, scale = fit_residual_spline(model, sph, targets)
    return fit.predict(theta, phi) * scale * np.exp(-nearest / decay)


def fit_residual_spline(model: RadialRegressor, sph, targets: np.ndarray):
    """The thin-plate spline of :func:`spline_residuals` through the observed residuals
    around the holes, and the scale its values are in: ``(fit, scale)``, the correction
    at a direction being ``fit.predict(theta, phi) * scale`` before the fade. Raises
    :class:`SplineFitError` as :func:`spline_residuals` does."""
    from . import spline
    cfg = model.config
    scale = max(float(model.r_scale_), 1e-300)
    u = unit_directions(sph.theta, sph.phi)
    band = spline.support_mask(u, targets, cfg.spline_band) if targets.shape[0] else None
    if band is not None and band.sum() >= spline.MIN_SUPPORT:
        idx, widen = np.flatnonzero(band), None   # the band found: predict only there
    else:
        idx, widen = np.arange(len(sph)), targets  # fit_spline widens it over every point
    pred, spread = model.predict_with_spread(sph.theta[idx], sph.phi[idx])
    ok = np.isfinite(spread)
    idx, resid = idx[ok], (sph.r[idx] - pred)[ok] / scale
    if idx.shape[0] == 0:
        raise SplineFitError("every observed prediction near the holes was capped")
    try:
        fit = spline.fit_spline(sph.theta[idx], sph.phi[idx], resid, widen,
                                cfg.spline_band, cfg.spline_points)
    except (np.linalg.LinAlgError, ValueError) as exc:
        raise SplineFitError(f"{type(exc).__name__}: {exc}") from exc
    return fit, scale


class SplineFitError(RuntimeError):
    """The residual spline could not be fitted; the pipeline falls back to the nearest
    residuals and says so in ``report["fit"]["rim_correction"]``."""


def corrected_radius(r_model: np.ndarray, correction: np.ndarray,
                     spread: np.ndarray, r_cap: float = np.inf) -> np.ndarray:
    """The completed radius: the model's plus the rim correction, bounded below by half the
    model's so that a wild residual cannot fold the surface through the centre, and above
    by ``r_cap`` (the model's own cap, ``R_CAP_FACTOR`` times the largest observed radius,
    which a residual spline's trend could otherwise pass across a large hole); a capped
    prediction (``spread`` inf, see ``RadialRegressor.predict_with_spread``) keeps its
    cap."""
    r = np.minimum(np.maximum(r_model + correction, 0.5 * r_model), r_cap)
    return np.where(np.isfinite(spread), r, r_model)


class CompletedSurface:
    """The completed surface as a function of direction: the model's radius plus the rim
    correction, ``corrected_radius`` of both. The pipeline puts the completed points on
    it, counts them on its area and gives them its normals; ``network="auto"`` scores its
    candidates on it (``select.hidden_prediction``). The residual spline is fitted once,
    here, through the residuals of ``sph`` around ``targets``; where it cannot be, the
    nearest residuals are used (``used`` is then ``"nearest"``, ``failed`` says why).

    ``correction(theta, phi)`` is the rim correction alone, the same numbers as
    :func:`spline_residuals` or :func:`rim_correction` with :func:`rim_neighbours`.
    """

    def __init__(self, model: RadialRegressor, sph, targets: np.ndarray) -> None:
        from scipy.spatial import cKDTree
        self.model = model
        self.decay = math.radians(RIM_FADE_DEG)
        self.cap = R_CAP_FACTOR * model.r_max_
        self.tree = cKDTree(unit_directions(sph.theta, sph.phi))
        self.n_observed = len(sph)
        self.used, self.failed, self.fit, self.scale = "spline", None, None, 1.0
        if len(sph):
            try:
                self.fit, self.scale = fit_residual_spline(model, sph, targets)
            except SplineFitError as exc:
                self.used, self.failed = "nearest", str(exc)
        self.sph = sph

    def correction(self, theta: np.ndarray, phi: np.ndarray,
                   neighbours: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """``neighbours``: :func:`rim_neighbours` of these directions, when the caller has
        them already (the model is then not predicted on every observed point again)."""
        m = theta.shape[0]
        if m == 0 or self.n_observed == 0:
            return np.zeros(m)
        if neighbours is None and self.fit is None:
            neighbours = rim_neighbours(self.model, self.sph, theta, phi, tree=self.tree)
        if self.fit is not None:
            near = (nearest_angle(self.tree, theta, phi) if neighbours is None
                    else neighbours[1][:, 0])
            return self.fit.predict(theta, phi) * self.scale * np.exp(-near / self.decay)
        return rim_correction(*neighbours, self.decay)

    def __call__(self, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
        r, spread = self.model.predict_with_spread(theta, phi)
        return corrected_radius(r, self.correction(theta, phi), spread, self.cap)

    def stencil(self, theta: np.ndarray, phi: np.ndarray, near_theta: np.ndarray,
                near_phi: np.ndarray) -> np.ndarray:
        """The radii (B, k) at a finite-difference stencil: the directions ``(near_theta,
        near_phi)`` (B, k), each a small angle from the direction ``(theta[j], phi[j])``
        of its column. The same function as :meth:`__call__` there, the residual spline
        taken to first order about each column's direction (:meth:`.spline.SplineFit.
        predict_around`): one spline evaluation and one nearest-point query per column
        instead of one per direction."""
        if self.fit is None or self.n_observed == 0 or theta.shape[0] == 0:
            return self(near_theta.reshape(-1), near_phi.reshape(-1)).reshape(near_theta.shape)
        nt, npi = near_theta.reshape(-1), near_phi.reshape(-1)
        r, spread = self.model.predict_with_spread(nt, npi)
        # the fade's angle from the observed direction nearest to each column's own: one
        # tree query per column (deep in a hole of a dense cloud a query visits many
        # points), exact at the column's direction, first order at its neighbours
        _, j = self.tree.query(unit_directions(theta, phi), k=1)
        chord = np.linalg.norm(unit_directions(nt, npi).reshape(near_theta.shape + (3,))
                               - self.tree.data[j][None], axis=-1).reshape(-1)
        near = chord_angle(chord)
        s = self.fit.predict_around(theta, phi, near_theta, near_phi).reshape(-1)
        corr = s * self.scale * np.exp(-near / self.decay)
        return corrected_radius(r, corr, spread, self.cap).reshape(near_theta.shape)
