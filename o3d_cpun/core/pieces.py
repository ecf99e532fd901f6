"""A cloud of separate pieces, completed piece by piece.

Several objects in one cloud (a mug beside a plate, the parts of a scan that never touch)
are no single radial function about one centre. Each piece (a connected component at the
observed spacing, :func:`.star.piece_labels`) goes through the whole pipeline on its own:
frame, pose, detection, fit, generation, confidence. The originals come back bit-identical
and in their order, then the completed points of the first piece, the second and so on.
Specks below :data:`.star.PIECES_MIN_SHARE` stay as observed points, uncompleted.
"""

from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from ..config import CompletionConfig
from ..errors import DegenerateCloudError, TooFewPointsError
from .frame import Frame
from .merge import check_result
from .result import CompletionReport, CompletionResult
from .validate import CheckedPoints, Region, region_of_rows

__all__ = ["complete_pieces"]

#: Report fields of a piece that its summary leaves out (the whole cloud's, or bulky).
_SUMMARY_DROPS = ("config", "versions", "seed", "dropped_rows", "points_dropped_invalid",
                  "points_in", "points_valid")


def complete_pieces(chk: CheckedPoints, labels: np.ndarray, cfg: CompletionConfig,
                    normals: np.ndarray | None, progress: Any, region: Region | None,
                    complete_one: Callable, n_input: int, t_start: float,
                    mean: np.ndarray, scale: float, **kwargs: Any) -> CompletionResult:
    """Complete each piece of the valid points ``chk.points`` (n, 3) on its own.

    ``labels`` (n,) int64: the piece of each point (:func:`.star.piece_labels`, -1 for
    specks); ``complete_one(points, cfg, normals, progress, region, **kwargs)`` completes
    one piece (the completion without the split into pieces); ``normals`` (n, 3) or None
    over the valid points; ``n_input`` the input's row count; ``mean`` and ``scale`` the
    whole cloud's unit frame. A piece with fewer than ``cfg.min_points`` points, or flat,
    is left uncompleted and its summary says why."""
    pts = chk.points
    n = pts.shape[0]
    subs: list[tuple[int, np.ndarray, CompletionResult | None, str | None]] = []
    for k in range(int(labels.max()) + 1):
        rows = np.flatnonzero(labels == k)
        try:
            sub = complete_one(pts[rows], cfg, None if normals is None else normals[rows],
                               progress, region_of_rows(region, rows), **kwargs)
            subs.append((k, rows, sub, None))
        except (TooFewPointsError, DegenerateCloudError) as exc:
            subs.append((k, rows, None, f"left uncompleted: {exc}"))
    done = [(k, rows, sub) for k, rows, sub, _ in subs if sub is not None]
    out_dtype = pts.dtype if np.issubdtype(pts.dtype, np.floating) else np.float64
    news = [sub.points[rows.size:] for _, rows, sub in done]
    all_pts = np.concatenate([pts.astype(out_dtype, copy=False)] +
                             [p.astype(out_dtype, copy=False) for p in news], axis=0)
    m = all_pts.shape[0] - n
    mask = np.zeros(n + m, dtype=bool)
    mask[n:] = True
    conf = np.concatenate([np.ones(n)] + [sub.confidence[rows.size:] for _, rows, sub in done])
    err = np.concatenate([np.zeros(n)] + [sub.estimated_error[rows.size:]
                                          for _, rows, sub in done])
    out_normals = None
    if normals is not None:
        out_normals = np.concatenate([normals.astype(np.float64)] +
                                     [sub.normals[rows.size:] for _, rows, sub in done])

    reports = [(k, rows, sub.report) for k, rows, sub in done]
    seconds: dict[str, float] = {}
    for _, _, rep in reports:
        for key, v in rep["seconds"].items():
            seconds[key] = seconds.get(key, 0.0) + v
    seconds["total"] = time.perf_counter() - t_start
    summaries = []
    for k, rows, sub, why in subs:
        entry: dict[str, Any] = {"piece": k, "points": int(rows.size),
                                 "first_row": int(chk.source_index[rows[0]])}
        if sub is None:
            entry.update(points_added=0, nothing_completed=why)
        else:
            entry.update({key: v for key, v in sub.report.to_dict().items()
                          if key not in _SUMMARY_DROPS})
        summaries.append(entry)
    specks = int((labels < 0).sum())
    warn = list(dict.fromkeys(w for _, _, rep in reports for w in rep["warnings"]))
    nothing = None
    if m == 0:
        nothing = "; ".join(f"piece {s['piece']}: {s.get('nothing_completed')}"
                            for s in summaries)
    report = CompletionReport(
        points_in=n_input, points_valid=int(n),
        points_dropped_invalid=int(chk.dropped.size), dropped_rows=chk.dropped.tolist(),
        points_at_centre=sum(rep["points_at_centre"] for _, _, rep in reports),
        at_centre_rows=sorted(int(chk.source_index[rows[r]]) for _, rows, rep in reports
                              for r in rep["at_centre_rows"]),
        points_observed=sum(rep["points_observed"] for _, _, rep in reports),
        points_added=int(m), points_out=int(n + m),
        centre=mean.tolist(), mean=mean.tolist(), scale=scale,
        recenter_rounds_run=max((rep["recenter_rounds_run"] for _, _, rep in reports),
                                default=0),
        missing_share=max((rep["missing_share"] for _, _, rep in reports), default=0.0),
        recenter_skipped=any(rep["recenter_skipped"] for _, _, rep in reports),
        centre_shifts=[],
        non_star_share=max((rep["non_star_share"] for _, _, rep in reports), default=0.0),
        grid=[], cells_missing=sum(rep["cells_missing"] for _, _, rep in reports),
        cells_total=sum(rep["cells_total"] for _, _, rep in reports),
        regions=[{**r, "piece": k} for k, _, rep in reports for r in rep["regions"]],
        pose={"mode": cfg.pose, "pieces": len(subs)},
        region_density={f"{k}:{lab}": v for k, _, rep in reports
                        for lab, v in rep["region_density"].items()},
        max_extrapolation_deg=max((rep["max_extrapolation_deg"] for _, _, rep in reports),
                                  default=0.0),
        fit={"pieces": [rep["fit"] for _, _, rep in reports]},
        seconds=seconds, seed=cfg.seed, config=cfg.to_dict(),
        versions=reports[0][2]["versions"] if reports else {},
        nothing_completed=nothing, warnings=warn,
        region=None if region is None else {"kind": region.kind, "pieces": [
            rep["region"] for _, _, rep in reports]},
        centres=[{**e, "piece": k} for k, _, rep in reports for e in rep["centres"]],
        holes=[{**h, "piece": k} for k, _, rep in reports for h in rep["holes"]],
        regions_left_open=[f"{k}:{lab}" for k, _, rep in reports
                           for lab in rep["regions_left_open"]],
        regions_below_scale=sum(rep["regions_below_scale"] for _, _, rep in reports),
        pieces=summaries + ([{"piece": -1, "points": specks, "points_added": 0,
                              "nothing_completed": "specks below the pieces' minimum share:"
                              " kept as observed points, uncompleted"}] if specks else []))
    frame = Frame(centre=np.asarray(mean, dtype=np.float64), scale=scale, rotation=np.eye(3))
    res = CompletionResult(points=all_pts, completed_mask=mask, confidence=conf,
                           estimated_error=err, normals=out_normals, source_index=chk.source_index,
                           missing_regions=[r for _, _, sub in done
                                            for r in sub.missing_regions],
                           model=None, report=report, frame=frame, cloud=all_pts,
                           detection=None, pieces=tuple(sub for _, _, sub in done))
    if cfg.strict:
        check_result(res, pts)
    return res
