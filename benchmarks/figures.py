"""Fig. 4 of the paper: predicted against ground-truth r for 200 random points
(interpolation and extrapolation mixed), one panel per shape and network, the identity
line in black. Protocol as benchmarks/table1.py (one seed, every restart in the input's
frame). Prints one line per fitted panel and the path of the PNG it writes.

    python -m benchmarks.figures [--seed 0] [--split azimuth] [--out docs/fig4_azimuth.png]
        [--epochs 2500] [--set bending=0]     # CompletionConfig overrides, every network
"""

from __future__ import annotations

import argparse

import numpy as np

from o3d_cpun import RadialRegressor
from o3d_cpun.presets import apply_preset
from o3d_cpun.atomic import atomic_path
from o3d_cpun.optional import require

from benchmarks.common import NN_LR, PAPER, PROTOCOL_FIELDS, SPLITS, parse_set, split_case

NETWORKS = ("cpun", "nn", "nn-l")


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.figures",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--split", choices=SPLITS, default="azimuth")
    ap.add_argument("--epochs", type=int, default=2500)
    ap.add_argument("--out", default="docs/fig4_azimuth.png", help="the PNG to write")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", dest="every",
                    help="CompletionConfig overrides for every network (not the protocol's)")
    ap.add_argument("--shapes", nargs="+", default=list(PAPER), choices=list(PAPER),
                    help="one row per shape")
    ap.add_argument("--points", type=int, default=30000, help="points sampled per shape")
    args = ap.parse_args(argv)
    every = parse_set(args.every)
    # the protocol's fields stay as table1.py fixes them (--epochs and --seed are this
    # script's own options)
    fixed = sorted(set(every) & PROTOCOL_FIELDS)
    if fixed:
        ap.error(f"--set may not change the protocol's {fixed}")
    mpl = require("matplotlib", "viz", "matplotlib")
    mpl.use("Agg")
    plt = require("matplotlib.pyplot", "viz", "matplotlib")
    shapes = args.shapes
    fig, axes = plt.subplots(len(shapes), len(NETWORKS), figsize=(9, 3 * len(shapes)),
                             dpi=100, squeeze=False)
    rng = np.random.default_rng(args.seed)
    for i, shape in enumerate(shapes):
        train, extrap = split_case(shape, args.seed, args.split, args.points)
        it = rng.choice(train["r"].shape[0], 100, replace=False)
        ie = rng.choice(extrap["r"].shape[0], 100, replace=False)
        for j, net in enumerate(NETWORKS):
            lr = 0.01 if net == "cpun" else NN_LR[shape]
            base = {"network": net, "lr": lr, "epochs": args.epochs, "seed": args.seed}
            m = RadialRegressor(apply_preset("paper", **{**base, **every}))   # as table1.py
            m.fit(train["theta"], train["phi"], train["r"], frames="same")  # as table1.py
            ax = axes[i, j]
            for idx, d, col, lab in ((it, train, "tab:blue", "interpolation"),
                                     (ie, extrap, "tab:orange", "extrapolation")):
                ax.scatter(d["r"][idx], m.predict(d["theta"][idx], d["phi"][idx]), s=5,
                           c=col, label=lab)
            lo = min(train["r"].min(), extrap["r"].min())
            hi = max(train["r"].max(), extrap["r"].max())
            ax.plot([lo, hi], [lo, hi], "k-", lw=1)
            ax.set_xlim(lo, hi)
            ax.set_ylim(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo))
            ax.set_title(f"{shape}, {net.upper()}", fontsize=9)
            if i == len(shapes) - 1:
                ax.set_xlabel("ground-truth r")
            if j == 0:
                ax.set_ylabel("predicted r")
            print(f"{shape} {net} done", flush=True)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(f"Predicted vs ground-truth r, {args.split} split, seed {args.seed}")
    fig.tight_layout()
    try:
        with atomic_path(args.out) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
