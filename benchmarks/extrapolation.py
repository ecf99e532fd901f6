"""Extrapolating a sparse power law past the data's edge: the paper's claim for the CPUN.

The surface r(theta, phi) = c + a theta^p (no phi dependence) is sampled at 3,000 uniform
directions with theta in [0.5, 1.7] and each model, fitted without the bending penalty, is
asked for theta in [1.7, 2.5] (2,000 directions): the mean squared error there, per seed.
Models: the CPUN at the library's defaults (``preset="default"``) and with the paper's
training (``preset="paper"``, also with one restart), and the ReLU network
(``network="nn"``) with the paper's training and one restart. Per seed it also prints each
restart's error, its held-out loss and which restarts predict. Development law: r = 0.2 + 0.35 theta^1.7; held-out laws:
r = 0.3 + 0.25 theta^1.5 and r = 0.5 + 0.1 theta^2.2.

    python -m benchmarks.extrapolation [--seeds 0 1 2] [--json out/extrapolation.json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
import warnings

import numpy as np

from o3d_cpun.atomic import write_text
from o3d_cpun.core.models.regressor import RadialRegressor
from o3d_cpun.presets import apply_preset

from benchmarks.common import machine

#: (name, c, a, p, held out)
LAWS = [("0.2 + 0.35 t^1.7", 0.2, 0.35, 1.7, False),
        ("0.3 + 0.25 t^1.5", 0.3, 0.25, 1.5, True),
        ("0.5 + 0.1 t^2.2", 0.5, 0.1, 2.2, True)]
MODELS = {"cpun default": ("default", {}),
          "cpun paper": ("paper", {}),
          "cpun paper r1": ("paper", {"restarts": 1}),
          "nn paper": ("paper", {"network": "nn", "restarts": 1})}


def run(c: float, a: float, p: float, model: str, seed: int) -> dict:
    """One fit and its extrapolation error."""
    rng = np.random.default_rng([seed, 1234])
    th, ph = rng.uniform(0.5, 1.7, 3000), rng.uniform(-np.pi, np.pi, 3000)
    tt, pp = rng.uniform(1.7, 2.5, 2000), rng.uniform(-np.pi, np.pi, 2000)
    preset, extra = MODELS[model]
    cfg = apply_preset(preset, bending=0.0, seed=seed, **extra)
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m = RadialRegressor(cfg).fit(th, ph, c + a * th ** p)
    secs = time.perf_counter() - t
    truth = c + a * tt ** p
    with np.errstate(invalid="ignore", over="ignore"):
        per = np.mean((m.predict_restarts(tt, pp) - truth) ** 2, axis=1)
    return {"mse": float(np.mean((m.predict(tt, pp) - truth) ** 2)), "seconds": secs,
            "restart_mse": [float(v) for v in per],
            "restart_scores": [float(v) for v in m.restart_scores_],
            "selected": [int(i) for i in m.selected_restarts_()]}


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.extrapolation",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    print(f"machine: {machine()}", flush=True)
    rows = []
    for name, c, a, p, held in LAWS:
        for model in args.models:
            res = [run(c, a, p, model, s) for s in args.seeds]
            row = {"law": name, "held_out": held, "model": model,
                   "mse": [r["mse"] for r in res], "fits": res,
                   "median_mse": statistics.median(r["mse"] for r in res),
                   "seconds": statistics.fmean(r["seconds"] for r in res)}
            rows.append(row)
            print(f"{name:18s} {'held-out' if held else 'dev':8s} {model:13s} "
                  f"median {row['median_mse']:.2e}  per seed "
                  + " ".join(f"{v:.1e}" for v in row["mse"])
                  + f"  {row['seconds']:.1f} s", flush=True)
            for seed, r in zip(args.seeds, res):
                print(f"    seed {seed}: per restart MSE "
                      + " ".join(f"{v:.1e}" for v in r["restart_mse"]) + ", held-out loss "
                      + " ".join(f"{v:.1e}" for v in r["restart_scores"])
                      + f", predicting {r['selected']}", flush=True)
    print("\n| law | set | " + " | ".join(args.models) + " |\n| --- | --- | "
          + " | ".join("---" for _ in args.models) + " |")
    for name, _, _, _, held in LAWS:
        cells = [next(r for r in rows if r["law"] == name and r["model"] == m)
                 for m in args.models]
        print(f"| {name} | {'held out' if held else 'development'} | "
              + " | ".join(f"{r['median_mse']:.1e}" for r in cells) + " |")
    out = {"machine": machine(), "seeds": args.seeds, "rows": rows}
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
