"""The confidence stage: how far each completed point may lie from the true surface.

The estimate (:func:`error_estimate`) adds four symptoms of an undetermined surface, each
a length: where a second, independent model (spherical harmonics) parts from the
completed surface; where the restarts (each in its own frame) disagree; how badly the
model fits the observed points next to the direction; and how far along the surface the
point lies from the nearest observed direction. The confidence is
``exp(-estimate / (CONF_ERROR * diagonal))``: a ranking of the completed points (the more
confident half has the smaller error on most benchmark runs), not a calibrated
probability.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..config import CompletionConfig
from ..errors import CompletionError
from .models.regressor import RadialRegressor
from .models.surface import NEIGHBOURS, rim_neighbours
from .geometry.spherical import nearest_angle_to, to_spherical

__all__ = ["error_estimate", "estimate_confidence", "local_residual", "second_opinion",
           "completed_confidence", "error_terms", "ESTIMATE_TERMS", "CONF_SLOPE",
           "CONF_ERROR"]

#: Growth of the estimated error with the arc from the nearest observed direction (error
#: per unit of ``r * angle``): a fixed prior, not fitted per cloud.
CONF_SLOPE = 1.0
#: Estimated error, as a fraction of the observed cloud's bounding-box diagonal, at which
#: the confidence is 1/e.
CONF_ERROR = 0.05
#: The terms of :func:`error_estimate`, in the order :func:`error_terms` returns them.
ESTIMATE_TERMS = ("disagreement", "spread", "local_residual", "arc")


def _terms(r: np.ndarray, r_second: np.ndarray, spread: np.ndarray, nearest_angle: np.ndarray,
           local: np.ndarray | None) -> dict[str, np.ndarray]:
    """The terms :func:`error_estimate` adds, each a length in the units of ``r``."""
    return {"disagreement": np.abs(r - r_second), "spread": spread,
            "local_residual": np.zeros_like(r) if local is None else local,
            "arc": CONF_SLOPE * np.abs(r) * nearest_angle}


def error_estimate(r: np.ndarray, r_second: np.ndarray, spread: np.ndarray,
                   nearest_angle: np.ndarray, local: np.ndarray | None = None) -> np.ndarray:
    """An estimate (m,) of each completed point's distance from the true surface, in the
    units of ``r``: ``|r - r_second| + spread + local + CONF_SLOPE * r * nearest_angle``
    (``r``: the completed radius; ``r_second``: :func:`second_opinion`'s; ``local``:
    :func:`local_residual`). Non-finite where a prediction was capped (spread inf)."""
    t = _terms(r, r_second, spread, nearest_angle, local)
    return t["disagreement"] + t["spread"] + t["arc"] + t["local_residual"]


def estimate_confidence(error: np.ndarray, diagonal: float) -> np.ndarray:
    """``exp(-error / (CONF_ERROR * diagonal))`` in [0, 1], ``diagonal`` the observed
    cloud's bounding-box diagonal in the units of ``error``; 0 for a non-finite estimate."""
    with np.errstate(invalid="ignore", over="ignore"):
        c = np.exp(-error / max(CONF_ERROR * float(diagonal), 1e-300))
    return np.clip(np.nan_to_num(c, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)


def local_residual(model: RadialRegressor, sph, theta: np.ndarray, phi: np.ndarray,
                   k: int = NEIGHBOURS,
                   neighbours: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Mean ``|r_model - r|`` (m,) of the ``k`` observed points whose directions are nearest
    to each direction ``(theta, phi)``: the model's fit error where the completion of each
    direction starts from. ``neighbours``: :func:`.rim.rim_neighbours` of these directions,
    when already computed."""
    resid, _ = neighbours if neighbours is not None else rim_neighbours(model, sph, theta,
                                                                        phi, k)
    return np.abs(resid).mean(axis=1) if resid.shape[1] else np.zeros(theta.shape[0])


def second_opinion(model: RadialRegressor, sph, cfg: CompletionConfig) -> RadialRegressor:
    """The independent model the disagreement term compares with: spherical harmonics
    fitted on the observed samples ``sph`` (for ``network="sh"`` two degrees lower)."""
    if model.config.network == "sh":
        low = cfg.replace(network="sh", sh_max_degree=max(model.sh_.degree - 2, 1),
                          validation_fraction=0.0)
        return RadialRegressor(low).fit(sph.theta, sph.phi, sph.r)
    return RadialRegressor(cfg.replace(network="sh", layers=None)).fit(sph.theta, sph.phi,
                                                                        sph.r)


def _summary(error: np.ndarray, diagonal: float) -> dict[str, Any]:
    """``report["fit"]["error_estimate"]``: median and 90th percentile of the finite
    estimates relative to ``diagonal`` (None without any), to 6 significant digits (the
    harmonics' least squares runs on BLAS threads, so the last bits can differ between
    machines)."""
    fin = error[np.isfinite(error)] / max(diagonal, 1e-300)
    return {"median": float(f"{np.median(fin):.6g}") if fin.size else None,
            "p90": float(f"{np.quantile(fin, 0.9):.6g}") if fin.size else None,
            "units": "estimated error of the completed points (prior, not calibrated), "
                     "relative to the bounding-box diagonal"}


def completed_confidence(model: RadialRegressor, sph, new, cfg: CompletionConfig,
                         diagonal: float) -> tuple[np.ndarray, dict[str, Any]]:
    """The confidence stage: the confidence (m,) of the points ``new`` (a
    :class:`.generate.GeneratedPoints`) and its report summary. ``diagonal``: the working
    frame's bounding-box diagonal, in the units of r."""
    d = new.directions
    neighbours = new.neighbours
    if neighbours[0] is None:
        neighbours = rim_neighbours(model, sph, d.theta, d.phi)
    r_second = second_opinion(model, sph, cfg).predict(d.theta, d.phi)
    local = local_residual(model, sph, d.theta, d.phi, neighbours=neighbours)
    err = error_estimate(new.r, r_second, new.spread, d.nearest_observed, local)
    return estimate_confidence(err, diagonal), _summary(err, diagonal)


def error_terms(result) -> dict[str, np.ndarray]:
    """The four terms of :func:`error_estimate` for the completed points of ``result`` (a
    CompletionResult), each (m,) and relative to the working frame's bounding-box diagonal
    (the diagonal the confidence is scaled by); their sum is the estimate. Recovered from
    the result: the observed points, the frame and the fitted model (the second model is
    refitted). Empty arrays when nothing was completed. Raises CompletionError where a
    completed point lies at the centre (its direction cannot be recovered)."""
    mask = result.completed_mask
    if not mask.any() or result.model is None:
        return {k: np.zeros(0) for k in ESTIMATE_TERMS}
    q = result.frame.to_frame(result.points[~mask])
    sph = to_spherical(q, centre=np.zeros(3))
    new = to_spherical(result.frame.to_frame(result.points[mask]), centre=np.zeros(3))
    if len(new) != int(mask.sum()):
        raise CompletionError("a completed point lies at the centre (its radius was clipped "
                              "to 0), so its direction cannot be recovered from the result")
    diagonal = max(float(np.linalg.norm(q.max(axis=0) - q.min(axis=0))), 1e-300)
    nearest = nearest_angle_to(sph.theta, sph.phi, new.theta, new.phi)
    _, spread = result.model.predict_with_spread(new.theta, new.phi)
    cfg = CompletionConfig(**result.report["config"])
    r_second = second_opinion(result.model, sph, cfg).predict(new.theta, new.phi)
    local = local_residual(result.model, sph, new.theta, new.phi)
    return {k: t / diagonal for k, t in _terms(new.r, r_second, spread, nearest, local).items()}
