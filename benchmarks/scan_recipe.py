"""Training-recipe variants on the real-scan completion task (issues 3 and 6): the same
incomplete clouds as benchmarks/real_scans.py (bottle boxes 0-3, bunny boxes 0-2), one
network completed with each variant of CompletionConfig overrides; accuracy and coverage
of the completed points against the removed surface, per case and averaged.

    python benchmarks/scan_recipe.py --variants "" "validation=random" "checkpoint=last" \\
        [--network cpun] [--objects bottle bunny] [--boxes 0 1] [--seeds 0]
        [--json out/scan_recipe.json]
        [--held-out]    # the held-out boxes of benchmarks/scans.py (h0, h1) instead
"""

from __future__ import annotations

import argparse
import json
import platform

import numpy as np

from o3d_cpun.atomic import write_text

try:
    from benchmarks.real_scans import RADIAL, run_case
    from benchmarks.recipe import parse
    from benchmarks.scans import BOXES, HELD_OUT_BOXES
except ImportError:  # run as a script from benchmarks/
    from real_scans import RADIAL, run_case
    from recipe import parse
    from scans import BOXES, HELD_OUT_BOXES

KEYS = ("accuracy_rel", "completeness_rel", "coverage_2pct", "fscore", "found", "seconds")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--variants", nargs="+", default=[""],
                    help='space-separated field=value overrides per variant; "" = defaults')
    ap.add_argument("--network", default="cpun", choices=list(RADIAL))
    ap.add_argument("--objects", nargs="+", default=list(BOXES), choices=list(BOXES))
    ap.add_argument("--boxes", nargs="+", type=int, default=None,
                    help="box indices (default: every box of each object)")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--held-out", action="store_true",
                    help="the boxes no method was tuned on (h0, h1 of each object)")
    args = ap.parse_args()
    if args.held_out:
        if args.boxes is not None:
            ap.error("--held-out takes every held-out box; leave out --boxes")
        cases = [(o, f"h{b}", s) for o in args.objects
                 for b in range(len(HELD_OUT_BOXES[o])) for s in args.seeds]
    else:
        cases = [(o, b, s) for o in args.objects
                 for b in (args.boxes if args.boxes is not None else range(len(BOXES[o])))
                 if b < len(BOXES[o]) for s in args.seeds]
    out: dict = {"machine": platform.platform(), "network": args.network, "variants": {}}
    for variant in args.variants:
        rows = []
        for obj, box, seed in cases:
            res, _, _ = run_case(obj, box, [args.network], seed=seed, **parse(variant))
            m = res["methods"][args.network]
            rows.append({"object": obj, "box": box, "seed": seed,
                         **{k: m[k] for k in KEYS},
                         # network="auto": which candidate it kept
                         **({"choice": m["choice"]} if "choice" in m else {})})
        mean = {k: float(np.mean([r[k] for r in rows])) for k in KEYS}
        out["variants"][variant or "defaults"] = {"mean": mean, "cases": rows}
        print(f"== {variant or 'defaults'}: mean accuracy {100 * mean['accuracy_rel']:.2f} %, "
              f"coverage {100 * mean['coverage_2pct']:.1f} %, F {mean['fscore']:.3f}, "
              f"{mean['seconds']:.1f} s", flush=True)
    print("\n| variant | " + " | ".join(f"{o}{b}" for o, b, _ in cases)
          + " | mean acc [% diag] | mean coverage 2 % | mean s |")
    print("| --- " * (len(cases) + 4) + "|")
    for name, v in out["variants"].items():
        accs = " | ".join(f"{100 * r['accuracy_rel']:.2f}" for r in v["cases"])
        print(f"| {name} | {accs} | {100 * v['mean']['accuracy_rel']:.2f} | "
              f"{100 * v['mean']['coverage_2pct']:.1f} % | {v['mean']['seconds']:.1f} |")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
