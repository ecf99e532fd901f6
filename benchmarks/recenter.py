"""The unbiased centre: completion error with and without re-centring.

Cases: the Table-1 cone and cylinder with the 55 % largest-phi part removed (the azimuth
split's extrapolation set) and the bottle with its largest removed box (box 3 of
benchmarks/scans.py). Error = mean distance from the completed points to the removed truth
and coverage, relative to the bounding-box diagonal.

    python benchmarks/recenter.py [--rounds 2] [--seeds 0 1]
"""

from __future__ import annotations

import argparse

import numpy as np

import o3d_cpun
from o3d_cpun.core import shapes
from o3d_cpun.core.metrics import completion_metrics

try:
    from benchmarks.scans import incomplete_scan
except ImportError:
    from scans import incomplete_scan


def azimuth_case(shape: str, seed: int):
    pts, _ = shapes.sample_shape(shape, 30000, seed)
    d = pts - pts.mean(0)
    phi = np.arctan2(d[:, 1], d[:, 0])
    order = np.argsort(phi, kind="stable")
    k = int(round(0.45 * pts.shape[0]))
    diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    return {"observed": pts[order[:k]], "truth": pts[order[k:]], "diag": diag}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    args = ap.parse_args()
    print("| case | seed | rounds | centre shift / diag | accuracy [% diag] | coverage 2 % |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name in ("cone", "cylinder", "bottle"):
        for seed in args.seeds:
            if name == "bottle":
                try:
                    case = incomplete_scan("bottle", box=3, seed=seed)
                except FileNotFoundError as e:
                    print(f"bottle skipped: {e}")
                    break
            else:
                case = azimuth_case(name, seed)
            for rounds in (0, args.rounds):
                res = o3d_cpun.complete(case["observed"], seed=seed, recenter_rounds=rounds)
                m = completion_metrics(res.completed_points, case["truth"], case["diag"])
                shift = np.linalg.norm(np.subtract(res.report["centre"], res.report["mean"]))
                print(f"| {name} | {seed} | {res.report['recenter_rounds_run']} | "
                      f"{shift / case['diag']:.3f} | {100 * m['accuracy_rel']:.2f} | "
                      f"{100 * m['coverage_2pct']:.1f} % |", flush=True)


if __name__ == "__main__":
    main()
