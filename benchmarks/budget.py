"""The fitting budget: restarts and fitting points against accuracy and time.

For each (restarts, max_fit_points) pair: the bottle's boxes of benchmarks/scans.py
completed end to end (accuracy in % of the diagonal, seconds), and the CPUN fit of the
Table-1 cone (azimuth split; interpolation and extrapolation MSE, seconds). One process,
the pairs in turn, so the seconds compare.

    python benchmarks/budget.py [--pairs 4:1200 3:1200 4:900 3:900] [--boxes 0 1 2 3]
        [--json out/budget.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import o3d_cpun
from o3d_cpun import CompletionConfig, RadialRegressor
from o3d_cpun.atomic import write_text
from o3d_cpun.core.metrics import completion_metrics

try:
    from benchmarks.protocol import losses, split_case
    from benchmarks.scans import incomplete_scan
except ImportError:
    from protocol import losses, split_case
    from scans import incomplete_scan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", nargs="+", default=["4:1200", "3:1200", "4:900", "3:900"])
    ap.add_argument("--boxes", nargs="+", type=int, default=[0, 1, 2, 3])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    cases = {b: incomplete_scan("bottle", box=b) for b in args.boxes}
    train, extrap = split_case("cone", 0)
    out = {}
    for pair in args.pairs:
        R, n = (int(v) for v in pair.split(":"))
        row = {"bottle": {}}
        for b, case in cases.items():
            t = time.perf_counter()
            res = o3d_cpun.complete(case["observed"], restarts=R, max_fit_points=n)
            secs = time.perf_counter() - t
            m = completion_metrics(res.completed_points, case["truth"], case["diag"])
            row["bottle"][b] = {"accuracy_rel": m["accuracy_rel"], "fscore": m["fscore"],
                                "seconds": secs}
        t = time.perf_counter()
        model = RadialRegressor(CompletionConfig(restarts=R, max_fit_points=n)).fit(
            train["theta"], train["phi"], train["r"])
        row["cone"] = {"seconds": time.perf_counter() - t, **losses(model, train, extrap)}
        acc = [v["accuracy_rel"] * 100 for v in row["bottle"].values()]
        sec = [v["seconds"] for v in row["bottle"].values()]
        row["bottle_mean_accuracy"] = float(np.mean(acc))
        row["bottle_mean_seconds"] = float(np.mean(sec))
        out[pair] = row
        print(f"restarts {R} points {n}: bottle accuracy " + " ".join(f"{a:.2f}" for a in acc)
              + f" (mean {np.mean(acc):.2f} %), mean {np.mean(sec):.1f} s; cone fit "
              f"{row['cone']['seconds']:.1f} s, interp {1e4 * row['cone']['interp']:.3f}e-4, "
              f"extrap {1e4 * row['cone']['extrap']:.3f}e-4", flush=True)
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
