"""Table 1 of the paper, side by side with ours (protocol in docs/BENCHMARKS.md).

For each shape, network and run (seed): sample 30,000 points, split by azimuth (or polar
angle with --split polar), fit on the training set, report the MSE of r on the
interpolation (training) set, the extrapolation set and pooled, and the training seconds.
Prints a markdown table with the paper's values beside the means (and spreads) of ours,
and writes JSON {"results": {shape: {network: {"interp", "extrap", "total", "seconds",
"runs"}}}}.

    python benchmarks/table1.py                        # 4 shapes x 3 networks x 5 runs
    python benchmarks/table1.py --shapes cone --runs 2 --epochs 500 --split polar
    python benchmarks/table1.py --set input_scale=3.14159   # inputs in radians
    python benchmarks/table1.py --frames rotated   # each restart in its own frame (not the
                                                   # protocol; every network alike)
    python benchmarks/table1.py --paper-training   # section 2.4's training, see PAPER_TRAINING
    python benchmarks/table1.py --networks sh spline   # the classical models, as extra rows
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np
import torch

from o3d_cpun import CompletionConfig, RadialRegressor
from o3d_cpun.atomic import write_text

try:
    from benchmarks.protocol import NN_LR, PAPER, PROTOCOL_FIELDS, losses, parse_set, split_case
except ImportError:
    from protocol import NN_LR, PAPER, PROTOCOL_FIELDS, losses, parse_set, split_case

NETWORKS = ("cpun", "nn", "nn-l")
#: Rows beyond the paper's: the spherical harmonics and the thin-plate spline (on every
#: training point, thinned: the protocol names no hole for it to be supported around).
CLASSICAL = ("sh", "spline")

#: ``--paper-training``: train as the paper's section 2.4 describes it, on the fast engine:
#: one run per seed, full batch on every training point, no hold-out (so no early stopping;
#: the checkpoint is the lowest training loss, checked every 10 epochs), angles in radians
#: (3.14159, as the other tables' commands write pi).
#: In float64 this is the reference engine's run at the same input scale, to the digit
#: (cylinder, seed 0: interp 0.168, extrap 44.279 [1e-4] both ways, 193 s); in float32,
#: the engine's default, 34 s. The paper adds no penalty to the loss, so ``bending``
#: (session 16) is off whatever the library's default.
PAPER_TRAINING = {"input_scale": 3.14159, "restarts": 1, "max_fit_points": 100_000_000,
                  "validation_fraction": 0.0, "bending": 0.0}


def run_one(shape: str, network: str, seed: int, split: str, epochs: int, engine: str,
            validation: str | None = None, overrides: dict | None = None,
            frames: str = "same", phi_offset: float = 0.0) -> dict:
    """One fit of the protocol; ``overrides`` replace any CompletionConfig field (recipe.py
    varies the learning rate too; this script's --set refuses the protocol's fields).
    ``frames``: ``restart_frames``, the protocol's "same" unless asked otherwise.
    ``phi_offset`` (radians, a diagnostic outside the protocol): the networks see phi
    turned by it about z, wrapped to (-pi, pi]; the split and the losses are unchanged."""
    train, extrap = split_case(shape, seed, split)
    if phi_offset:
        for part in (train, extrap):
            w = np.pi - np.mod(np.pi - (part["phi"] + phi_offset), 2 * np.pi)
            part["phi"] = np.where(w <= -np.pi, np.pi, w)
    lr = 0.01 if network == "cpun" else NN_LR[shape]
    extra = {"validation": validation} if validation else {}
    extra.update(overrides or {})
    # the protocol fixes the spherical coordinates (about the centroid, in the shape's
    # axes): every restart sees them as they are (restart_frames="same"); --frames rotated
    # is a variant outside it, for every network alike
    cfg = CompletionConfig(**{"network": network, "lr": lr, "epochs": epochs, "seed": seed,
                              "engine": engine, **extra, "restart_frames": frames})
    t = time.perf_counter()
    m = RadialRegressor(cfg).fit(train["theta"], train["phi"], train["r"])
    return {**losses(m, train, extrap), "seconds": time.perf_counter() - t}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="+", default=list(PAPER))
    ap.add_argument("--networks", nargs="+", default=list(NETWORKS),
                    choices=list(NETWORKS) + list(CLASSICAL),
                    help="the paper's three by default; 'sh' and 'spline' add the classical "
                         "models as rows (no paper values)")
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--epochs", type=int, default=2500)
    ap.add_argument("--split", choices=("azimuth", "polar"), default="azimuth")
    ap.add_argument("--engine", choices=("fast", "reference"), default="fast")
    ap.add_argument("--validation", choices=("auto", "rim", "random"), default=None,
                    help="fast engine's hold-out (default: the library's, 'auto'); the "
                    "docs' Table 1 was measured with 'rim'")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="other CompletionConfig fields for every network, e.g. "
                    "input_scale=3.14159 (the protocol's fields, lr included, stay fixed; "
                    "exponent_l1 acts on the CPUN only)")
    ap.add_argument("--frames", choices=("same", "rotated"), default="same",
                    help="restart_frames for every network: 'same' is the protocol's; "
                    "'rotated' (the library's default) lets each restart see the directions "
                    "in its own fixed rotation, a variant outside the protocol")
    ap.add_argument("--phi-offset", type=float, default=0.0, metavar="DEG",
                    help="a diagnostic outside the protocol: every network sees phi turned by "
                    "DEG degrees about z (the split is unchanged); 180 moves the held-out "
                    "azimuth wedge away from the phi = +-pi seam")
    ap.add_argument("--paper-training", action="store_true",
                    help="train as section 2.4 does: one run, full batch on all training "
                    "points, no hold-out or early stopping, angles in radians "
                    "(PAPER_TRAINING; every network alike)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    overrides = parse_set(args.set)
    if args.paper_training:
        clash = sorted(set(overrides) & set(PAPER_TRAINING))
        if clash:
            ap.error(f"--paper-training fixes {sorted(PAPER_TRAINING)} and leaves no "
                     f"hold-out or frames to choose; got --set {clash}")
        if args.validation or args.frames != "same":
            ap.error("--paper-training leaves no hold-out (--validation) or restart frames "
                     "(--frames) to choose")
        overrides.update(PAPER_TRAINING)
    fixed = sorted(set(overrides) & PROTOCOL_FIELDS)
    if fixed:
        ap.error(f"--set may not change the protocol's {fixed}")
    if args.frames == "rotated" and (args.engine == "reference"
                                     or overrides.get("restarts", 2) < 2):
        ap.error("--frames rotated acts on the fast engine's restarts only (several)")
    results: dict = {}
    for shape in args.shapes:
        for net in args.networks:
            runs = []
            for seed in range(args.runs):
                runs.append(run_one(shape, net, seed, args.split, args.epochs, args.engine,
                                    args.validation, overrides, args.frames,
                                    np.radians(args.phi_offset)))
                r = runs[-1]
                print(f"{shape:9s} {net:5s} seed {seed}: interp {1e4 * r['interp']:9.3f}  "
                      f"extrap {1e4 * r['extrap']:9.3f}  total {1e4 * r['total']:9.3f} [1e-4]"
                      f"  {r['seconds']:6.1f} s", flush=True)
            agg = {k: float(np.mean([r[k] for r in runs]))
                   for k in ("interp", "extrap", "total", "seconds")}
            agg["spread"] = {k: float(np.std([r[k] for r in runs]))
                             for k in ("interp", "extrap", "total")}
            agg["runs"] = runs
            results.setdefault(shape, {})[net] = agg
    meta = {"split": args.split, "epochs": args.epochs, "runs": args.runs,
            "engine": args.engine,
            "validation": ("none (--paper-training)" if args.paper_training
                           else args.validation or "auto (library default)"),
            "overrides": overrides, "paper_training": args.paper_training,
            "restart_frames": args.frames,
            "phi_offset_deg": args.phi_offset,
            "torch_threads": torch.get_num_threads(),
            "machine": f"{platform.machine()} {platform.processor()}".strip()}
    print(f"\n{args.split} split, {args.runs} run(s), {args.epochs} epochs, engine "
          f"{args.engine}, restart frames {args.frames}, phi offset {args.phi_offset:g} deg; "
          "MSE of r [1e-4], ours as mean (std); paper in brackets\n")
    print("| shape | network | interp | extrap | total | seconds |")
    print("| --- | --- | --- | --- | --- | --- |")
    for shape, per in results.items():
        for net, a in per.items():
            pi, pe, pt = PAPER[shape].get(net, ("-", "-", "-"))
            s = a["spread"]
            print(f"| {shape} | {net} | {1e4 * a['interp']:.3f} ({1e4 * s['interp']:.3f}) [{pi}] "
                  f"| {1e4 * a['extrap']:.3f} ({1e4 * s['extrap']:.3f}) [{pe}] "
                  f"| {1e4 * a['total']:.3f} ({1e4 * s['total']:.3f}) [{pt}] "
                  f"| {a['seconds']:.1f} |")
    if args.json:
        write_text(args.json, json.dumps({"meta": meta, "results": results}, indent=1))


if __name__ == "__main__":
    main()
