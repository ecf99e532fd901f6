"""Fast engine against the reference engine, side by side in one process, same data, with
Open3D's Poisson reconstruction of the same cloud as a yardstick.

The cone of the Table-1 protocol (30,000 points, azimuth split, 13,500 training points):
the reference engine trains the CPUN as the paper does (complex tensors, full batch, 2500
epochs); the fast engine the same training (``preset="paper"``: Adam, its restarts in
one batched NumPy program). Then Open3D Poisson at depth 9 on the
training points as a cloud (normals estimated and oriented by a consistent tangent plane,
then the reconstruction; no trimming), the surface reconstruction a user would otherwise
run. Prints the CPU model, each engine's wall time and interpolation and extrapolation MSE,
the reference / fast ratio, the Poisson seconds and each engine's time over Poisson's.

    python -m benchmarks.speed [--epochs 2500] [--shape cone] [--seed 0] [--json out.json]
        [--engines reference fast] [--poisson-depth 9]
"""

from __future__ import annotations

import argparse
import json
import time

import torch

from o3d_cpun import RadialRegressor
from o3d_cpun.presets import apply_preset
from o3d_cpun.atomic import write_text
from o3d_cpun.core.geometry.spherical import from_spherical

from benchmarks.common import PAPER, cpu_model, losses, machine, open3d_poisson, split_case


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.speed",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--shape", default="cone", choices=list(PAPER))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=2500)
    ap.add_argument("--engines", nargs="+", default=["reference", "fast"],
                    choices=["reference", "fast"],
                    help="for quick runs; the recorded ratio needs both")
    ap.add_argument("--points", type=int, default=30000, help="points sampled of the shape")
    ap.add_argument("--poisson-depth", type=int, default=9,
                    help="the yardstick's octree depth; 0 skips it")
    ap.add_argument("--json", default=None, help="write the timings here")
    args = ap.parse_args(argv)
    print(f"CPU: {cpu_model()}", flush=True)
    train, extrap = split_case(args.shape, args.seed, "azimuth", args.points)
    out: dict = {"shape": args.shape, "train_points": int(train["r"].shape[0]),
                 "torch_threads": torch.get_num_threads(), "cpu": cpu_model(),
                 "machine": machine()}
    for engine in args.engines:
        cfg = apply_preset("paper", engine=engine, epochs=args.epochs, seed=args.seed)
        t = time.perf_counter()
        m = RadialRegressor(cfg).fit(train["theta"], train["phi"], train["r"])
        wall = time.perf_counter() - t
        out[engine] = {"seconds": wall, "epochs_run": m.epochs_run_, "fit_points": m.n_fit_,
                       **losses(m, train, extrap)}
        print(f"{engine:9s} {wall:8.1f} s  interp {1e4 * out[engine]['interp']:.3f}e-4  "
              f"extrap {1e4 * out[engine]['extrap']:.3f}e-4  epochs {m.epochs_run_}", flush=True)
    if "reference" in out and "fast" in out:
        out["speedup"] = out["reference"]["seconds"] / out["fast"]["seconds"]
        print(f"speed-up (reference / fast wall time): {out['speedup']:.1f}x")
    if args.poisson_depth:
        cloud = from_spherical(train["theta"], train["phi"], train["r"])
        t = time.perf_counter()
        v, _ = open3d_poisson(cloud, args.poisson_depth, trim=False)
        secs = time.perf_counter() - t
        out["poisson"] = {"depth": args.poisson_depth, "seconds": secs,
                          "vertices": int(v.shape[0])}
        print(f"Open3D Poisson depth {args.poisson_depth} (normals, orientation, "
              f"reconstruction) {secs:8.1f} s on the same {cloud.shape[0]} points", flush=True)
        for engine in args.engines:
            ratio = out[engine]["seconds"] / max(secs, 1e-12)
            out[engine]["over_poisson"] = ratio
            print(f"{engine} / Open3D Poisson wall time: {ratio:.2f}")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
