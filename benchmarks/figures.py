"""Fig. 4 of the paper: predicted against ground-truth r for 200 random points
(interpolation and extrapolation mixed), one panel per shape and network, the identity
line in black. Protocol as benchmarks/table1.py (one seed).

    python benchmarks/figures.py [--seed 0] [--split azimuth] [--out docs/fig4_azimuth.png]
        [--validation rim]     # docs/fig4_azimuth.png was drawn with the rim hold-out
        [--cpun-set input_scale=3.14159 exponent_l1=0.0003]   # the CPUN's recipe only
        [--set bending=0]      # overrides for every network (here: the defaults before
                               # session 17, docs/fig4_azimuth.png of sessions 12-16)
        [--paper-training]     # every network as section 2.4 trains it (table1.py's
                               # PAPER_TRAINING): docs/fig4_paper_training.png
"""

from __future__ import annotations

import argparse

import numpy as np

from o3d_cpun import CompletionConfig, RadialRegressor
from o3d_cpun.atomic import atomic_path
from o3d_cpun.optional import require

try:
    from benchmarks.protocol import NN_LR, PAPER, PROTOCOL_FIELDS, parse_set, split_case
    from benchmarks.table1 import PAPER_TRAINING
except ImportError:
    from protocol import NN_LR, PAPER, PROTOCOL_FIELDS, parse_set, split_case
    from table1 import PAPER_TRAINING

NETWORKS = ("cpun", "nn", "nn-l")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--split", choices=("azimuth", "polar"), default="azimuth")
    ap.add_argument("--epochs", type=int, default=2500)
    ap.add_argument("--out", default="docs/fig4_azimuth.png")
    ap.add_argument("--validation", choices=("auto", "rim", "random"), default="auto",
                    help="the fast engine's hold-out (the library's default: 'auto')")
    ap.add_argument("--cpun-set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides for the CPUN only (the ReLU networks "
                    "stay as the paper trains them)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE", dest="every",
                    help="CompletionConfig overrides for every network (e.g. bending=0)")
    ap.add_argument("--paper-training", action="store_true",
                    help="every network trained as section 2.4 does (one run, full batch on "
                    "all training points, no hold-out, radians; table1.py --paper-training)")
    args = ap.parse_args()
    cpun_overrides = parse_set(args.cpun_set)
    if args.paper_training and (args.cpun_set or args.every or args.validation != "auto"):
        ap.error("--paper-training fixes the training of every network; it takes no "
                 "--cpun-set, --set or --validation")
    every_set = parse_set(args.every)
    every = PAPER_TRAINING if args.paper_training else every_set
    # the protocol's fields stay as table1.py fixes them (--epochs, --seed, --validation
    # are this script's own options)
    fixed = sorted((set(every_set) | set(cpun_overrides)) & PROTOCOL_FIELDS)
    if fixed:
        ap.error(f"--set and --cpun-set may not change the protocol's {fixed}")
    mpl = require("matplotlib", "viz", "matplotlib")
    mpl.use("Agg")
    plt = require("matplotlib.pyplot", "viz", "matplotlib")
    shapes = list(PAPER)
    fig, axes = plt.subplots(len(shapes), len(NETWORKS), figsize=(9, 12), dpi=100)
    rng = np.random.default_rng(args.seed)
    for i, shape in enumerate(shapes):
        train, extrap = split_case(shape, args.seed, args.split)
        it = rng.choice(train["r"].shape[0], 100, replace=False)
        ie = rng.choice(extrap["r"].shape[0], 100, replace=False)
        for j, net in enumerate(NETWORKS):
            lr = 0.01 if net == "cpun" else NN_LR[shape]
            base = {"network": net, "lr": lr, "epochs": args.epochs, "seed": args.seed,
                    "validation": args.validation, "restart_frames": "same"}  # as table1.py
            m = RadialRegressor(CompletionConfig(
                **{**base, **every, **(cpun_overrides if net == "cpun" else {})}))
            m.fit(train["theta"], train["phi"], train["r"])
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
            tag = " (" + " ".join(args.cpun_set) + ")" if net == "cpun" and args.cpun_set else ""
            ax.set_title(f"{shape}, {net.upper()}{tag}", fontsize=8 if tag else 9)
            if i == len(shapes) - 1:
                ax.set_xlabel("ground-truth r")
            if j == 0:
                ax.set_ylabel("predicted r")
            print(f"{shape} {net} done", flush=True)
    axes[0, 0].legend(fontsize=7)
    how = ", the paper's training" if args.paper_training else ""
    fig.suptitle(f"Predicted vs ground-truth r, {args.split} split, seed {args.seed}{how}")
    fig.tight_layout()
    with atomic_path(args.out) as tmp:
        fig.savefig(tmp, format="png")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
