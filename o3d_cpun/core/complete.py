"""Completion on arrays, stage by stage: frame, detect, fit, generate, confidence, merge
(paper sections 2.3-2.5 and 3.2)."""

from __future__ import annotations

import dataclasses
import functools
import math
import platform
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from ..config import CompletionConfig
from ..presets import resolve_config
from ..errors import (CompletionError, CompletionWarning, NotStarShapedError,
                      NotStarShapedWarning, SeparatePiecesError, TooFewPointsError)
from .confidence import completed_confidence
from .geometry.grid import Detection
from .detect import detect_holes, keep_regions, missing_share, restrict_regions
from .fit import fit_model, fit_report
from .frame import Frame, auto_pose, unit_frame
from .generate import OPEN_SIDE_LIMIT, SHARE_LIMIT, GeneratedPoints, generate_points
from .surfaces import choose_surfaces
from .merge import check_result, merge
from .progress import announce, as_progress
from .models.regressor import RadialRegressor
from .result import CompletionReport, CompletionResult
from .geometry.spherical import to_spherical
from .centres import complete_rims
from .pieces import complete_pieces
from .geometry.strays import stray_points
from .geometry.star import non_star_share, piece_labels, separate_pieces
from .validate import Region, check_points, check_region, region_of_rows
from .geometry.view import (UnseenCells, camera_centre, check_camera, view_frame,
                            view_report)

__all__ = ["complete_points"]

Progress = Callable[[int, int, float], None]


@dataclass
class _Pass:
    """One completion about one centre (the working frame, unit scale)."""

    sph: Any
    det: Detection
    star: float
    model: RadialRegressor | None = None
    new: GeneratedPoints | None = None
    new_q: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    new_n: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    conf_new: np.ndarray = field(default_factory=lambda: np.zeros(0))
    err_new: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fit_report: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)


def _check_star(sph, cfg: CompletionConfig) -> tuple[float, str | None]:
    """The share of occupied directions that see more than one surface, and the warning
    above ``star_tolerance`` (raised instead with ``on_not_star="raise"``)."""
    star = non_star_share(sph.theta, sph.phi, sph.r)
    if star * 100.0 > cfg.star_tolerance:
        msg = (f"{100 * star:.1f} % of occupied directions see more than one surface from the "
               f"centre (star_tolerance={cfg.star_tolerance} %): the cloud is not star-shaped, "
               "completion along those directions is unreliable")
        if cfg.on_not_star == "raise":
            raise NotStarShapedError(msg)
        return star, msg
    return star, None


#: A box region's directions count where it lies within this multiple of the largest
#: observed radius (the plausible radius of what is generated).
BOX_REACH = 1.5


def _restrict(det: Detection, sph, region: Region | None, frame_of) -> tuple[Detection,
                                                                               dict | None]:
    """The detection with only the holes ``region`` touches (``frame_of`` turns input
    points into this pass's spherical coordinates, for the box's directions)."""
    if region is None:
        return det, None
    extra = None
    if region.box is not None:
        # the box's directions, from a 5 x 5 x 5 lattice through it (its corners, faces and
        # middle), where it lies no farther out than the surface could: a box far from
        # every point touches no hole by being in its direction
        lo, hi = region.box
        f = np.linspace(0.0, 1.0, 5)
        lattice = lo + (hi - lo) * np.stack(np.meshgrid(f, f, f, indexing="ij"),
                                            axis=-1).reshape(-1, 3)
        d = frame_of(lattice)
        near = d.r <= BOX_REACH * float(sph.r.max())
        extra = np.stack([d.theta[near], d.phi[near]], axis=1)
    out, kept = restrict_regions(det, sph.theta, sph.phi, region.selected[sph.index], extra)
    return out, {"kind": region.kind, "selected_points": int(region.selected.sum()),
                 "regions_found": len(det.regions), "regions_kept": kept}


def _complete_about(q: np.ndarray, c_q: np.ndarray, cfg: CompletionConfig,
                    progress: Progress | None, check_star: bool,
                    with_confidence: bool = True, rim: bool = True,
                    region: Region | None = None, frame_of=None,
                    camera: np.ndarray | None = None,
                    detect: Callable | None = None) -> _Pass:
    """Detect, fit, generate (and score) about the centre ``c_q`` of the unit-frame
    points ``q``; the new points in the unit frame (relative to its origin).
    ``frame_of(points, centre)``: input points -> spherical coordinates about a unit-frame
    centre (needed only for a box ``region``). ``camera`` (3,): the camera centre of a
    one-view cloud in this frame; the cells it could not see are missing. ``detect``:
    ``sph -> Detection`` in place of the density rule (a local centre's rim)."""
    seconds: dict[str, float] = {}
    sph = to_spherical(q, centre=c_q)
    if len(sph) < cfg.min_points:
        raise TooFewPointsError(f"{len(sph)} point(s) with a direction from the centre, fewer"
                                f" than min_points={cfg.min_points}")
    t = time.perf_counter()
    star, star_msg = (_check_star(sph, cfg) if check_star
                      else (non_star_share(sph.theta, sph.phi, sph.r), None))
    announce(progress, "detect")
    unseen = None if camera is None else UnseenCells(sph.theta, sph.phi, c_q, camera)
    found = detect_holes(sph, cfg, unseen) if detect is None else detect(sph)
    det, region_info = _restrict(found, sph, region,
                                 lambda p: frame_of(p, c_q))
    seconds["detect"] = time.perf_counter() - t
    ps = _Pass(sph=sph, det=det, star=star, seconds=seconds)
    ps.extra["region"] = region_info
    if unseen is not None:
        ps.extra["unseen_share"] = unseen.share
    if star_msg:
        ps.warnings.append((star_msg, NotStarShapedWarning))
    if not det.regions:
        return ps
    rng = np.random.default_rng(cfg.seed)
    t = time.perf_counter()
    announce(progress, "fit")
    model, selection = fit_model(sph, det, cfg, progress)
    seconds["fit"] = time.perf_counter() - t
    surfaces = None
    # not on a camera's unseen side: there the selection lost on the development views;
    # where the holes keep the radial surface its band error is still measured (the
    # confidence's calibration)
    select = camera is None and cfg.hole_surfaces == "select"
    if rim and (select or with_confidence):
        t = time.perf_counter()
        surfaces = choose_surfaces(model, sph, det, cfg, np.random.default_rng(cfg.seed + 1),
                                   local=select)
        seconds["surfaces"] = time.perf_counter() - t
        ps.extra["holes"] = surfaces
    t = time.perf_counter()
    announce(progress, "generate")
    # the pose's rough fill (rim=False) fills every region: it only orients the cloud
    new = generate_points(model, sph, det, cfg, rng, c_q, rim=rim, surfaces=surfaces,
                          open_side=camera is None and rim)
    if new.directions.open_side:
        sides = new.directions.open_side
        ps.extra["left_open"] = list(sides)
        ps.warnings.append((
            f"{len(sides)} region(s) left open (regions {', '.join(map(str, sides))}): each "
            f"asked for more than {OPEN_SIDE_LIMIT:g} times the {len(sph)} observed points, "
            "so it is the unseen side of an open surface (a range map, one side of an "
            "object), not a hole; viewpoint= (the camera) completes a single view's "
            "unseen side", CompletionWarning))
    if new.directions.left_open:
        ps.extra["left_open"] = ps.extra.get("left_open", []) + list(new.directions.left_open)
        ps.warnings.append((
            f"{len(new.directions.left_open)} hole(s) left open (regions "
            f"{', '.join(map(str, new.directions.left_open))}): their surface asked for over "
            f"{SHARE_LIMIT:g} times the points their rim's density gives over them, so no "
            "surface predicts them (the shape is no radial function there)",
            CompletionWarning))
    below = set(new.directions.below_scale)
    if below:
        # density dips finer than a grid cell are no holes: not reported as regions
        det = keep_regions(det, [r.label for r in det.regions if r.label not in below])
        ps.det = det
        ps.extra["regions_below_scale"] = len(below)
    if new.directions.limited:
        msg = (f"the holes asked for {new.directions.expected:.0f} new points for "
               f"{len(sph)} observed ones, out of all proportion to their "
               f"{100 * missing_share(det):.1f} % of the directions: the surface is no "
               "radial function about the centre (not star-shaped?) or the fit is poor "
               "(too few epochs?); fewer points were added, at a lower density")
        if cfg.on_not_star == "raise":
            raise NotStarShapedError(msg)
        ps.warnings.append((msg, CompletionWarning))
    if new.beyond_plausible:
        ps.warnings.append((
            f"{new.beyond_plausible} completed point(s) would lie beyond plausible_radius="
            f"{cfg.plausible_radius} times the largest observed radius and were not added: "
            "the fitted surface runs away there (a poor fit: too high a learning rate, too "
            "few epochs?) or the cloud is no radial function about its centre",
            CompletionWarning))
    estimate = None
    conf_new = np.zeros(new.points.shape[0])
    err_new = np.full(new.points.shape[0], np.inf)
    if new.points.shape[0] and with_confidence:
        t2 = time.perf_counter()
        announce(progress, "confidence")
        # the working frame's box: the principal axes with pose="auto" (the same for a
        # rotated copy), the input's axes with pose="none"
        diagonal = float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))
        conf_new, err_new, estimate = completed_confidence(sph, new, diagonal, surfaces)
        seconds["confidence"] = time.perf_counter() - t2
    seconds["generate"] = time.perf_counter() - t - seconds.get("confidence", 0.0)
    ps.model, ps.new, ps.new_q, ps.new_n = model, new, new.points, new.normals
    ps.conf_new, ps.err_new = conf_new, err_new
    ps.fit_report = fit_report(model, cfg, selection, new, estimate)
    return ps


def _quick_fill(q: np.ndarray, cfg: CompletionConfig) -> np.ndarray:
    """The pose's rough completion of ``q`` about its origin: no rim correction, no
    confidence."""
    return _complete_about(q, np.zeros(3), cfg, None, check_star=False,
                           with_confidence=False, rim=False).new_q


#: Stop re-centring when the centre moves less than this share of the cloud's RMS radius.
RECENTER_TOLERANCE = 0.005


def _passes(q_f: np.ndarray, cfg: CompletionConfig, progress: Progress | None,
            region: Region | None = None, frame_of=None,
            camera: np.ndarray | None = None) -> tuple[list[_Pass], np.ndarray]:
    """One pass about the mean; with ``recenter_rounds``, again about the completed
    cloud's centre, which the missing part no longer pulls toward the observed side.
    Returns the passes and the last centre (unit frame)."""
    c_q = np.zeros(3)
    passes = []
    for rnd in range(cfg.recenter_rounds + 1):
        ps = _complete_about(q_f, c_q, cfg, progress, check_star=(rnd == 0), region=region,
                             frame_of=frame_of, camera=camera)
        passes.append(ps)
        if rnd == cfg.recenter_rounds or not ps.new_q.shape[0]:
            break
        if rnd == 0 and missing_share(ps.det) < cfg.recenter_min_missing / 100.0:
            ps.extra["recenter_skipped"] = True     # too little missing to pay
            break
        new_c = np.concatenate([q_f, ps.new_q]).mean(axis=0)
        moved = float(np.linalg.norm(new_c - c_q))
        ps.extra["centre_moved"] = moved
        if moved < RECENTER_TOLERANCE:
            break
        c_q = new_c
    return passes, c_q


def _local_passes(q_f: np.ndarray, ps: _Pass, c_q: np.ndarray, cfg: CompletionConfig,
                  progress: Progress | None, region: Region | None
                  ) -> tuple[list[dict], list[_Pass]]:
    """The holes the global centre ``c_q`` cannot see, completed about local centres
    (:mod:`.centres`): one report entry per rim found and the local passes. With a
    ``region``, only the rims it selects a point of."""
    if not cfg.local_centres:
        return [], []
    selected = None if region is None else region.selected
    return complete_rims(q_f, c_q, ps.new_q, cfg, _complete_about, progress, selected)


def _with_local(ps: _Pass, local: list[_Pass]) -> tuple[np.ndarray, np.ndarray,
                                                        np.ndarray, np.ndarray]:
    """The global pass's new points, confidences, normals and estimated errors (unit
    frame), then the local passes'."""
    every = [ps] + [p_ for p_ in local if p_.new_q.shape[0]]
    return (np.concatenate([p_.new_q for p_ in every]),
            np.concatenate([p_.conf_new for p_ in every]),
            np.concatenate([p_.new_n for p_ in every]),
            np.concatenate([p_.err_new for p_ in every]))


def _centre_in_units(entry: dict, rot: np.ndarray, origin: np.ndarray, scale: float) -> dict:
    """A rim's report entry with its points in the input's axes and units."""
    out = dict(entry)
    for key in ("rim_centroid", "local_centre"):
        if key in out:
            out[key] = (np.asarray(out[key]) @ rot * scale + origin).tolist()
    out["rim_radius"] = out["rim_radius"] * scale
    return out


def _holes(ps: _Pass, det: Detection, scale: float) -> list[dict]:
    """``report["holes"]``: the surface of each reported region (``"open"`` where it was
    left open), its candidates' rim-band errors and its points' median estimated error,
    in input units."""
    regions = {r.label for r in det.regions}
    left = set(ps.extra.get("left_open", []))
    labels = ps.new.directions.region if ps.new is not None else np.zeros(0, dtype=int)
    out = []
    for h in ps.extra.get("holes") or []:
        if h.label in regions:
            d = h.to_dict(scale)
            if h.label in left:
                d["surface"] = "open"
            err = ps.err_new[labels == h.label]     # one estimate per generated point
            d["estimated_error"] = (_in_units(np.median(err), scale, 1)
                                    if err.size and np.isfinite(err).all() else None)
            out.append(d)
    return out


def _nothing_completed(ps: _Pass) -> str | None:
    """Why no point was added, in words (None when points were added)."""
    if ps.new_q.shape[0]:
        return None
    det = ps.det
    cells = det.grid.n_theta * det.grid.n_phi
    info = ps.extra.get("region")
    if info is not None and not det.regions:
        return (f"no missing region touches the given region ({info['regions_found']} "
                f"found elsewhere; {info['selected_points']} observed point(s) selected)")
    if not det.regions and ps.extra.get("regions_below_scale"):
        return (f"{ps.extra['regions_below_scale']} region(s) below the density threshold, "
                "each with less empty surface than one grid cell: no hole the grid resolves")
    if not det.regions:
        return (f"no missing region found: no grid cell of {cells} is below the density "
                "threshold (the cloud looks complete at this grid and threshold)")
    if ps.extra.get("left_open"):
        return (f"{len(det.regions)} missing region(s) found, left open (regions "
                f"{', '.join(map(str, ps.extra['left_open']))}): no surface predicts them "
                "within their share of points, or they are the unseen side of an open "
                "surface (the warnings say which)")
    if ps.new is not None and ps.new.beyond_plausible:
        return (f"{len(det.regions)} missing region(s) found, but all "
                f"{ps.new.beyond_plausible} completed point(s) would lie beyond the plausible "
                "radius (plausible_radius times the largest observed radius)")
    return (f"{len(det.regions)} missing region(s) found ({det.n_missing_cells} of {cells} "
            "cells), but the observed surface already covers them at the observed spacing")


def complete_points(points: Any, config: CompletionConfig | None = None,
                    normals: np.ndarray | None = None,
                    progress: Any = None, region: Any = None,
                    viewpoint: Any = None, *, preset: str | None = None,
                    **fields: Any) -> CompletionResult:
    """Complete a cloud given as arrays.

    Parameters
    ----------
    points : (n, 3) float32 or float64
    config : CompletionConfig, optional; ``fields`` (CompletionConfig field names as
        keywords: ``complete_points(p, epochs=500)``) are applied on top.
    preset : str, optional; start from a preset instead of the defaults
        (:data:`o3d_cpun.presets.PRESETS`); ``fields`` still win. Not together with
        ``config``.
    normals : (n, 3) float, optional. When given, completed points get normals too.
    progress : True for a tqdm bar over the stages; or a callable (epoch, epochs, loss)
        called during training, which is also told each stage as it starts when it has a
        ``stage(name)`` method (:mod:`.progress`).
    region : optional; complete only the holes that touch it: an axis-aligned box
        ``(min, max)`` (two 3-vectors in the input's units, or an Open3D
        AxisAlignedBoundingBox), a boolean mask over the input points, or their row
        indices (a hole is touched when a selected point lies on its rim, within two grid
        cells, or the box reaches into it). The whole cloud still informs the fit.
    viewpoint : optional; the cloud is one camera's view from here: the camera centre
        (3,) in the input's units, or a 4 x 4 Open3D camera extrinsic (world -> camera;
        the centre is ``-R^T t``). The centre of the spherical transform is then estimated
        behind the visible side (:func:`.view.estimate_centre`) and the directions the
        camera could not see are missing (:func:`.view.unseen_cells`).

    Returns
    -------
    CompletionResult
    """
    cfg = resolve_config(config, preset, **fields)
    progress, bar = as_progress(progress)
    try:
        return _complete(points, cfg, normals, progress, region, viewpoint)
    finally:
        if bar is not None:
            bar.close()


def _complete(points: Any, cfg: CompletionConfig, normals: np.ndarray | None,
              progress: Progress | None, region: Any,
              viewpoint: Any = None, split: bool = True,
              strays: bool = True) -> CompletionResult:
    """:func:`complete_points` with ``progress`` resolved; ``split=False`` completes
    the cloud as one piece (each piece of a split cloud is completed so);
    ``strays=False``: the points are known to hold no stray point."""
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
    reg = check_region(region, pts_in, int(np.asarray(points).shape[0]), chk.source_index)
    cam = None if viewpoint is None else camera_centre(viewpoint)
    stray = stray_points(pts_in, cfg.seed) if strays else None
    if stray is not None and stray.any():
        return _without_strays(chk, stray, cfg, normals, progress, reg, viewpoint,
                               int(np.asarray(points).shape[0]), t_start, split)

    # frame: centred, unit scale; with pose="auto" detect and fit in a canonical frame
    mean, scale, q = unit_frame(pts_in)
    pieces = separate_pieces(q, cfg.seed) if split else [n]
    if len(pieces) > 1:
        if cfg.on_not_star == "raise":
            raise SeparatePiecesError(
                f"the cloud is made of {len(pieces)} separate pieces (of {pieces} points in "
                "a subsample): no single radial function describes them (on_not_star="
                "'raise'; with 'warn' each piece is completed on its own; to choose the "
                "pieces yourself, split the cloud first, e.g. with Open3D's cluster_dbscan)")
        return complete_pieces(chk, piece_labels(q, cfg.seed), cfg, normals, progress, reg,
                               functools.partial(_complete, split=False),
                               int(np.asarray(points).shape[0]), t_start, mean, scale,
                               viewpoint=viewpoint)
    view, origin = None, mean
    if cam is not None:
        # one camera's view: the object's centre lies behind the visible side, not at its
        # mean; the working frame's origin moves there (:mod:`.view`)
        with np.errstate(over="ignore", invalid="ignore"):
            cam_unit = (cam - mean) / scale
        check_camera(cam_unit, q)
        view = view_frame(q, cam_unit, seed=cfg.seed)
        q = q - view.centre
        origin = mean + view.centre * scale
    seconds["prepare"] = time.perf_counter() - t_start
    rot, pose_info = np.eye(3), {}
    if cfg.pose == "auto":
        t = time.perf_counter()
        announce(progress, "pose")
        rot, pose_info = auto_pose(q, cfg, _quick_fill)
        seconds["pose"] = time.perf_counter() - t
    q_f = q @ rot.T if cfg.pose == "auto" else q

    def frame_of(p: np.ndarray, c: np.ndarray):
        """Input points -> spherical coordinates about the unit-frame centre ``c``."""
        return to_spherical(((np.asarray(p, dtype=np.float64) - origin) / scale) @ rot.T,
                            centre=c)

    cam_f = None if view is None else (view.camera - view.centre) @ rot.T
    passes, c_q = _passes(q_f, cfg, progress, reg, frame_of, camera=cam_f)
    ps = passes[-1]
    t = time.perf_counter()
    centres, local = ([], []) if cam_f is not None else _local_passes(q_f, ps, c_q, cfg,
                                                                       progress, reg)
    rims_s = time.perf_counter() - t
    new_q, conf_new, new_n, err_new = _with_local(ps, local)
    messages = [m_ for p_ in passes + local for m_ in p_.warnings]
    view_rep = None if view is None else view_report(
        view, cam, origin, mean, scale, passes[0].extra.get("unseen_share", 0.0), conf_new)
    if view_rep is not None and view_rep["low_confidence"]:
        # the flag is a warning like any other: the command line, the summary and the
        # review page say it
        messages.append((f"one camera's view, completed with low confidence: "
                         f"{view_rep['low_confidence_reason']}", CompletionWarning))
    for msg, kind in dict.fromkeys(messages):
        warnings.warn(msg, kind, stacklevel=3)
    for key in ("detect", "fit", "surfaces", "generate", "confidence"):
        seconds[key] = sum(p_.seconds.get(key, 0.0) for p_ in passes + local)
    # finding the rims and their local centres; the local passes' own stages are above
    seconds["rims"] = max(0.0, rims_s - sum(v for p_ in local for v in p_.seconds.values()))
    det, model, fit_rep = ps.det, ps.model, ps.fit_report
    if fit_rep:
        fit_rep["train_mse"] = _in_units(fit_rep["train_mse"], scale, 2)
    frame = Frame(centre=origin + (c_q @ rot) * scale, scale=scale, rotation=rot)
    regions = [dataclasses.replace(r, direction=r.direction @ rot) for r in det.regions]

    t = time.perf_counter()
    announce(progress, "merge")
    all_pts, mask, conf, out_normals = merge(pts_in, new_q, conf_new, frame, origin,
                                             normals, new_n)
    m = int(mask.sum())
    seconds["merge"] = time.perf_counter() - t
    seconds["total"] = time.perf_counter() - t_start

    gen = ps.new.directions if ps.new is not None else None
    max_angle = float(gen.nearest_observed.max()) if gen is not None and gen.theta.size else 0.0
    sph, grid = ps.sph, det.grid
    report = CompletionReport(
        points_in=int(np.asarray(points).shape[0]), points_valid=int(n),
        points_dropped_invalid=int(chk.dropped.size), dropped_rows=chk.dropped.tolist(),
        points_at_centre=int(sph.at_centre.size),
        at_centre_rows=chk.source_index[sph.at_centre].tolist(),
        points_observed=int(len(sph)), points_added=m, points_out=int(n + m),
        centre=frame.centre.tolist(), mean=mean.tolist(), scale=scale,
        recenter_rounds_run=len(passes) - 1, missing_share=missing_share(passes[0].det),
        recenter_skipped=passes[0].extra.get("recenter_skipped", False),
        centre_shifts=[p_.extra["centre_moved"] * scale if "centre_moved" in p_.extra
                       else None for p_ in passes[:-1]],
        non_star_share=passes[0].star, grid=list(grid.shape),
        cells_missing=det.n_missing_cells, cells_total=int(grid.n_theta * grid.n_phi),
        regions=[r.to_dict() for r in regions],
        pose={"mode": cfg.pose, "rotation": rot.tolist(), **pose_info},
        region_density={str(k): _in_units(v, scale, -2) for k, v in (gen.density.items()
                                                                     if gen else [])},
        max_extrapolation_deg=math.degrees(max_angle), fit=fit_rep,
        seconds=seconds, seed=cfg.seed, config=cfg.to_dict(), versions=_versions(),
        nothing_completed=_nothing_completed(ps) if not m else None,
        warnings=list(dict.fromkeys(m_ for m_, _ in messages)),
        region=ps.extra.get("region"),
        centres=[_centre_in_units(e, rot, origin, scale) for e in centres],
        view=view_rep, regions_below_scale=ps.extra.get("regions_below_scale", 0),
        regions_left_open=ps.extra.get("left_open", []),
        holes=_holes(ps, det, scale))
    res = CompletionResult(points=all_pts, completed_mask=mask, confidence=conf,
                           estimated_error=np.concatenate([np.zeros(n), err_new * scale]),
                           normals=out_normals, source_index=chk.source_index,
                           missing_regions=regions, model=model, report=report, frame=frame,
                           cloud=all_pts, detection=det)
    if cfg.strict:
        # the global detection holds only the global pass's points; a local centre's are
        # checked against its own detection in centres.complete_rims
        check_result(dataclasses.replace(res, detection=None) if local else res, pts_in)
    return res


def _without_strays(chk, stray: np.ndarray, cfg: CompletionConfig,
                    normals: np.ndarray | None, progress: Progress | None,
                    region: Region | None, viewpoint: Any, n_input: int, t_start: float,
                    split: bool) -> CompletionResult:
    """The completion of the valid points ``chk.points`` without the ``stray`` ones
    (:mod:`.geometry.strays`), which come back in the output as observed points, in
    their places; the report counts them (``stray_points``, ``stray_rows``)."""
    pts = chk.points
    n = pts.shape[0]
    rows = np.flatnonzero(~stray)
    sub = _complete(pts[rows], cfg, None if normals is None else normals[rows], progress,
                    region_of_rows(region, rows), viewpoint, split=split, strays=False)
    new = sub.points[rows.size:]
    all_pts = np.concatenate([pts.astype(sub.points.dtype, copy=False), new], axis=0)
    m = new.shape[0]
    mask = np.zeros(n + m, dtype=bool)
    mask[n:] = True
    conf = np.concatenate([np.ones(n), sub.confidence[rows.size:]])
    err = np.concatenate([np.zeros(n), sub.estimated_error[rows.size:]])
    out_normals = None
    if normals is not None:
        out_normals = np.concatenate([np.asarray(normals, dtype=sub.normals.dtype),
                                      sub.normals[rows.size:]], axis=0)
    stray_rows = chk.source_index[stray]
    msg = (f"{stray_rows.size} point(s) far from the rest of the cloud (rows "
           f"{_rows_text(stray_rows)}) are kept as observed points but left out of the "
           "centre, the fit and the detection")
    warnings.warn(msg, CompletionWarning, stacklevel=4)
    rep = sub.report
    pieces = rep.pieces
    if pieces is not None:
        pieces = [{**e, "first_row": int(chk.source_index[rows[e["first_row"]]])}
                  if "first_row" in e else e for e in pieces]
    seconds = {**rep.seconds, "total": time.perf_counter() - t_start}
    report = dataclasses.replace(
        rep, points_in=n_input, points_valid=int(n),
        points_dropped_invalid=int(chk.dropped.size), dropped_rows=chk.dropped.tolist(),
        at_centre_rows=[int(chk.source_index[rows[r]]) for r in rep.at_centre_rows],
        points_out=int(n + m), stray_points=int(stray_rows.size),
        stray_rows=stray_rows.tolist(), warnings=list(rep.warnings) + [msg],
        pieces=pieces, seconds=seconds)
    res = dataclasses.replace(sub, points=all_pts, completed_mask=mask, confidence=conf,
                              estimated_error=err, normals=out_normals,
                              source_index=chk.source_index, report=report, cloud=all_pts)
    if cfg.strict:
        check_result(dataclasses.replace(res, detection=None, pieces=()), pts)
    return res


def _rows_text(rows: np.ndarray, shown: int = 10) -> str:
    """The first ``shown`` of ``rows``, and how many more."""
    head = ", ".join(str(int(r)) for r in rows[:shown])
    return head + (f" and {rows.size - shown} more" if rows.size > shown else "")


def _in_units(value: float, scale: float, power: int) -> float | None:
    """``value * scale ** power`` (a unit-frame figure in the input's units); None where
    that is not a finite float (a cloud at 1e-200 has densities beyond float range)."""
    with np.errstate(over="ignore", under="ignore", invalid="ignore", divide="ignore"):
        v = float(np.float64(value) * np.float64(scale) ** power) if power > 0 else \
            float(np.float64(value) / np.float64(scale) ** -power)
    return v if math.isfinite(v) else None


def _versions() -> dict:
    """The versions a report names; torch's from its installed metadata (None where it is
    not installed: the default path does not need it), without importing it."""
    from importlib import metadata

    import numpy
    import scipy

    from .._version import version
    try:
        torch_version = metadata.version("torch")
    except metadata.PackageNotFoundError:
        torch_version = None
    return {"o3d_cpun": version(), "numpy": numpy.__version__, "scipy": scipy.__version__,
            "torch": torch_version, "python": platform.python_version()}
