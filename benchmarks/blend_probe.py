"""Would the mean of two radial models complete the real-scan boxes better than either?

A probe, before any library change: each box is completed twice, with ``network="cpun"``
and with ``network="spline"`` (default settings otherwise; the two completions work in the
same frame, since the centre and the pose do not depend on the model). The blend puts a
point along each of the CPUN's completed directions at the mean of the two completed
surfaces' radii there (each the model plus its own rim correction, as the pipeline puts
points), so it is scored on the CPUN's directions and count; ``blend@spline`` does the
same along the spline's directions. Accuracy, completeness and F (tau 1 %) against the
removed surface, as ``benchmarks/real_scans.py`` scores them:

    python benchmarks/blend_probe.py [--seeds 0] [--held-out] [--weight 0.5]
        [--json out/blend_probe.json]

``--weight`` is the CPUN's share of the blend (0.5: the plain mean).
"""

from __future__ import annotations

import argparse
import json
import platform

import numpy as np

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.metrics import completion_metrics
from o3d_cpun.core.pipeline import frame_angles, frame_points
from o3d_cpun.core.pose import missing_cell_samples
from o3d_cpun.core.rim import CompletedSurface
from o3d_cpun.core.spherical import to_spherical, unit_directions

try:
    from benchmarks.scans import box_names, incomplete_scan
except ImportError:  # run as a script from benchmarks/
    from scans import box_names, incomplete_scan

NETS = ("cpun", "spline")


def surface_of(res) -> CompletedSurface:
    """The completed surface of ``res`` (its model plus the rim correction, fitted as the
    pipeline fits it, in the completion's frame). Checked: along the completed directions
    it gives the completed points' radii back."""
    obs = res.points[~res.completed_mask]
    sph = to_spherical(frame_points(res, obs), centre=np.zeros(3))
    surf = CompletedSurface(res.model, sph, missing_cell_samples(res.detection))
    new = frame_angles(res, res.completed_points)
    if new.r.shape[0]:
        gap = float(np.max(np.abs(surf(new.theta, new.phi) - new.r)) / res.model.r_scale_)
        if gap > 1e-6:
            raise RuntimeError(f"the rebuilt surface misses the completed points by {gap:.2e}"
                               " (relative to the median radius)")
    return surf


def to_input(res, q: np.ndarray) -> np.ndarray:
    """Frame points ``q`` back into the input's axes (the inverse of ``frame_points``)."""
    return (q @ res.rotation) * res.report["scale"] + np.asarray(res.report["centre"])


def blend_points(res_a, res_b, surf_a, surf_b, weight: float) -> np.ndarray:
    """Along ``res_a``'s completed directions, the weighted mean of the two surfaces."""
    new = frame_angles(res_a, res_a.completed_points)
    r = weight * surf_a(new.theta, new.phi) + (1 - weight) * surf_b(new.theta, new.phi)
    return to_input(res_a, unit_directions(new.theta, new.phi) * r[:, None])


def run_box(obj: str, box, seed: int, weight: float) -> dict:
    case = incomplete_scan(obj, box=box, seed=seed)
    res = {n: o3d_cpun.complete(case["observed"], network=n, seed=seed) for n in NETS}
    for n in NETS[1:]:
        if not (np.allclose(res[n].report["centre"], res["cpun"].report["centre"])
                and np.allclose(res[n].rotation, res["cpun"].rotation)):
            raise RuntimeError(f"{obj} {box}: the {n} completion worked in another frame")
    surf = {n: surface_of(res[n]) for n in NETS}
    preds = {n: res[n].completed_points for n in NETS}
    if all(res[n].n_completed for n in NETS):
        preds["blend"] = blend_points(res["cpun"], res["spline"], surf["cpun"],
                                      surf["spline"], weight)
        preds["blend@spline"] = blend_points(res["spline"], res["cpun"], surf["spline"],
                                             surf["cpun"], 1 - weight)
    out = {"object": obj, "box": box, "seed": seed, "fraction": case["fraction"],
           "methods": {}}
    for name, p in preds.items():
        m = completion_metrics(p, case["truth"], case["diag"], tau=0.01)
        out["methods"][name] = {"points": int(p.shape[0]), **m}
    row = "  ".join(f"{k} {100 * v['accuracy_rel']:.2f} % F {v['fscore']:.3f}"
                    for k, v in out["methods"].items())
    print(f"{obj} box {box} seed {seed}: {row}", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--held-out", action="store_true",
                    help="the held-out boxes of benchmarks/scans.py (h0, h1 of each object)")
    ap.add_argument("--weight", type=float, default=0.5,
                    help="the CPUN's share of the blend, in [0, 1]")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if not 0.0 <= args.weight <= 1.0:
        ap.error("--weight must lie in [0, 1]")
    runs = []
    for obj, box in box_names(args.held_out):
        for seed in args.seeds:
            try:
                runs.append(run_box(obj, box, seed, args.weight))
            except FileNotFoundError as e:
                print(f"{obj} skipped: {e}")
                break
    names = sorted({k for r in runs for k in r["methods"]}, key=lambda k: (len(k), k))
    print("\n| method | mean accuracy [% diag] | without bunny box 2 | mean F |")
    print("| --- | --- | --- | --- |")
    for name in names:
        rs = [r for r in runs if name in r["methods"]]
        acc = [r["methods"][name]["accuracy_rel"] for r in rs]
        acc_nb2 = [r["methods"][name]["accuracy_rel"] for r in rs
                   if not (r["object"] == "bunny" and r["box"] == 2)]
        f = [r["methods"][name]["fscore"] for r in rs]
        print(f"| {name} | {100 * np.mean(acc):.2f} | {100 * np.mean(acc_nb2):.2f} | "
              f"{np.mean(f):.3f} |")
    if args.json:
        write_text(args.json, json.dumps({"machine": platform.platform(),
                                          "weight": args.weight, "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
