"""A stress test of how the restarts are combined: fit the networks on a subsample
concentrated next to the detected holes (not an option of the library; it was tried as a
recipe and measured worse). On bottle box 2 it makes two of the four restarts run away
together in the hole, which a plain median of four cannot outvote; the median leaves out
values above ``plausible_radius`` times the largest fitted radius for that.

``--frac`` of the ``max_fit_points`` are drawn from the observed points within ``--band``
degrees of a missing cell, the rest uniformly; everything else is the default completion.
``--plausible`` sets ``CompletionConfig.plausible_radius`` for each run (0: off, the plain
median of four). The networks see only the subsample, so their largest fitted radius (the
limit's base, and the 4x cap's) is the subsample's, not every observed point's as in a
normal completion. ``--seeds`` are completion seeds (they also draw the subsample); the
cloud is always sampled with seed 0.

    python benchmarks/stress_rim_sampling.py [--cases bottle:2] [--seeds 0] [--frac 0.5]
        [--band 15] [--plausible 1.5 0] [--json out/stress_rim_sampling.json]
"""

from __future__ import annotations

import argparse
import contextlib
import json

import numpy as np
from scipy.spatial import cKDTree

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core import pipeline, pose
from o3d_cpun.core.generate import nearest_angle
from o3d_cpun.core.metrics import completion_metrics

try:
    from benchmarks.scans import incomplete_scan
except ImportError:  # run as a script from benchmarks/
    from scans import incomplete_scan


@contextlib.contextmanager
def rim_sampling(frac: float, band_deg: float):
    """Patch the pipeline so that its network fits see the rim-heavy subsample; restored
    on exit."""
    state: dict = {}
    detect, base = pipeline.detect_missing, pipeline.RadialRegressor

    def detect_and_keep(*a, **k):
        state["det"] = detect(*a, **k)
        return state["det"]

    class RimSampled(base):
        def fit(self, theta, phi, r, progress=None, frames=None):
            cap = self.config.max_fit_points
            if self.config.network == "sh" or len(r) <= cap or "det" not in state:
                return super().fit(theta, phi, r, progress=progress, frames=frames)
            angle = nearest_angle(cKDTree(pose.missing_directions(state["det"])), theta, phi)
            near = np.flatnonzero(np.degrees(angle) < band_deg)
            rng = np.random.default_rng(self.config.seed + 12345)
            a = rng.choice(near, size=min(int(frac * cap), near.size), replace=False)
            b = rng.choice(np.setdiff1d(np.arange(len(r)), a), size=cap - a.size,
                           replace=False)
            i = np.sort(np.concatenate([a, b]))
            return super().fit(theta[i], phi[i], r[i], progress=progress, frames=frames)

    pipeline.detect_missing, pipeline.RadialRegressor = detect_and_keep, RimSampled
    try:
        yield
    finally:
        pipeline.detect_missing, pipeline.RadialRegressor = detect, base


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["bottle:2"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--frac", type=float, default=0.5)
    ap.add_argument("--band", type=float, default=15.0)
    ap.add_argument("--plausible", nargs="+", type=float, default=[1.5, 0.0])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = []
    print("| case | seed | plausible_radius | accuracy [% diag] | coverage 2 % | points |\n"
          "| --- | --- | --- | --- | --- | --- |")
    for spec in args.cases:
        name, box = spec.split(":")
        case = incomplete_scan(name, box=box, seed=0)
        for seed in args.seeds:
            for f in args.plausible:
                with rim_sampling(args.frac, args.band):
                    res = o3d_cpun.complete(case["observed"], seed=seed,
                                            plausible_radius=f)
                m = completion_metrics(res.completed_points, case["truth"], case["diag"])
                rows.append({"case": spec, "seed": seed, "plausible": f,
                             "frac": args.frac, "band": args.band,
                             "points": res.n_completed, **m})
                print(f"| {spec} | {seed} | {f:g} | {100 * m['accuracy_rel']:.2f} | "
                      f"{100 * m['coverage_2pct']:.1f} % | {res.n_completed} |", flush=True)
    if args.json:
        write_text(args.json, json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
