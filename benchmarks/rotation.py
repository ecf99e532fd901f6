"""Rotation robustness (pose normalisation): the bottle with a removed box, under random
rotations, completed with ``pose="none"`` (the paper's) and ``pose="auto"``.

The same incomplete 50,000-point cloud (benchmarks/common.py) is turned by each of
``--rotations`` random rotations (seeded, uniform on SO(3)); the truth turns with it and
the diagonal is the unrotated one. Prints mean, spread (standard deviation) and range of
the accuracy (mean distance of the completed points to the removed surface, % of the
diagonal) per mode, the unrotated case for both, and the ratio of the spreads (after one
line per rotation and mode). Prints "skipped" without ../shared/data/scans.

    python -m benchmarks.rotation [--box 0] [--rotations 20] [--epochs N] [--json out.json]
        [--baseline-seeds 5]     # with --rotations 0: only the seed spread, unrotated
        [--set network=spline]   # CompletionConfig overrides (not pose or seed)
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.evaluation.metrics import completion_metrics, detection_metrics
from o3d_cpun.core.geometry.spherical import random_rotation

from benchmarks.common import FILES, SCANS, incomplete_scan, parse_set


def run_one(case: dict, R: np.ndarray, pose: str, seed: int, **kw) -> dict:
    """Complete ``case`` (:func:`~benchmarks.common.incomplete_scan`'s dict) turned by the
    rotation ``R`` (3, 3) with ``pose`` and ``seed`` (``kw``: other CompletionConfig
    fields); its accuracy, coverage, F-score, detection, points added and seconds."""
    obs, truth = case["observed"] @ R.T, case["truth"] @ R.T
    t = time.perf_counter()
    res = o3d_cpun.complete(obs, pose=pose, seed=seed, **kw)
    secs = time.perf_counter() - t
    m = completion_metrics(res.completed_points, truth, case["diag"])
    d = detection_metrics(res, obs, case["removed"] @ R.T)
    return {"accuracy_rel": m["accuracy_rel"], "coverage_2pct": m["coverage_2pct"],
            "fscore": m["fscore"], "found": d["found"], "false_flag": d["false_flag"],
            "points_added": res.n_completed, "seconds": secs,
            "clearance_deg": res.report["pose"].get("clearance_deg")}


def main(argv: list[str] | None = None) -> dict | None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.rotation",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--object", default="bottle", choices=list(FILES))
    ap.add_argument("--box", type=int, default=0)
    ap.add_argument("--rotations", type=int, default=20, help="random rotations beside none")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=None)
    ap.add_argument("--points", type=int, default=50000, help="points sampled of the scan")
    ap.add_argument("--baseline-seeds", type=int, default=0,
                    help="also complete the unrotated cloud with seeds 0..N-1 in both modes "
                         "(the seed-to-seed spread of one orientation)")
    ap.add_argument("--json", default=None, help="write the runs and summary here")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides for every completion")
    args = ap.parse_args(argv)
    kw = {"epochs": args.epochs} if args.epochs else {}
    kw.update(parse_set(args.set))
    if "pose" in kw or "seed" in kw:
        ap.error("--set may not change pose (both are run) or seed (use --seed)")
    if args.rotations < 1 and not args.baseline_seeds:
        ap.error("--rotations 0 needs --baseline-seeds (nothing to compare otherwise)")
    if not SCANS.exists():
        print(f"skipped: {SCANS} is absent (the shared scans beside the project)")
        return None
    case = incomplete_scan(args.object, box=args.box, n=args.points, seed=args.seed)
    rng = np.random.default_rng(12345)
    rotations = [np.eye(3)] + [random_rotation(rng) for _ in range(args.rotations)]
    out = {"object": args.object, "box": args.box, "removed_fraction": case["fraction"],
           "overrides": kw, "runs": {"none": [], "auto": []}}
    for k, R in enumerate(rotations):
        for pose in ("none", "auto"):
            row = run_one(case, R, pose, args.seed, **kw)
            out["runs"][pose].append(row)
            print(f"rotation {k:2d} {'(unrotated)' if k == 0 else '':11s} pose={pose:4s} "
                  f"accuracy {100 * row['accuracy_rel']:6.2f} %  coverage "
                  f"{100 * row['coverage_2pct']:5.1f} %  found {100 * row['found']:5.1f} %  "
                  f"{row['seconds']:5.1f} s", flush=True)
    if args.baseline_seeds:
        out["baseline"] = {}
        for pose in ("none", "auto"):
            accs = []
            for seed in range(args.baseline_seeds):
                row = run_one(case, np.eye(3), pose, seed, **kw)
                accs.append(100 * row["accuracy_rel"])
                print(f"unrotated pose={pose:4s} seed {seed}: accuracy {accs[-1]:.2f} %",
                      flush=True)
            out["baseline"][pose] = {"accuracy": accs, "mean": float(np.mean(accs)),
                                     "std": float(np.std(accs))}
            print(f"unrotated pose={pose}: mean {np.mean(accs):.2f} %, std {np.std(accs):.2f}"
                  f" over {len(accs)} seeds", flush=True)
        if args.rotations == 0:
            if args.json:
                write_text(args.json, json.dumps(out, indent=1))
            return out
    summary = {}
    for pose, rows in out["runs"].items():
        acc = np.array([r["accuracy_rel"] for r in rows[1:]]) * 100
        summary[pose] = {"unrotated": 100 * rows[0]["accuracy_rel"], "mean": float(acc.mean()),
                         "std": float(acc.std()), "min": float(acc.min()),
                         "max": float(acc.max()),
                         "mean_seconds": float(np.mean([r["seconds"] for r in rows]))}
    summary["spread_ratio"] = summary["none"]["std"] / max(summary["auto"]["std"], 1e-12)
    out["summary"] = summary
    print("\n| pose | unrotated | mean over rotations | spread (std) | min | max | seconds |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for pose in ("none", "auto"):
        s = summary[pose]
        print(f"| {pose} | {s['unrotated']:.2f} | {s['mean']:.2f} | {s['std']:.2f} | "
              f"{s['min']:.2f} | {s['max']:.2f} | {s['mean_seconds']:.1f} |")
    print(f"spread falls {summary['spread_ratio']:.1f}x (target 5x); auto's mean "
          f"{summary['auto']['mean']:.2f} % vs the unrotated paper case "
          f"{summary['none']['unrotated']:.2f} %")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
