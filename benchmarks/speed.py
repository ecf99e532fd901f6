"""Fast engine against the reference engine, side by side in one process, same data.

The cone of the Table-1 protocol (30,000 points, azimuth split, 13,500 training points):
the reference engine trains the CPUN as the paper does (complex tensors, full batch, 2500
epochs); the fast engine with the library defaults. Prints wall times, their ratio and
both engines' interpolation and extrapolation MSE.

    python benchmarks/speed.py [--epochs 2500] [--shape cone] [--seed 0] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import torch

from o3d_cpun import CompletionConfig, RadialRegressor
from o3d_cpun.atomic import write_text

try:
    from benchmarks.protocol import losses, split_case
except ImportError:
    from protocol import losses, split_case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--shape", default="cone")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=2500)
    ap.add_argument("--engines", nargs="+", default=["reference", "fast"],
                    help="for quick runs; the recorded ratio needs both")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    train, extrap = split_case(args.shape, args.seed)
    out = {"shape": args.shape, "train_points": int(train["r"].shape[0]),
           "torch_threads": torch.get_num_threads(), "machine": platform.processor() or
           platform.machine()}
    for engine in args.engines:
        cfg = CompletionConfig(engine=engine, epochs=args.epochs, seed=args.seed)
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
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
