"""Table 1 of the paper, side by side with ours (protocol in docs/RESULTS.md).

For each shape, network and run (seed): sample 30,000 points, split by azimuth (or polar
angle with --split polar), fit on the training set with every restart in the input's frame
(the protocol fixes the spherical coordinates), report the MSE of r on the interpolation
(training) set, the extrapolation set and pooled, and the training seconds. Prints one
line per run, then a markdown table with the paper's values beside the means (and
spreads) of ours; --json writes {"meta": ..., "results": {shape: {network: {"interp",
"extrap", "total", "seconds", "spread", "runs"}}}}.

    python -m benchmarks.table1                        # 4 shapes x 3 networks x 5 runs
    python -m benchmarks.table1 --split polar          # the polar split
    python -m benchmarks.table1 --shapes cone --runs 2 --epochs 500 --json out/t1.json
    python -m benchmarks.table1 --frames rotated       # each restart in its own fixed
                                                       # rotation (outside the protocol)
    python -m benchmarks.table1 --networks sh spline   # the classical models, as extra rows
    python -m benchmarks.table1 --set restarts=8       # other CompletionConfig fields
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch

from o3d_cpun import RadialRegressor
from o3d_cpun.presets import apply_preset
from o3d_cpun.atomic import write_text

from benchmarks.common import (NN_LR, PAPER, PROTOCOL_FIELDS, SPLITS, losses, machine,
                               parse_set, split_case)

NETWORKS = ("cpun", "nn", "nn-l")
#: Rows beyond the paper's: the spherical harmonics and the thin-plate spline (on every
#: training point, thinned: the protocol names no hole for it to be supported around).
CLASSICAL = ("sh", "spline")
#: ``--frames``: "same" (the protocol: every restart sees the directions as given) or
#: "rotated" (the library's default: each restart in its own fixed rotation).
FRAMES = ("same", "rotated")


def run_one(shape: str, network: str, seed: int, split: str = "azimuth", epochs: int = 2500,
            engine: str = "fast", overrides: dict | None = None, frames: str = "same",
            phi_offset: float = 0.0, n: int = 30000) -> dict:
    """One fit of the protocol on ``n`` points; ``overrides`` replace any CompletionConfig
    field. ``frames``: one of :data:`FRAMES`. ``phi_offset`` (radians, a diagnostic
    outside the protocol): the networks see phi turned by it about z, wrapped to
    (-pi, pi]; the split and the losses are unchanged. Returns the :func:`losses` and the
    training ``seconds``."""
    if frames not in FRAMES:
        raise ValueError(f"frames must be one of {FRAMES}, not {frames!r}")
    train, extrap = split_case(shape, seed, split, n)
    if phi_offset:
        for part in (train, extrap):
            w = np.pi - np.mod(np.pi - (part["phi"] + phi_offset), 2 * np.pi)
            part["phi"] = np.where(w <= -np.pi, np.pi, w)
    lr = 0.01 if network == "cpun" else NN_LR[shape]
    # the paper's schedule (preset "paper"), the protocol's fields on top
    cfg = apply_preset("paper", **{"network": network, "lr": lr, "epochs": epochs,
                                   "seed": seed, "engine": engine, **(overrides or {})})
    t = time.perf_counter()
    m = RadialRegressor(cfg).fit(train["theta"], train["phi"], train["r"],
                                 frames="same" if frames == "same" else None)
    return {**losses(m, train, extrap), "seconds": time.perf_counter() - t}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.table1",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--shapes", nargs="+", default=list(PAPER), choices=list(PAPER))
    ap.add_argument("--networks", nargs="+", default=list(NETWORKS),
                    choices=list(NETWORKS) + list(CLASSICAL),
                    help="the paper's three by default; 'sh' and 'spline' add classical rows")
    ap.add_argument("--runs", type=int, default=5, help="seeds 0..N-1 per shape and network")
    ap.add_argument("--epochs", type=int, default=2500)
    ap.add_argument("--split", choices=SPLITS, default="azimuth")
    ap.add_argument("--engine", choices=("fast", "reference"), default="fast")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="other CompletionConfig fields for every network (not the protocol's)")
    ap.add_argument("--frames", choices=FRAMES, default="same",
                    help="'same' (the protocol) or 'rotated' (each restart in its own rotation)")
    ap.add_argument("--phi-offset", type=float, default=0.0, metavar="DEG",
                    help="diagnostic outside the protocol: the networks see phi turned by DEG")
    ap.add_argument("--points", type=int, default=30000, help="points sampled per shape")
    ap.add_argument("--json", default=None, help="write the results here")
    args = ap.parse_args(argv)
    overrides = parse_set(args.set)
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
                                    overrides, args.frames, np.radians(args.phi_offset),
                                    args.points))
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
            "engine": args.engine, "overrides": overrides, "restart_frames": args.frames,
            "phi_offset_deg": args.phi_offset, "points": args.points,
            "torch_threads": torch.get_num_threads(), "machine": machine()}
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
    out = {"meta": meta, "results": results}
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
