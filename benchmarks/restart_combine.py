"""How should the restarts be combined? The raw model (before the rim correction) on the
removed truth of each real-scan box: the mean absolute radial error, in % of the
bounding-box diagonal, of the median of the restarts (``combine="median"``, the default),
of their mean, of the restart with the best held-out score (``combine="best"``), and of a
single restart on average (and each restart's own, restart 0 in the pose frame, with how
far the removed truth's directions lie from that restart's poles and phi = +-pi seam in
its own frame: the mean angle, capped as ``pose="auto"`` caps it, and the share within
10 degrees). One completion per case at default settings (plus ``--set``).

    python benchmarks/restart_combine.py [--objects bottle bunny] [--seed 0]
        [--set restarts=8] [--json out/restart_combine.json]
"""

from __future__ import annotations

import argparse
import json
import platform

import numpy as np

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.pipeline import frame_points
from o3d_cpun.core.pose import SAFE_DEG, seam_clearance
from o3d_cpun.core.spherical import to_spherical

try:
    from benchmarks.protocol import parse_set
    from benchmarks.scans import BOXES, incomplete_scan
except ImportError:  # run as a script from benchmarks/
    from protocol import parse_set
    from scans import BOXES, incomplete_scan

COMBINATIONS = ("median", "mean", "best", "single")


def combinations(res, truth: np.ndarray, diag: float) -> dict[str, float]:
    """Mean |r_pred - r_true| / diag of each way of combining ``res.model``'s restarts on
    the directions of ``truth`` (the completion's frame); "single": a restart alone,
    averaged over the restarts. All four over the restarts ``combine="median"`` uses (those
    within ``COMBINE_FACTOR`` of the best held-out score; "selected" of "restarts"); a
    non-finite prediction makes the error non-finite, shown as it is."""
    q = frame_points(res, truth)
    s = to_spherical(q, centre=np.zeros(3))
    sel = res.model.selected_restarts_()      # what combine="median" takes the median of
    all_r = res.model.predict_restarts(s.theta, s.phi)[sel]
    scale = res.report["scale"] / diag

    def err(r_pred: np.ndarray) -> float:      # non-finite (a restart that overflows) kept
        return float(np.abs(r_pred - s.r).mean() * scale)

    best = int(np.flatnonzero(sel == res.model.best_restart_)[0])
    frames = res.model.frames_
    u = q / np.linalg.norm(q, axis=1, keepdims=True)
    clear = [np.degrees(seam_clearance(u if frames is None else u @ frames[k].T))
             for k in sel]
    return {"median": err(np.median(all_r, axis=0)), "mean": err(all_r.mean(axis=0)),
            "best": err(all_r[best]), "single": float(np.mean([err(r) for r in all_r])),
            "per_restart": [err(r) for r in all_r],         # the selected ones, in order
            # the truth's clearance from each selected restart's poles and seam [deg]
            "clearance": [float(np.minimum(c, SAFE_DEG).mean()) for c in clear],
            "near_seam": [float((c < 10.0).mean()) for c in clear],
            "selected": int(sel.size), "restarts": int(res.model.restart_scores_.size)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=list(BOXES), choices=list(BOXES))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    kw = parse_set(args.set)
    if "seed" in kw or kw.get("combine", "median") != "median":
        ap.error("--set may not change seed (use --seed) or combine (this compares them)")
    rows = []
    for obj in args.objects:
        for box in range(len(BOXES[obj])):
            try:
                case = incomplete_scan(obj, box=box, seed=args.seed)
            except FileNotFoundError as e:
                print(f"{obj}: skipped ({e})")
                break
            res = o3d_cpun.complete(case["observed"], seed=args.seed, **kw)
            row = {"object": obj, "box": box,
                   **combinations(res, case["truth"], case["diag"])}
            rows.append(row)
            print(f"{obj} box {box} ({row['selected']} of {row['restarts']} restarts "
                  "selected): " + ", ".join(f"{k} {100 * row[k]:.2f}" for k in COMBINATIONS)
                  + "; per selected restart (error, clearance deg, share within 10 deg) "
                  + "  ".join(f"{100 * e:.2f} {c:.0f} {100 * n:.0f}%" for e, c, n in
                              zip(row["per_restart"], row["clearance"], row["near_seam"])),
                  flush=True)
    if not rows:
        return
    print("\n| case | " + " | ".join(COMBINATIONS) + " |\n| --- |" + " --- |" * 4)
    for r in rows:
        print(f"| {r['object']} {r['box']} | "
              + " | ".join(f"{100 * r[k]:.2f}" for k in COMBINATIONS) + " |")
    means = {k: float(np.mean([r[k] for r in rows])) for k in COMBINATIONS}
    print("| mean | " + " | ".join(f"{100 * means[k]:.2f}" for k in COMBINATIONS) + " |")
    if args.json:
        out = {"machine": platform.processor() or platform.machine(),
               "settings": {k: str(v) for k, v in kw.items()}, "seed": args.seed,
               "cases": rows, "mean": means}
        write_text(args.json, json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
