"""Can a completion learn its own radial bias from a pseudo-hole? (A measurement, not an
option of the library.)

Each real-scan case is completed at default settings. Then, as ``network="auto"`` does,
a pseudo-hole the shape of each detected region is moved onto observed surface beside it
(``select.pseudo_hole``), a model with the same settings is fitted without those points,
and its rim-corrected prediction there (``select.hidden_prediction``) is compared with the
hidden points: the median signed error ``r - prediction`` is the bias, and a line in the
depth into the pseudo-hole (the angle to the nearest visible direction) its trend. Both
are added to the real completion's radii ("const", "linear"), and the accuracy and the
coverage are scored against the removed truth as in ``bottle_completion.py``.

    python benchmarks/pseudo_bias.py [--cases bottle:0 bottle:1] [--seeds 0 1 2]
        [--json out/pseudo_bias.json]

``--seeds`` are completion seeds; the cloud is always sampled with seed 0.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.config import CompletionConfig
from o3d_cpun.core.generate import nearest_angle_to
from o3d_cpun.core.metrics import completion_metrics
from o3d_cpun.core.pipeline import frame_angles
from o3d_cpun.core.regressor import RadialRegressor
from o3d_cpun.core.select import hidden_prediction, pseudo_hole
from o3d_cpun.core.spherical import unit_directions

try:
    from benchmarks.scans import incomplete_scan
except ImportError:  # run as a script from benchmarks/
    from scans import incomplete_scan


def run(name: str, box: str, seed: int) -> dict:
    case = incomplete_scan(name, box=box, seed=0)
    obs, truth, diag = case["observed"], case["truth"], case["diag"]
    res = o3d_cpun.complete(obs, seed=seed)
    out = {"base": completion_metrics(res.completed_points, truth, diag)}
    if res.model is None or res.n_completed == 0:
        return out
    cfg = CompletionConfig(**res.report["config"])
    so = frame_angles(res, obs)
    hidden, how = pseudo_hole(res.detection, so.theta, so.phi, cfg.validation_fraction or 0.1)
    if not hidden.any():
        return out
    seen = ~hidden
    m = RadialRegressor(cfg).fit(so.theta[seen], so.phi[seen], so.r[seen])
    err = so.r[hidden] - hidden_prediction(m, so.theta, so.phi, so.r, hidden,
                                           cfg.rim_correction)
    visible = frame_angles(res, obs[seen])
    depth_h = nearest_angle_to(visible.theta, visible.phi, so.theta[hidden], so.phi[hidden])
    bias = float(np.median(err))
    coef = np.linalg.lstsq(np.stack([np.ones_like(depth_h), depth_h], axis=1), err,
                           rcond=None)[0]
    sg = frame_angles(res, res.completed_points)
    depth_g = nearest_angle_to(so.theta, so.phi, sg.theta, sg.phi)
    scale, rot = res.report["scale"], res.rotation
    centre = np.asarray(res.report["centre"])

    def placed(r: np.ndarray) -> np.ndarray:
        r = np.maximum(r, 0.5 * sg.r)           # as the rim correction: never fold inward
        return (unit_directions(sg.theta, sg.phi) * r[:, None]) @ rot * scale + centre

    out["const"] = completion_metrics(placed(sg.r + bias), truth, diag)
    out["linear"] = completion_metrics(placed(sg.r + coef[0] + coef[1] * depth_g), truth, diag)
    out["pseudo_hole"] = {"how": how, "hidden": int(hidden.sum()),
                          "bias_rel": bias * scale / diag,
                          "slope_rel_per_rad": float(coef[1]) * scale / diag}
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=["bottle:0", "bottle:1", "bottle:2",
                                                    "bottle:3", "bunny:0", "bunny:1"])
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rows: dict = {}
    print("| case | seed | pseudo-hole bias [% diag] | default | const | linear |\n"
          "| --- | --- | --- | --- | --- | --- |")
    for spec in args.cases:
        name, box = spec.split(":")
        for seed in args.seeds:
            try:
                r = run(name, box, seed)
            except FileNotFoundError as e:
                print(f"{spec}: skipped ({e})")
                break
            rows.setdefault(spec, {})[str(seed)] = r
            cells = [f"{100 * r[k]['accuracy_rel']:.2f} / {100 * r[k]['coverage_2pct']:.1f} %"
                     if k in r else "-" for k in ("base", "const", "linear")]
            ph = r.get("pseudo_hole")
            bias = f"{100 * ph['bias_rel']:+.2f} ({ph['how']})" if ph else "-"
            print(f"| {spec} | {seed} | {bias} | " + " | ".join(cells) + " |", flush=True)
    for k in ("base", "const", "linear"):
        acc = [r[k]["accuracy_rel"] for s in rows.values() for r in s.values() if k in r]
        if acc:
            print(f"{k}: mean accuracy {100 * np.mean(acc):.2f} % over {len(acc)} runs")
    if args.json:
        write_text(args.json, json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
