"""Training-recipe variants of the CPUN on the Table-1 protocol (issue 6: find what makes
the CPUN extrapolate well). Each variant is a set of CompletionConfig overrides; the fit
and the losses are those of benchmarks/table1.py (its ``run_one``: the paper's lr, one
frame for every restart; azimuth split unless --split polar).

    python benchmarks/recipe.py --shapes cylinder ellipsoid --seeds 0 1 \\
        --variants "" "lr=0.003" "lr=0.03" "validation=random" [--json out/recipe.json]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from o3d_cpun.atomic import write_text

try:
    from benchmarks.protocol import parse_set
    from benchmarks.table1 import run_one
except ImportError:
    from protocol import parse_set
    from table1 import run_one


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
    ap.add_argument("--epochs", type=int, default=2500)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    variants = {v: parse(v) for v in args.variants}
    if any("network" in o for o in variants.values()):
        ap.error("variants are CPUN recipes: 'network' cannot be set (use table1.py)")
    out: dict = {}
    print("| shape | variant | interp [1e-4] | extrap [1e-4] | extrap median | seconds |\n"
          "| --- | --- | --- | --- | --- | --- |")
    for shape in args.shapes:
        for variant, overrides in variants.items():
            rows = [run_one(shape, "cpun", seed, args.split, args.epochs, "fast",
                            overrides=overrides) for seed in args.seeds]
            mean = {k: float(np.mean([r[k] for r in rows])) for k in rows[0]}
            med = float(np.median([r["extrap"] for r in rows]))
            out.setdefault(shape, {})[variant or "defaults"] = {"mean": mean, "extrap_median": med,
                                                                "runs": rows}
            print(f"| {shape} | {variant or 'defaults'} | {1e4 * mean['interp']:.3f} | "
                  f"{1e4 * mean['extrap']:.3f} | {1e4 * med:.3f} | {mean['seconds']:.1f} |",
                  flush=True)
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
