"""Extrapolation of a sparse power law r = a * theta^p (the claim of the paper's ref. [12]).

Trains on theta in [0.4, 1.6] (phi fixed: a one-dimensional law) and evaluates on
[1.6, 2.4]. Each network predicts with its best restart on the held-out points
(``combine="best"``): the claim is about one network, not an ensemble. Prints the
extrapolation MSE of CPUN and NN per seed and their ratio. The networks are the paper's,
without the library's bending penalty (``--bending 0``, the default here); ``--bending
1e-3`` measures what the library's default penalty does to the claim.

    python benchmarks/power_law.py --epochs 1500 --restarts 4 --seeds 0 1 2
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from o3d_cpun import RadialRegressor


def power_law_case(a: float = 0.5, p: float = 2.5, n: int = 1000, seed: int = 0):
    rng = np.random.default_rng(seed)
    th = rng.uniform(0.4, 1.6, n)
    te = np.linspace(1.6, 2.4, 300)
    return th, a * th ** p, te, a * te ** p


def extrapolation_mse(network: str, epochs: int, restarts: int, seed: int,
                      a: float = 0.5, p: float = 2.5, n: int = 1000,
                      combine: str = "best", bending: float = 0.0) -> float:
    th, r, te, rt = power_law_case(a, p, n)
    m = RadialRegressor(network=network, epochs=epochs, restarts=restarts, seed=seed,
                        precision="float64", combine=combine, bending=bending,
                        # a function of theta alone: every restart sees it in these axes
                        restart_frames="same").fit(th, np.zeros_like(th), r)
    return float(np.mean((m.predict(te, np.zeros_like(te)) - rt) ** 2))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--epochs", type=int, default=1500)
    ap.add_argument("--restarts", type=int, default=4)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--a", type=float, default=0.5)
    ap.add_argument("--p", type=float, default=2.5)
    ap.add_argument("--combine", choices=("best", "median"), default="best",
                    help="how restarts predict (the library default is median)")
    ap.add_argument("--bending", type=float, default=0.0,
                    help="the bending penalty's weight (0: the paper's networks; the "
                         "library's default is 1e-3)")
    args = ap.parse_args()
    out = {}
    for net in ("cpun", "nn"):
        t = time.perf_counter()
        v = [extrapolation_mse(net, args.epochs, args.restarts, s, args.a, args.p,
                               combine=args.combine, bending=args.bending)
             for s in args.seeds]
        out[net] = float(np.mean(v))
        print(f"{net:5s} extrapolation MSE per seed {np.round(v, 5)} mean {out[net]:.5f} "
              f"({time.perf_counter() - t:.1f} s)")
    print(f"NN / CPUN ratio of mean extrapolation MSE: {out['nn'] / out['cpun']:.1f}")


if __name__ == "__main__":
    main()
