"""Is the centre what limits a completion? The same incomplete real scan completed about
three centres: the observed points' mean (what the library does), the complete cloud's
true centroid and the complete cloud's bounding-box centre (both known only because the
box was removed on purpose: oracles, not options).

Everything else is the library's default pass (pose, detection, fit, rim correction) at
that centre (``pipeline._unit_frame``, ``_auto_pose`` and ``_one_pass``, the steps of
``complete_points``; ``_one_pass`` is the one ``recenter_rounds`` repeats).

    python benchmarks/centre_oracle.py [--cases bottle:0 bottle:2] [--seeds 0 1 2]
        [--json out/centre_oracle.json]

``--seeds`` are completion seeds; the cloud is always sampled with seed 0.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from o3d_cpun.atomic import write_text
from o3d_cpun.config import CompletionConfig
from o3d_cpun.core.metrics import completion_metrics
from o3d_cpun.core.pipeline import _auto_pose, _one_pass, _unit_frame

try:
    from benchmarks.scans import incomplete_scan
except ImportError:  # run as a script from benchmarks/
    from scans import incomplete_scan


def run(name: str, box: str, seed: int) -> dict[str, dict]:
    """Accuracy and coverage of the completion of ``name`` with ``box`` removed, with
    completion seed ``seed``, about each of the three centres."""
    case = incomplete_scan(name, box=box, seed=0)
    obs = case["observed"]
    full = np.concatenate([obs, case["removed"]])
    cfg = CompletionConfig(seed=seed)
    # the pipeline's own frame: about the mean, unit scale, turned by the pose
    centre, scale, q = _unit_frame(obs)
    rot, _ = _auto_pose(q, cfg)
    q_f = q @ rot.T
    centres = {"mean": np.zeros(3),
               "true centroid": ((full.mean(axis=0) - centre) / scale) @ rot.T,
               "box centre": ((0.5 * (full.min(axis=0) + full.max(axis=0)) - centre)
                              / scale) @ rot.T}
    out = {}
    for label, c_q in centres.items():
        ps = _one_pass(q_f, c_q, cfg, None, check_star=False)
        pts = (ps.new_q @ rot) * scale + centre
        m = completion_metrics(pts, case["truth"], case["diag"])
        out[label] = {"shift_rel": float(np.linalg.norm(c_q) * scale / case["diag"]),
                      "accuracy_rel": m["accuracy_rel"], "coverage_2pct": m["coverage_2pct"],
                      "points": int(pts.shape[0])}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["bottle:0"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows = {}
    print("| case | seed | mean | true centroid | box centre |\n| --- | --- | --- | --- | --- |")
    for spec in args.cases:
        name, box = spec.split(":")
        try:
            per_seed = {str(s): run(name, box, s) for s in args.seeds}
        except FileNotFoundError as e:
            print(f"{spec}: skipped ({e})")
            continue
        rows[spec] = per_seed
        for s, r in per_seed.items():
            print(f"| {spec} | {s} | " + " | ".join(
                f"{100 * v['accuracy_rel']:.2f} / {100 * v['coverage_2pct']:.1f} % "
                f"(shift {100 * v['shift_rel']:.1f})" for v in r.values()) + " |", flush=True)
    for label in ("mean", "true centroid", "box centre"):
        acc = [r[label]["accuracy_rel"] for p in rows.values() for r in p.values()]
        cov = [r[label]["coverage_2pct"] for p in rows.values() for r in p.values()]
        if acc:
            print(f"{label}: accuracy {100 * np.mean(acc):.2f} %, coverage "
                  f"{100 * np.mean(cov):.1f} % over {len(acc)} runs")
    if args.json:
        write_text(args.json, json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
