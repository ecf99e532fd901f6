"""Training-recipe variants of the CPUN on the Table-1 protocol (issue 6: find what makes
the CPUN extrapolate well). Each variant is a set of CompletionConfig overrides; the fit
and the losses are those of benchmarks/table1.py (azimuth split unless --split polar).

    python benchmarks/recipe.py --shapes cylinder ellipsoid --seeds 0 1 \\
        --variants "" "lr=0.003" "lr=0.03" "validation=random" [--json out/recipe.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from o3d_cpun import CompletionConfig, RadialRegressor

try:
    from benchmarks.protocol import losses, parse_set, split_case
except ImportError:
    from protocol import losses, parse_set, split_case


def parse(variant: str) -> dict:
    """A variant's "field=value field=value" as CompletionConfig overrides."""
    return parse_set(variant.split())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="+", default=["cone", "cylinder", "ellipsoid", "cuboid"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--split", choices=("azimuth", "polar"), default="azimuth")
    ap.add_argument("--variants", nargs="+", default=[""],
                    help='space-separated field=value overrides per variant; "" = defaults')
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    out: dict = {}
    print("| shape | variant | interp [1e-4] | extrap [1e-4] | seconds |\n"
          "| --- | --- | --- | --- | --- |")
    for shape in args.shapes:
        cases = {s: split_case(shape, s, args.split) for s in args.seeds}
        for variant in args.variants:
            rows = []
            for seed, (train, extrap) in cases.items():
                cfg = CompletionConfig(seed=seed, **parse(variant))
                t = time.perf_counter()
                m = RadialRegressor(cfg).fit(train["theta"], train["phi"], train["r"])
                rows.append({"seconds": time.perf_counter() - t, **losses(m, train, extrap)})
            mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
            out.setdefault(shape, {})[variant or "defaults"] = {"mean": mean, "runs": rows}
            print(f"| {shape} | {variant or 'defaults'} | {1e4 * mean['interp']:.3f} | "
                  f"{1e4 * mean['extrap']:.3f} | {mean['seconds']:.1f} |", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
