"""``rim_correction``: continue the model's misfit at a hole's rim into the hole.

Each case is completed once per setting of ``rim_correction`` (the fading angle in
degrees; 0 = off, the network's prediction alone). Cases: the real-scan boxes of
benchmarks/scans.py (skipped without ../shared) and the generated shapes of
benchmarks/confidence.py (30,000 points, a 40-degree cap removed). Metrics, in % of the
bounding-box diagonal: accuracy and coverage within 2 % (as the completion issue), and
two of the surface's shape, so that a correction that buys accuracy with a ragged or
stepped surface shows:

- roughness: mean distance of each completed point from the plane through its 12
  nearest completed neighbours;
- rim gap: for the tenth of the completed points nearest to an observed direction,
  the mean distance to the nearest observed point (a step between the completed and the
  observed surface makes it large).

    python benchmarks/rim_correction.py [--cases bottle:0 bunny:1 cone] [--decays 0 10 25 90]
        [--models nearest spline] [--seeds 0] [--json out/rim_correction.json]

``--models`` are the ``rim_model`` values tried at each decay (default: the library's);
the first setting (first model, first decay) is the one the others are compared with.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.spatial import cKDTree

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.metrics import completion_metrics
from o3d_cpun.core.pipeline import frame_angles
from o3d_cpun.core.spherical import unit_directions

try:
    from benchmarks.confidence import generated_case
    from benchmarks.scans import incomplete_scan
except ImportError:
    from confidence import generated_case
    from scans import incomplete_scan

CASES = ["bottle:0", "bottle:1", "bottle:2", "bottle:3", "bunny:0", "bunny:1", "bunny:2",
         "cone", "ellipsoid", "cylinder"]


def roughness(pts: np.ndarray, k: int = 12) -> float:
    if pts.shape[0] <= k:
        return float("nan")
    _, j = cKDTree(pts).query(pts, k=k + 1)
    nb = pts[j[:, 1:]]
    c = nb.mean(axis=1, keepdims=True)
    # the plane's normal: the smallest principal direction of each neighbourhood
    _, _, vt = np.linalg.svd(nb - c, full_matrices=False)
    normal = vt[:, -1, :]
    return float(np.mean(np.abs(np.einsum("ij,ij->i", pts - c[:, 0], normal))))


def rim_gap(res, observed: np.ndarray) -> float:
    new = res.completed_points
    if new.shape[0] < 10:
        return float("nan")
    s_new, s_obs = frame_angles(res, new), frame_angles(res, observed)
    ang = cKDTree(unit_directions(s_obs.theta, s_obs.phi)).query(
        unit_directions(s_new.theta, s_new.phi))[0]
    near = np.argsort(ang)[: max(1, new.shape[0] // 10)]
    return float(cKDTree(observed).query(new[near])[0].mean())


def load(name: str) -> dict:
    if ":" in name:
        obj, box = name.split(":")
        return incomplete_scan(obj, box=int(box))
    case = generated_case(name)
    obs = case["observed"]
    case["diag"] = float(np.linalg.norm(obs.max(0) - obs.min(0)))
    return case


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=CASES)
    ap.add_argument("--decays", nargs="+", type=float, default=[0.0, 10.0, 25.0, 90.0],
                    help="rim_correction values (degrees; 0 = off)")
    ap.add_argument("--models", nargs="+", default=[o3d_cpun.CompletionConfig().rim_model],
                    choices=["nearest", "spline"], help="rim_model values")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    settings = [(model, d) for model in args.models for d in args.decays]
    label = {st: f"{st[1]:g} deg" if len(args.models) == 1 else f"{st[0]} {st[1]:g} deg"
             for st in settings}
    out: dict = {"decays": args.decays, "models": args.models, "rows": []}
    for name in args.cases:
        try:
            case = load(name)
        except FileNotFoundError as e:
            print(f"{name}: skipped ({e})")
            continue
        obs, diag = case["observed"], case["diag"]
        for seed in args.seeds:
            for model, decay in settings:
                res = o3d_cpun.complete(obs, seed=seed, rim_correction=decay, rim_model=model)
                m = completion_metrics(res.completed_points, case["truth"], diag)
                row = {"case": name, "seed": seed, "decay": decay, "model": model,
                       "points": res.n_completed,
                       "accuracy": 100 * m["accuracy_rel"],
                       "coverage": 100 * m["coverage_2pct"], "fscore": m["fscore"],
                       "roughness": 100 * roughness(res.completed_points) / diag,
                       "rim_gap": 100 * rim_gap(res, obs) / diag,
                       "correction": res.report["fit"].get("rim_correction")}
                out["rows"].append(row)
                print(json.dumps(row), flush=True)
    rows = out["rows"]
    print("\n| case | seed | " + " | ".join(label[st] for st in settings) + " |")
    print("| --- | --- |" + " --- |" * len(settings))
    for name in dict.fromkeys(r["case"] for r in rows):
        for seed in args.seeds:
            cells = []
            for model, d in settings:
                r = [x for x in rows if x["case"] == name and x["seed"] == seed
                     and x["decay"] == d and x["model"] == model]
                cells.append(f"{r[0]['accuracy']:.2f} / {r[0]['coverage']:.0f} %" if r else "-")
            print(f"| {name} | {seed} | " + " | ".join(cells) + " |")
    print("\naccuracy [% diag] / coverage within 2 % per case; means over the cases:\n")
    print("| setting | accuracy | coverage 2 % | F | roughness | rim gap | better "
          "accuracy than the first |\n| --- | --- | --- | --- | --- | --- | --- |")
    first = settings[0]
    off = {(r["case"], r["seed"]): r["accuracy"] for r in rows
           if (r["model"], r["decay"]) == first}
    summary = {}
    for st in settings:
        sel = [r for r in rows if (r["model"], r["decay"]) == st]
        if not sel:
            continue
        wins = sum(r["accuracy"] < off[(r["case"], r["seed"])] for r in sel)
        summary[label[st]] = s = {k: float(np.nanmean([r[k] for r in sel]))
                               for k in ("accuracy", "coverage", "fscore", "roughness",
                                         "rim_gap")}
        s["better_than_first"] = int(wins)
        s["runs"] = len(sel)
        print(f"| {label[st]} | {s['accuracy']:.2f} | {s['coverage']:.1f} % | {s['fscore']:.3f} | "
              f"{s['roughness']:.3f} | {s['rim_gap']:.3f} | {wins} of {len(sel)} |")
    out["summary"] = summary
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
