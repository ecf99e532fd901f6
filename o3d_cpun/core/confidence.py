"""The confidence stage: how far each completed point may lie from the true surface.

The estimate is measured, not assumed. The hole-surface stage (:mod:`.surfaces`) holds
out the band of observed points around each hole, fits the surface chosen for the hole
without it and measures how far that surface lies from the band's points (its band
error, at the band's median distance from the points the surface was fitted on). Deeper
into the hole the error grows: a completed point at distance ``s`` from the nearest
observed point gets ``band_error * max(s / band_distance, 1) ** GROWTH``, at least
``ERROR_FLOOR`` (0.1 %) of the diagonal. A hole whose band was too small to score takes
the median of the holes that were scored; where none was, the estimate is ``s`` itself
(a prior: an error as large as the extrapolation).

The confidence is ``1 - 2 ** (-tau / estimate)``, tau = ``CONF_TOLERANCE`` (1 %) of the
observed cloud's bounding-box diagonal: the chance that the point lies within tau of the
true surface were its error spread exponentially about the estimate (0.5 where the
estimate equals tau).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from .geometry.spherical import unit_directions

__all__ = ["reach_into_hole", "estimated_error", "probability_within",
           "completed_confidence", "GROWTH", "CONF_TOLERANCE", "ERROR_FLOOR"]

#: Growth of a hole's band error with the distance into the hole:
#: ``(s / band_distance) ** GROWTH`` (chosen on the development cases of
#: benchmarks.confidence).
GROWTH = 1.5
#: The confidence is the chance of an error below this share of the bounding-box diagonal
#: (the benchmarks' F-score tolerance).
CONF_TOLERANCE = 0.01
#: No estimate is finer than this share of the diagonal (a tenth of the tolerance): a
#: completed point's confidence stays below 0.999, never an observed point's 1.
ERROR_FLOOR = 0.001


def reach_into_hole(sph, new) -> np.ndarray:
    """Each completed point's distance (m,) to the nearest observed point of ``sph``, in
    its units: how far into its hole the point extrapolates. ``new``: a
    :class:`.generate.GeneratedPoints` about the same centre."""
    p_obs = unit_directions(sph.theta, sph.phi) * sph.r[:, None]
    d = new.directions
    p_new = unit_directions(d.theta, d.phi) * new.r[:, None]
    return cKDTree(p_obs).query(p_new)[0]


def estimated_error(reach: np.ndarray, region: np.ndarray, holes) -> np.ndarray:
    """Each completed point's estimated distance from the true surface (m,): its hole's
    band error (of the surface chosen for it, :class:`.surfaces.HoleSurface`) grown with
    its ``reach`` over the band's distance; ``region``: each point's hole label. A hole
    without a scored band takes the median error and distance of those with one; without
    any, the estimate is ``reach``."""
    scored = {h.label: (h.error, h.band_distance) for h in holes or []
              if h.error is not None and h.band_distance}
    if not scored:
        return np.asarray(reach, dtype=np.float64).copy()
    pooled = tuple(float(np.median([v[k] for v in scored.values()])) for k in (0, 1))
    e, s = np.array([scored.get(int(lb), pooled) for lb in region],
                    dtype=np.float64).reshape(-1, 2).T
    return e * np.maximum(reach / s, 1.0) ** GROWTH


def probability_within(error: np.ndarray, diagonal: float) -> np.ndarray:
    """The confidence of estimates ``error``: ``1 - 2 ** (-tau / error)`` in [0, 1], tau =
    ``CONF_TOLERANCE * diagonal`` (``diagonal`` in the units of ``error``); 1 for a zero
    estimate, 0 for a non-finite one."""
    tau = CONF_TOLERANCE * float(diagonal)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        c = 1.0 - np.exp2(-tau / np.asarray(error, dtype=np.float64))
    return np.clip(np.nan_to_num(c, nan=0.0, posinf=1.0, neginf=0.0), 0.0, 1.0)


def _summary(error: np.ndarray, diagonal: float, measured: bool) -> dict[str, Any]:
    """``report["fit"]["error_estimate"]``: median and 90th percentile of the estimates
    relative to ``diagonal``, to 6 significant digits (the fits run on BLAS threads, so
    the last bits can differ between machines)."""
    rel = error / max(diagonal, 1e-300)
    return {"median": float(f"{np.median(rel):.6g}"),
            "p90": float(f"{np.quantile(rel, 0.9):.6g}"),
            "measured": measured,
            "units": "estimated distance of the completed points from the true surface, "
                     "relative to the bounding-box diagonal"}


def completed_confidence(sph, new, diagonal: float, holes=None
                         ) -> tuple[np.ndarray, np.ndarray, dict[str, Any]]:
    """The confidence stage for the points ``new`` (a :class:`.generate.GeneratedPoints`)
    about the observed samples ``sph``: their confidence (m,), estimated error (m,, in
    the units of r) and the report's summary. ``diagonal``: the working frame's
    bounding-box diagonal; ``holes``: the :class:`.surfaces.HoleSurface` of each region
    (their band errors)."""
    reach = reach_into_hole(sph, new)
    err = np.maximum(estimated_error(reach, new.directions.region, holes),
                     ERROR_FLOOR * float(diagonal))
    measured = any(h.error is not None and h.band_distance for h in holes or [])
    return probability_within(err, diagonal), err, _summary(err, diagonal, measured)
