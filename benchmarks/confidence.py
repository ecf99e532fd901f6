"""Does the confidence mean something? Spearman correlation between the confidence of the
completed points and their true error (distance to the removed ground-truth surface).

Cases: the bottle with the boxes of benchmarks/scans.py (skipped without ../shared) and
generated shapes with a cap removed. Target of the confidence issue: rho <= -0.5.

    python benchmarks/confidence.py [--cases bottle:0 cone ellipsoid] [--epochs N]
        [--modes agreement extrapolation] [--json out/confidence.json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import spearmanr

import o3d_cpun
from o3d_cpun.core import shapes

try:
    from benchmarks.scans import incomplete_scan
except ImportError:
    from scans import incomplete_scan


def generated_case(name: str, seed: int = 0):
    pts, _ = shapes.sample_shape(name, 30000, seed)
    cut = shapes.cut_cap(pts, [0.7, -0.5, 0.5], np.radians(40))
    dense, _ = shapes.sample_shape(name, 200000, seed + 1)
    # the cap is taken about the complete cloud's centroid; the same directions select it
    d = dense - pts.mean(0)
    u = np.array([0.7, -0.5, 0.5]) / np.linalg.norm([0.7, -0.5, 0.5])
    keep = (d / np.linalg.norm(d, axis=1, keepdims=True)) @ u >= np.cos(np.radians(40))
    return {"observed": pts[~cut], "truth": dense[keep]}


def measure(case: dict, **overrides) -> dict:
    res = o3d_cpun.complete(case["observed"], **overrides)
    new = res.completed_points
    if new.shape[0] < 3:
        return {"points": int(new.shape[0]), "spearman": None}
    err = cKDTree(case["truth"]).query(new)[0]
    conf = res.confidence[res.completed_mask]
    rho = spearmanr(conf, err).statistic
    obs = case["observed"]
    diag = float(np.linalg.norm(obs.max(0) - obs.min(0)))
    upper = conf >= np.median(conf)
    return {"points": int(new.shape[0]), "spearman": float(rho),
            "mean_error": float(err.mean()), "mean_confidence": float(conf.mean()),
            # calibration: what share of the points is in fact within 1 % of the diagonal
            "share_within_1pct": float(np.mean(err < 0.01 * diag)),
            "error_upper_half_rel": float(err[upper].mean() / diag),
            "error_lower_half_rel": float(err[~upper].mean() / diag),
            "seconds_confidence": float(res.report["seconds"].get("confidence", 0.0))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["bottle:0", "bottle:1", "bottle:2",
                                                    "cone", "ellipsoid", "cylinder"])
    ap.add_argument("--modes", nargs="+", default=["agreement", "extrapolation"],
                    choices=["agreement", "extrapolation"], help="CompletionConfig.confidence")
    ap.add_argument("--epochs", type=int, default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    kw = {"epochs": args.epochs} if args.epochs else {}
    out: dict = {}
    for c in args.cases:
        if c.startswith("bottle"):
            try:
                case = incomplete_scan("bottle", box=int(c.split(":")[1]))
            except FileNotFoundError as e:
                print(f"{c}: skipped ({e})")
                continue
        else:
            case = generated_case(c)
        for mode in args.modes:
            out.setdefault(c, {})[mode] = m = measure(case, confidence=mode, **kw)
            print(c, mode, json.dumps(m), flush=True)
    print("\n| case | confidence | points | Spearman rho | mean confidence | share within 1 % "
          "| mean error, upper / lower half of confidence [% diag] |\n"
          "| --- | --- | --- | --- | --- | --- | --- |")
    for c, modes in out.items():
        for mode, m in modes.items():
            if m.get("spearman") is None:
                continue
            print(f"| {c} | {mode} | {m['points']} | {m['spearman']:+.2f} | "
                  f"{m['mean_confidence']:.2f} | {m['share_within_1pct']:.2f} | "
                  f"{100 * m['error_upper_half_rel']:.2f} / "
                  f"{100 * m['error_lower_half_rel']:.2f} |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
