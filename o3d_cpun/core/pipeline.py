"""Completion on arrays: cloud in, spherical samples, fitted radial model, missing cells,
new points, augmented cloud out (paper sections 2.3-2.5 and 3.2)."""

from __future__ import annotations

import dataclasses
import math
import platform
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..config import CompletionConfig
from ..errors import CompletionError, NotStarShapedError
from . import pose as pose_mod
from .detect import Detection, detect_missing, make_grid
from .generate import generate_directions, nearest_angle_to, surface_frame
from .regressor import RadialRegressor, clear_frames
from .rim import (NEIGHBOURS, CompletedSurface, corrected_radius,
                  rim_correction, rim_neighbours)
from .select import select_network
from .spherical import to_spherical, unit_directions
from .star import non_star_share
from .validate import check_points

__all__ = ["CompletionResult", "complete_points", "NotStarShapedWarning", "confidence_of",
           "recompute_confidence", "error_terms",
           "agreement_confidence", "estimate_confidence", "error_estimate", "local_residual",
           "rim_neighbours", "rim_correction",
           "frame_angles", "frame_points", "missing_share"]

#: Angular distance (radians) from the nearest observed direction at which the distance
#: part of the confidence falls to 1/e.
CONF_ANGLE = 0.35
#: ``pose="auto"`` estimates the pose from at most this many points (a seeded subsample).
POSE_MAX_POINTS = 100_000
#: Restart spread, relative to the predicted radius, at which the spread part falls to 1/e.
CONF_SPREAD = 0.03
#: Relative disagreement |r - r_second| / r at which the agreement confidence is 1/e.
CONF_AGREE = 0.05
#: Observed neighbours whose fit residual enters the agreement confidence
#: (:func:`local_residual`); the same as the rim correction's.
CONF_NEIGHBOURS = NEIGHBOURS
#: ``confidence="estimate"``: growth of the estimated error with the arc from the nearest
#: observed direction (error per unit of ``r * angle``). 0.5 until session 17; 1.0 (the
#: arc counted twice) ranked the errors at least as well under the defaults of sessions
#: 12, 14 and 17, on the development and the held-out cases (docs/BENCHMARKS.md,
#: "Confidence").
CONF_SLOPE = 1.0
#: ``confidence="estimate"``: estimated error, as a fraction of the observed cloud's
#: bounding-box diagonal, at which the confidence is 1/e.
CONF_ERROR = 0.05


class NotStarShapedWarning(UserWarning):
    """The cloud is not star-shaped about its centre beyond ``star_tolerance``."""


@dataclass(frozen=True)
class CompletionResult:
    """What a completion returns (the one result type of the library).

    Attributes
    ----------
    points : (n + m, 3) array
        The augmented cloud: every original (valid) point in input order and bit-identical,
        then the m completed points, in the dtype of the input.
    completed_mask : (n + m,) bool, True for the completed points.
    confidence : (n + m,) float64 in [0, 1]; 1 for observed points (see
        :func:`estimate_confidence`, :func:`agreement_confidence` and
        :func:`confidence_of`).
    normals : (n + m, 3) float64 or None; the input's normals then the fitted surface's.
    source_index : (n,) int64, the input row of each original point (differs from
        ``arange`` only when invalid points were dropped).
    missing_regions : list of MissingRegion; ``direction`` in the input's axes, the angle
        ranges in the frame the completion worked in (``rotation``, identity unless
        ``pose="auto"``).
    model : RadialRegressor (None when nothing was missing and no fit was needed)
    report : dict, JSON-serialisable: counts, regions, losses, seconds per stage, seed, versions.
    cloud : the augmented cloud in the caller's type (set by the adapters; the array
        ``points`` for array input).
    detection : Detection, the grid, counts and missing cells.
    """

    points: np.ndarray
    completed_mask: np.ndarray
    confidence: np.ndarray
    normals: np.ndarray | None
    source_index: np.ndarray
    missing_regions: list
    model: RadialRegressor | None
    report: dict
    cloud: Any = None
    detection: Detection | None = field(default=None, repr=False)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) float64: the pose rotation the completion worked in (identity with
        ``pose="none"``); see :func:`frame_angles`."""
        return np.asarray(self.report.get("pose", {}).get("rotation", np.eye(3)), dtype=np.float64)

    @property
    def n_completed(self) -> int:
        return int(self.completed_mask.sum())

    @property
    def completed_points(self) -> np.ndarray:
        return self.points[self.completed_mask]


def confidence_of(nearest_angle: np.ndarray, spread: np.ndarray, r: np.ndarray) -> np.ndarray:
    """``confidence="extrapolation"``: confidence in [0, 1] of completed points.

    ``exp(-angle / CONF_ANGLE) * exp(-(spread / r) / CONF_SPREAD)``: far from every observed
    direction the model extrapolates further, and where the restarts disagree the data
    did not determine the surface. A capped prediction (spread inf) gets 0.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(r > 0, spread / np.maximum(r, 1e-300), np.inf)
    c = np.exp(-nearest_angle / CONF_ANGLE) * np.exp(-rel / CONF_SPREAD)
    return np.clip(np.nan_to_num(c, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)


def agreement_confidence(r: np.ndarray, r_second: np.ndarray, spread: np.ndarray,
                         local_residual: np.ndarray | None = None) -> np.ndarray:
    """``confidence="agreement"``:
    ``exp(-(|r - r_second| + local_residual) / r / CONF_AGREE)``.

    ``r_second`` is a second, independent model's radius in the same directions (a
    spherical-harmonics fit for the networks; for ``network="sh"`` the harmonics two
    degrees lower): where two model families agree the completion is better determined
    than where they part. ``local_residual`` (optional, same units as ``r``) is how badly
    the model fits the observed points next to each completed direction (see
    :func:`local_residual`): a surface extrapolated from where it does not even fit the
    data is less trustworthy. A capped prediction (spread inf) gets 0.
    """
    with np.errstate(invalid="ignore", divide="ignore"):
        dev = np.abs(r - r_second)
        if local_residual is not None:
            dev = dev + local_residual
        rel = dev / np.maximum(r, 1e-300)
    c = np.where(np.isfinite(spread) & (r > 0), np.exp(-rel / CONF_AGREE), 0.0)
    return np.clip(np.nan_to_num(c, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)


#: The terms of :func:`error_estimate`, in the order :func:`error_terms` returns them.
ESTIMATE_TERMS = ("disagreement", "spread", "local_residual", "arc")


def _estimate_terms(r: np.ndarray, r_second: np.ndarray, spread: np.ndarray,
                    nearest_angle: np.ndarray,
                    local_residual: np.ndarray | None) -> dict[str, np.ndarray]:
    """The terms :func:`error_estimate` adds, each a length in the units of ``r``
    (``"local_residual"`` zero when not given)."""
    return {"disagreement": np.abs(r - r_second), "spread": spread,
            "local_residual": (np.zeros_like(r) if local_residual is None
                               else local_residual),
            "arc": CONF_SLOPE * np.abs(r) * nearest_angle}


def error_estimate(r: np.ndarray, r_second: np.ndarray, spread: np.ndarray,
                   nearest_angle: np.ndarray,
                   local_residual: np.ndarray | None = None) -> np.ndarray:
    """``confidence="estimate"``: an estimate (m,) of each completed point's distance from
    the true surface, in the units of ``r``:
    ``|r - r_second| + spread + local_residual + CONF_SLOPE * r * nearest_angle``.

    Four symptoms of an undetermined surface, each a length: where a second, independent
    model (:func:`_second_opinion`) parts from the fit; where the restarts (each in its own
    frame) disagree; how badly the model fits the observed points next to the direction
    (:func:`local_residual`: large where a direction sees two surfaces); and how far along
    the surface the point lies from the nearest observed direction (the arc
    ``r * angle``; an extrapolation drifts further the further it goes). ``CONF_SLOPE`` is
    a fixed prior, not fitted per cloud. Non-finite where a prediction was capped (spread
    inf).
    """
    t = _estimate_terms(r, r_second, spread, nearest_angle, local_residual)
    return t["disagreement"] + t["spread"] + t["arc"] + t["local_residual"]


def estimate_confidence(error: np.ndarray, diagonal: float) -> np.ndarray:
    """``confidence="estimate"`` (the default): ``exp(-error / (CONF_ERROR * diagonal))``
    with ``error`` from :func:`error_estimate` and ``diagonal`` the observed cloud's
    bounding-box diagonal in the same units: 1/e at an estimated error of 5 % of the
    diagonal. A non-finite estimate (a capped prediction) gets 0."""
    with np.errstate(invalid="ignore", over="ignore"):
        c = np.exp(-error / max(CONF_ERROR * float(diagonal), 1e-300))
    return np.clip(np.nan_to_num(c, nan=0.0, posinf=0.0, neginf=0.0), 0.0, 1.0)


def local_residual(model: RadialRegressor, sph, theta: np.ndarray, phi: np.ndarray,
                   k: int = CONF_NEIGHBOURS,
                   neighbours: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Mean ``|r_model - r|`` of the ``k`` observed points whose directions are nearest to
    each of the directions ``(theta, phi)``, (m,) in the units of ``sph.r``: the model's
    fit error where the completion of each direction starts from. ``neighbours``: the
    output of :func:`rim_neighbours` for these directions, when already computed."""
    resid, _ = neighbours if neighbours is not None else rim_neighbours(model, sph, theta,
                                                                        phi, k)
    return np.abs(resid).mean(axis=1) if resid.shape[1] else np.zeros(theta.shape[0])


def _estimate_summary(error: np.ndarray, diagonal: float) -> dict[str, Any]:
    """``report["fit"]["error_estimate"]``: median and 90th percentile of the finite
    :func:`error_estimate` values relative to ``diagonal`` (None without any), to 6
    significant digits: the harmonics' least squares runs on BLAS threads, so the last
    bits can differ between a local and a cluster run."""
    fin = error[np.isfinite(error)] / max(diagonal, 1e-300)
    return {"median": float(f"{np.median(fin):.6g}") if fin.size else None,
            "p90": float(f"{np.quantile(fin, 0.9):.6g}") if fin.size else None,
            "units": "estimated error of the completed points (prior, not calibrated), "
                     "relative to the bounding-box diagonal"}


def _completed_confidence(mode: str, model: RadialRegressor, sph, theta: np.ndarray,
                          phi: np.ndarray, nearest: np.ndarray, r_fit: np.ndarray,
                          r_out: np.ndarray, spread: np.ndarray, neighbours, diagonal: float,
                          cfg: CompletionConfig) -> tuple[np.ndarray, dict[str, Any] | None]:
    """The confidence (m,) of completed directions ``(theta, phi)`` under ``mode`` (a
    ``CompletionConfig.confidence`` choice), and with ``"estimate"`` its report summary.
    ``r_fit``, ``spread``: the model's combined radius and restart spread there (before the
    rim correction); ``r_out``: the completed radius (after it), which the second
    opinion's disagreement is measured from (``"estimate"``, ``"agreement"``);
    ``nearest``: the angle to the nearest observed direction;
    ``neighbours``: :func:`rim_neighbours` of the directions or (None, None);
    ``diagonal``: the working frame's bounding-box diagonal, in the units of r."""
    if mode == "extrapolation":
        return confidence_of(nearest, spread, r_fit), None
    if neighbours[0] is None:
        neighbours = rim_neighbours(model, sph, theta, phi)
    r_second = _second_opinion(model, sph, cfg).predict(theta, phi)
    e_local = local_residual(model, sph, theta, phi, neighbours=neighbours)
    if mode == "estimate":
        err = error_estimate(r_out, r_second, spread, nearest, e_local)
        return estimate_confidence(err, diagonal), _estimate_summary(err, diagonal)
    return agreement_confidence(r_out, r_second, spread, e_local), None


def _recovered(result: CompletionResult):
    """What :func:`recompute_confidence` and :func:`error_terms` need, recovered from
    ``result``: the observed points' spherical coordinates in the working frame, the
    completed directions (their ``r``: the completed radius), the angle of each to the
    nearest observed direction, the model's combined radius and restart spread there, and
    the frame's diagonal (None when nothing was completed)."""
    mask = result.completed_mask
    if not mask.any() or result.model is None:
        return None
    q = frame_points(result, result.points[~mask])
    sph = to_spherical(q, centre=np.zeros(3))
    new = frame_angles(result, result.points[mask])
    if len(new) != int(mask.sum()):
        raise CompletionError("a completed point lies at the centre (its radius was clipped "
                              "to 0), so its direction cannot be recovered from the result; "
                              "complete again with the confidence wanted")
    diagonal = float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))
    nearest = nearest_angle_to(sph.theta, sph.phi, new.theta, new.phi)
    r_fit, spread = result.model.predict_with_spread(new.theta, new.phi)
    return sph, new, nearest, r_fit, spread, diagonal


def recompute_confidence(result: CompletionResult, mode: str) -> np.ndarray:
    """The completed points' confidence (m,) under another ``confidence`` mode, from
    ``result`` alone, without detecting or fitting again (the fitted ``result.model``, the
    observed points, the frame in ``result.report``; only the second model of
    ``"agreement"`` and ``"estimate"`` is refitted, as the completion fits it). Equal to
    what ``complete(..., confidence=mode)`` with the same settings gives, to rounding: the
    directions are recovered from the stored points, which are in the input's dtype (for
    float32 input far from the origin the recovered angles, and so the values, are only
    as good as float32's step at those coordinates). Raises ConfigError for an unknown
    mode, CompletionError where a completed point lies at the centre."""
    cfg = CompletionConfig(**result.report["config"]).replace(confidence=mode)
    got = _recovered(result)
    if got is None:
        return np.zeros(0)
    sph, new, nearest, r_fit, spread, diagonal = got
    conf, _ = _completed_confidence(mode, result.model, sph, new.theta, new.phi, nearest,
                                    r_fit, new.r, spread, (None, None), diagonal, cfg)
    return conf


def error_terms(result: CompletionResult) -> dict[str, np.ndarray]:
    """The four terms of :func:`error_estimate` for the completed points of ``result``,
    each (m,) and relative to the bounding-box diagonal of the observed points in the
    working frame (the diagonal the confidence is scaled by):
    ``"disagreement"`` (``|r - r_second|``, r the completed radius), ``"spread"``,
    ``"local_residual"`` and ``"arc"`` (``CONF_SLOPE * r * angle``). Their sum is the
    estimate behind ``confidence="estimate"`` (inf where a prediction was capped). For
    studying which symptom ranks the error where (``benchmarks/confidence.py --terms``);
    recovered from the result like :func:`recompute_confidence` (the second model is
    refitted). Empty arrays when nothing was completed."""
    got = _recovered(result)
    if got is None:
        return {k: np.zeros(0) for k in ESTIMATE_TERMS}
    sph, new, nearest, r_fit, spread, diagonal = got
    cfg = CompletionConfig(**result.report["config"])
    model = result.model
    r_second = _second_opinion(model, sph, cfg).predict(new.theta, new.phi)
    e_local = local_residual(model, sph, new.theta, new.phi)
    d = max(diagonal, 1e-300)
    terms = _estimate_terms(new.r, r_second, spread, nearest, e_local)
    return {k: t / d for k, t in terms.items()}


def _second_opinion(model: RadialRegressor, sph, cfg: CompletionConfig) -> RadialRegressor:
    """The independent model :func:`agreement_confidence` compares with."""
    if model.config.network == "sh":
        low = cfg.replace(network="sh", sh_max_degree=max(model.sh_.degree - 2, 1),
                          validation_fraction=0.0)
        return RadialRegressor(low).fit(sph.theta, sph.phi, sph.r)
    return RadialRegressor(cfg.replace(network="sh", layers=None)).fit(sph.theta, sph.phi,
                                                                        sph.r)


def missing_share(det: Detection) -> float:
    """Share of all directions (solid angle / 4 pi) that the detected regions cover."""
    return float(sum(r.solid_angle for r in det.regions) / (4.0 * math.pi))


def frame_angles(result: CompletionResult, points: np.ndarray):
    """Spherical coordinates of ``points`` (k, 3) in the frame the completion detected
    and fitted in (its centre, unit scale and pose rotation): the frame of
    ``result.detection`` and of the regions' angles."""
    return to_spherical(frame_points(result, points), centre=np.zeros(3))


def frame_points(result: CompletionResult, points: np.ndarray) -> np.ndarray:
    """``points`` (k, 3) in the completion's working frame: about its centre, at unit
    scale, turned by its pose rotation (the Cartesian side of :func:`frame_angles`)."""
    q = (np.asarray(points, dtype=np.float64) - np.asarray(result.report["centre"])) \
        / result.report["scale"]
    return q @ result.rotation.T


def _unit_frame(points: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """The working frame before the pose: the mean ``centre`` (3,), the RMS radius
    ``scale`` about it and the points ``q`` (n, 3) centred and divided by it, in float64
    (C order, so that the mean's rounding does not depend on the caller's layout)."""
    p64 = np.ascontiguousarray(points, dtype=np.float64)
    centre = p64.mean(axis=0)
    scale = float(np.sqrt(np.mean(np.sum((p64 - centre) ** 2, axis=1))))
    return centre, scale, (p64 - centre) / scale


def _auto_pose(q: np.ndarray, cfg: CompletionConfig) -> tuple[np.ndarray, dict]:
    """``pose="auto"`` (see :mod:`.pose`): rotation (3, 3) for the unit-frame points ``q``
    and what decided it."""
    # a seeded subsample is enough to find axes and holes, and keeps 1M-point clouds cheap
    if q.shape[0] > POSE_MAX_POINTS:
        rng = np.random.default_rng(cfg.seed)
        q = q[np.sort(rng.choice(q.shape[0], POSE_MAX_POINTS, replace=False))]
    # a quick spherical-harmonics fill, so the principal axes are those of the whole object
    # (the rim correction is left out: the pose must not depend on post-processing)
    quick = cfg.replace(network="sh", sh_max_degree=min(cfg.sh_max_degree, 8),
                        recenter_rounds=0, rim_correction=0.0)
    # fitted in the observed points' own principal frame, so that the fill (and so the
    # frame chosen) turns with the cloud: a rotated copy gets the same frame
    axes0, _ = pose_mod.principal_frame(q)
    fill = _one_pass(q @ axes0.T, np.zeros(3), quick, None, check_star=False,
                     with_confidence=False).new_q @ axes0
    axes, variances = pose_mod.principal_frame(np.concatenate([q, fill]))
    qa = q @ axes.T
    grid = make_grid(qa.shape[0], cfg.grid_theta, cfg.points_per_cell)

    def detect(frame: np.ndarray) -> np.ndarray:
        """Missing directions (principal frame) found with the points turned by ``frame``."""
        sph = to_spherical(qa @ frame.T, centre=np.zeros(3))
        det = detect_missing(sph.theta, sph.phi, grid, cfg.density_threshold / 100.0,
                             cfg.min_region_cells)
        return pose_mod.missing_directions(det)

    # polar cells are long slivers that a small polar hole only partly empties: look with
    # each principal axis on z in turn and keep what each look finds away from its poles
    dirs = pose_mod.probe_directions(detect)
    k, clear = pose_mod.choose_orientation(dirs)
    rot = pose_mod.orientations()[k] @ axes
    return rot, {"principal_variances": variances.tolist(), "fill_points": int(fill.shape[0]),
                 "missing_directions": int(dirs.shape[0]), "orientation": k,
                 "clearance_deg": float(clear[k]), "clearance_identity_deg": float(clear[0])}


def _versions() -> dict:
    import numpy
    import scipy
    import torch
    from .. import __version__
    return {"o3d_cpun": __version__, "numpy": numpy.__version__, "scipy": scipy.__version__,
            "torch": torch.__version__, "python": platform.python_version()}


def complete_points(points: Any, config: CompletionConfig | None = None,
                    normals: np.ndarray | None = None,
                    progress: Callable[[int, int, float], None] | None = None) -> CompletionResult:
    """Complete a cloud given as arrays.

    Parameters
    ----------
    points : (n, 3) float32 or float64
    config : CompletionConfig, optional
    normals : (n, 3) float, optional. When given, completed points get normals too.
    progress : callable(epoch, epochs, loss), optional, called during training.

    Returns
    -------
    CompletionResult
    """
    cfg = config if config is not None else CompletionConfig()
    t_start = time.perf_counter()
    seconds: dict[str, float] = {}
    chk = check_points(points, min_points=cfg.min_points, on_invalid=cfg.on_invalid)
    pts_in = chk.points
    if normals is not None:
        normals = np.asarray(normals)
        if normals.shape != np.asarray(points).shape:
            raise CompletionError(f"normals have shape {normals.shape}, points "
                                  f"{np.asarray(points).shape}")
        normals = normals[chk.source_index]
    n = pts_in.shape[0]

    # work in a centred, unit-scale frame so offsets of 1e6 or scales of 1e-6 do not matter
    centre, scale, q = _unit_frame(pts_in)
    seconds["prepare"] = time.perf_counter() - t_start

    # with pose="auto", detect and fit in a canonical frame: q_f = q @ rot.T
    rot, pose_info = np.eye(3), {}
    if cfg.pose == "auto":
        t = time.perf_counter()
        rot, pose_info = _auto_pose(q, cfg)
        seconds["pose"] = time.perf_counter() - t
    q_f = q @ rot.T if cfg.pose == "auto" else q

    # one pass about the mean; with recenter_rounds, again about the completed cloud's
    # centre, which the missing part no longer pulls toward the observed side
    c_q = np.zeros(3)
    passes = []
    for rnd in range(cfg.recenter_rounds + 1):
        ps = _one_pass(q_f, c_q, cfg, progress, check_star=(rnd == 0))
        passes.append(ps)
        if rnd == cfg.recenter_rounds or not ps.new_q.shape[0]:
            break
        if rnd == 0 and missing_share(ps.det) < cfg.recenter_min_missing / 100.0:
            ps.report_extra["recenter_skipped"] = True     # too little missing to pay
            break
        new_c = np.concatenate([q_f, ps.new_q]).mean(axis=0)
        moved = float(np.linalg.norm(new_c - c_q))
        ps.report_extra["centre_moved"] = moved * scale
        if moved < cfg.recenter_tolerance / 100.0:
            break
        c_q = new_c
    ps = passes[-1]
    for key in ("detect", "fit", "generate", "confidence"):
        seconds[key] = sum(p_.seconds.get(key, 0.0) for p_ in passes)
    sph, det, model, gen = ps.sph, ps.det, ps.model, ps.gen
    star, grid, fit_report = passes[0].star, ps.det.grid, ps.fit_report
    # back from the pose frame (rot is orthonormal: its inverse is its transpose)
    new_q, new_n, conf_new = ps.new_q @ rot, ps.new_n @ rot, ps.conf_new
    if fit_report:
        fit_report["train_mse"] = fit_report["train_mse"] * scale ** 2
    sph_centre = centre + (c_q @ rot) * scale
    regions = [dataclasses.replace(r, direction=r.direction @ rot) for r in det.regions]

    # back to the input frame; originals are the input rows themselves (bit-identical)
    t = time.perf_counter()
    out_dtype = pts_in.dtype if np.issubdtype(pts_in.dtype, np.floating) else np.float64
    new_pts = (new_q * scale + centre).astype(out_dtype)
    m = new_pts.shape[0]
    all_pts = np.concatenate([pts_in.astype(out_dtype, copy=False), new_pts], axis=0)
    mask = np.zeros(n + m, dtype=bool)
    mask[n:] = True
    conf = np.concatenate([np.ones(n), conf_new])
    out_normals = None
    if normals is not None:
        out_normals = np.concatenate([normals.astype(np.float64), new_n], axis=0)
    seconds["merge"] = time.perf_counter() - t
    seconds["total"] = time.perf_counter() - t_start

    max_angle = float(gen.nearest_observed.max()) if gen is not None and gen.theta.size else 0.0
    report = {
        "points_in": int(np.asarray(points).shape[0]),
        "points_valid": int(n),
        "points_dropped_invalid": int(chk.dropped.size),
        "dropped_rows": chk.dropped.tolist(),
        "points_at_centre": int(sph.at_centre.size),
        "at_centre_rows": chk.source_index[sph.at_centre].tolist(),
        "points_observed": int(len(sph)),
        "points_added": int(m),
        "points_out": int(n + m),
        "centre": sph_centre.tolist(),
        "mean": centre.tolist(),
        "recenter_rounds_run": len(passes) - 1,
        "missing_share": missing_share(passes[0].det),
        "recenter_skipped": passes[0].report_extra.get("recenter_skipped", False),
        "centre_shifts": [p_.report_extra.get("centre_moved") for p_ in passes[:-1]],
        "scale": scale,
        "non_star_share": star,
        "grid": list(grid.shape),
        "cells_missing": det.n_missing_cells,
        "cells_total": int(grid.n_theta * grid.n_phi),
        "regions": [r.to_dict() for r in regions],
        "pose": {"mode": cfg.pose, "rotation": rot.tolist(), **pose_info},
        "region_density": {str(k): v / scale ** 2 for k, v in (gen.density.items() if gen else [])},
        "max_extrapolation_deg": math.degrees(max_angle),
        "fit": fit_report,
        "seconds": seconds,
        "seed": cfg.seed,
        "config": cfg.to_dict(),
        "versions": _versions(),
    }
    res = CompletionResult(points=all_pts, completed_mask=mask, confidence=conf,
                           normals=out_normals, source_index=chk.source_index,
                           missing_regions=regions, model=model, report=report,
                           cloud=all_pts, detection=det)
    if cfg.strict:
        check_result(res, pts_in)
    return res


def check_result(res: CompletionResult, originals: np.ndarray) -> None:
    """Strict mode: the invariants every result must satisfy (raises CompletionError)."""
    n = originals.shape[0]
    problems = []
    if res.completed_mask.shape[0] != res.points.shape[0]:
        problems.append("mask length differs from the point count")
    if res.confidence.shape[0] != res.points.shape[0]:
        problems.append("confidence length differs from the point count")
    if not np.isfinite(res.points).all():
        problems.append("non-finite coordinates")
    if not (np.isfinite(res.confidence).all() and (res.confidence >= 0).all()
            and (res.confidence <= 1).all()):
        problems.append("confidence outside [0, 1]")
    if res.normals is not None and not np.isfinite(res.normals).all():
        problems.append("non-finite normals")
    if res.completed_mask[:n].any() or not res.completed_mask[n:].all():
        problems.append("the mask does not mark exactly the appended points")
    if res.points[:n].tobytes() != np.ascontiguousarray(originals).tobytes():
        problems.append("original points are not bit-identical")
    det = res.detection
    if det is not None and res.n_completed:
        s = frame_angles(res, res.completed_points)
        i, j = det.grid.cell_of(s.theta, s.phi)
        # float round trip can move a point across a cell edge: allow the 1-cell border
        from scipy import ndimage
        grown = ndimage.binary_dilation(np.pad(det.missing, ((0, 0), (1, 1)), mode="wrap"),
                                        structure=np.ones((3, 3)))[:, 1:-1]
        if not grown[i, j].all() or s.at_centre.size:
            problems.append("completed points outside the detected regions")
    if problems:
        raise CompletionError("strict check failed: " + "; ".join(problems))


@dataclass
class _Pass:
    sph: Any
    det: Detection
    star: float
    model: RadialRegressor | None
    gen: Any
    new_q: np.ndarray
    new_n: np.ndarray
    conf_new: np.ndarray
    fit_report: dict
    seconds: dict
    report_extra: dict = field(default_factory=dict)


def _one_pass(q: np.ndarray, c_q: np.ndarray, cfg: CompletionConfig, progress,
              check_star: bool, with_confidence: bool = True) -> _Pass:
    """Detect, fit and generate about the centre ``c_q`` (unit frame); new points in the
    unit frame (relative to its origin)."""
    seconds: dict[str, float] = {}
    sph = to_spherical(q, centre=c_q)
    if len(sph) < cfg.min_points:
        from ..errors import TooFewPointsError
        raise TooFewPointsError(f"{len(sph)} point(s) with a direction from the centre, fewer"
                                f" than min_points={cfg.min_points}")
    t = time.perf_counter()
    star = non_star_share(sph.theta, sph.phi, sph.r)
    if check_star and star * 100.0 > cfg.star_tolerance:
        msg = (f"{100 * star:.1f} % of occupied directions see more than one surface from the "
               f"centre (star_tolerance={cfg.star_tolerance} %): the cloud is not star-shaped, "
               "completion along those directions is unreliable")
        if cfg.on_not_star == "raise":
            raise NotStarShapedError(msg)
        warnings.warn(msg, NotStarShapedWarning, stacklevel=3)
    grid = make_grid(len(sph), cfg.grid_theta, cfg.points_per_cell)
    det = detect_missing(sph.theta, sph.phi, grid, cfg.density_threshold / 100.0,
                         cfg.min_region_cells)
    seconds["detect"] = time.perf_counter() - t
    rng = np.random.default_rng(cfg.seed)
    model, gen = None, None
    new_q, new_n, conf_new = np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
    fit_report: dict[str, Any] = {}
    if det.regions:
        t = time.perf_counter()
        selection = None
        if cfg.network == "auto":
            model, selection = select_network(sph.theta, sph.phi, sph.r, det, cfg, progress)
        else:
            frames = None
            if (cfg.restart_frames == "clear" and cfg.engine == "fast" and cfg.restarts > 1
                    and cfg.network not in ("sh", "spline")):
                frames = clear_frames(cfg.restarts, pose_mod.missing_directions(det))
            support = (pose_mod.missing_cell_samples(det) if cfg.network == "spline"
                       else None)
            model = RadialRegressor(cfg).fit(sph.theta, sph.phi, sph.r, progress=progress,
                                             frames=frames, support=support)
        seconds["fit"] = time.perf_counter() - t
        t = time.perf_counter()
        # the surface the completed points are put on: the model plus the rim correction
        # (its residual spline fitted once); fill_surface="completed" also counts them on
        # it and gives them its normals
        surface = (CompletedSurface(model, sph, pose_mod.missing_cell_samples(det))
                   if cfg.rim_correction > 0 else None)
        fill = surface if cfg.fill_surface == "completed" else None
        gen = generate_directions(model.predict, det, sph.theta, sph.phi, rng,
                                  density_scale=cfg.density_scale, max_points=cfg.max_new_points,
                                  fill_predict=fill)
        capped = implausible = 0
        rim_report: dict[str, Any] | None = None
        estimate_report: dict[str, Any] | None = None
        if gen.theta.size:
            r_new, spread = model.predict_with_spread(gen.theta, gen.phi)
            capped, implausible = model.n_capped_, model.n_implausible_
            _, _, new_n = surface_frame(model.predict if fill is None else fill,
                                        gen.theta, gen.phi)
            second_model = with_confidence and cfg.confidence in ("agreement", "estimate")
            nb_resid = nb_angle = None
            if cfg.rim_correction > 0 or second_model:
                nb_resid, nb_angle = rim_neighbours(model, sph, gen.theta, gen.phi)
            r_fit = r_new
            if surface is not None:
                rim_used, rim_failed = surface.used, surface.failed
                corr = surface.correction(gen.theta, gen.phi, neighbours=(nb_resid, nb_angle))
                r_new = corrected_radius(r_fit, corr, spread, surface.cap)
                rim_report = {"mean_abs": float(np.mean(np.abs(r_new - r_fit))
                                                / max(model.r_scale_, 1e-300)),
                              "max_abs": float(np.max(np.abs(r_new - r_fit))
                                               / max(model.r_scale_, 1e-300)),
                              "model": rim_used, "spline_error": rim_failed,
                              "units": "relative to the median observed radius"}
            new_q = c_q + unit_directions(gen.theta, gen.phi) * r_new[:, None]
            if not with_confidence:
                conf_new = np.zeros(r_new.shape[0])
            else:
                t2 = time.perf_counter()
                # the working frame's box: the principal axes with pose="auto" (the same
                # for a rotated copy), the input's axes with pose="none"
                diagonal = float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))
                conf_new, estimate_report = _completed_confidence(
                    cfg.confidence, model, sph, gen.theta, gen.phi, gen.nearest_observed,
                    r_fit, r_new, spread, (nb_resid, nb_angle), diagonal, cfg)
                if second_model:        # "extrapolation" costs no more than generating
                    seconds["confidence"] = time.perf_counter() - t2
        seconds["generate"] = time.perf_counter() - t - seconds.get("confidence", 0.0)
        fit_report = {
            "network": cfg.network, "engine": cfg.engine, "layers": list(cfg.hidden_layers),
            "epochs_run": model.epochs_run_, "fit_points": model.n_fit_,
            "train_mse": model.train_mse_,
            "final_loss": float(model.loss_curve_[-1]),
            "loss_units": "CMSE (eq. 6) or MSE (eq. 7) of r / median(r), the network's units",
            "restart_scores": [float(v) if math.isfinite(v) else None
                               for v in model.restart_scores_],
            "best_restart": model.best_restart_, "retries": model.retries_,
            "validation": model.validation_kind_,
            "capped_predictions": int(capped), "implausible_predictions": int(implausible),
            "training_seconds": model.training_seconds_,
        }
        fit_report["network"] = model.config.network
        if model.config.network == "sh":
            fit_report["sh_degree"] = model.sh_.degree
        if model.config.network == "spline":
            fit_report["spline_support"] = model.spline_.n_support
            fit_report["spline_band_deg"] = model.spline_.band_deg
        if selection is not None:
            fit_report["selection"] = selection
        if rim_report is not None:
            fit_report["rim_correction"] = rim_report
        if estimate_report is not None:
            fit_report["error_estimate"] = estimate_report
    return _Pass(sph=sph, det=det, star=star, model=model, gen=gen, new_q=new_q, new_n=new_n,
                 conf_new=conf_new, fit_report=fit_report, seconds=seconds)
