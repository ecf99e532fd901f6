"""The bottle case: the YCB mustard bottle with a box removed, completed at default settings.

50,000 points sampled from ../shared/data/scans/ycb_mustard_bottle.ply, a box-shaped part
removed (box 0 of benchmarks/common.py: 12 % of the surface), completed at default settings.
Prints, as JSON, detection (share of the removed area found, share of the observed area
flagged), accuracy and coverage relative to the bounding-box diagonal, the bit-identity
check, how well the fitted model matches the observed points themselves (mean radial
error), the raw model's radial error in the hole and where the coverage is lost; then
whether the acceptance targets are met. Prints "skipped" without ../shared/data/scans.

    python -m benchmarks.bottle_completion [--box 0] [--epochs N] [--json out.json]
        [--set restarts=8 max_fit_points=2000]   # CompletionConfig overrides
        [--seeds 5]     # completion seeds 0..4 on the same cloud: the seed-to-seed spread
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.evaluation.metrics import completion_metrics, detection_metrics
from o3d_cpun.core.geometry.spherical import nearest_angle_to, unit_directions

from benchmarks.common import SCANS, incomplete_scan, parse_set


def run(box: int = 0, seed: int = 0, figure: str | None = None,
        completion_seed: int | None = None, points: int = 50000, **overrides) -> dict:
    """Complete the bottle (``points`` sampled, box ``box`` removed) with ``overrides``
    of the CompletionConfig; ``seed`` samples the cloud and, unless ``completion_seed`` is
    given, seeds the completion too. Returns the measures as a JSON-serialisable dict."""
    case = incomplete_scan("bottle", box=box, n=points, seed=seed)
    obs = case["observed"]
    t = time.perf_counter()
    res = o3d_cpun.complete(obs, seed=seed if completion_seed is None else completion_seed,
                            **overrides)
    secs = time.perf_counter() - t
    out = {"removed_fraction": case["fraction"], "seconds": secs,
           "points_added": res.n_completed, "regions": len(res.missing_regions),
           **detection_metrics(res, obs, case["removed"]),
           **completion_metrics(res.completed_points, case["truth"], case["diag"]),
           "originals_bit_identical": res.points[:obs.shape[0]].tobytes() == obs.tobytes()}
    if res.model is not None:
        # how well the model fits the points it was given: mean |r_model - r| of the
        # observed points, relative to the diagonal (the fit, not the completion)
        s = res.frame.angles(obs)
        err = np.abs(res.model.predict(s.theta, s.phi) - s.r) * res.report["scale"]
        out["observed_radial_error_rel"] = float(err.mean() / case["diag"])
        out["hole_radial_error"] = hole_radial_error(res, case["truth"], case["diag"])
        out["uncovered"] = uncovered_truth(res, obs, case["truth"], case["diag"])
    if figure:
        o3d_cpun.save_preview(res, figure, title=f"bottle, box {box}: observed (blue), "
                              "completed (orange)", views=((15, -90), (15, 0)))
    return out


def hole_radial_error(res, truth: np.ndarray, diag: float) -> dict:
    """The raw model (before the rim correction) on the removed truth's directions: signed
    median and mean absolute radial error, relative to ``diag``, for each restart and for
    the combined prediction; shows whether the restarts agree about the hole."""
    s = res.frame.angles(truth)
    scale = res.report["scale"]

    def stats(r_pred: np.ndarray) -> dict:
        e = (r_pred - s.r) * scale / diag
        return {"signed_median_rel": float(np.median(e)),
                "mean_abs_rel": float(np.abs(e).mean())}

    return {"combined": stats(res.model.predict(s.theta, s.phi)),
            "restarts": [stats(r) for r in res.model.predict_restarts(s.theta, s.phi)]}


#: Depth bins [degrees] of :func:`uncovered_truth`: the angle from a truth point's direction
#: to the nearest observed direction.
DEPTH_BINS = (0.0, 3.0, 6.0, 10.0, 180.0)


def uncovered_truth(res, observed: np.ndarray, truth: np.ndarray, diag: float) -> dict:
    """Where the coverage is lost: the removed truth split by depth into the hole (the angle
    of each truth point's direction to the nearest observed direction, bins
    :data:`DEPTH_BINS`), with the share of each bin that has no completed point within 2 %
    of ``diag``; and the signed radial offset of the completed surface (the completed point
    whose direction is nearest, minus the truth, relative to ``diag``; negative: inside)
    at the 10th, 50th and 90th percentile, for the uncovered and the covered truth."""
    from scipy.spatial import cKDTree

    new = res.completed_points
    if new.shape[0] == 0:
        return {}
    uncovered = cKDTree(new).query(truth)[0] >= 0.02 * diag
    st, so, sn = (res.frame.angles(x) for x in (truth, observed, new))
    depth = np.degrees(nearest_angle_to(so.theta, so.phi, st.theta, st.phi))
    j = cKDTree(unit_directions(sn.theta, sn.phi)).query(unit_directions(st.theta, st.phi))[1]
    offset = (sn.r[j] - st.r) * res.report["scale"] / diag
    bins = []
    for lo, hi in zip(DEPTH_BINS[:-1], DEPTH_BINS[1:]):
        m = (depth >= lo) & (depth < hi)
        bins.append({"depth_deg": [lo, hi], "truth_points": int(m.sum()),
                     "uncovered_share": float(uncovered[m].mean()) if m.any() else None})

    def pct(x: np.ndarray) -> list | None:
        return [float(v) for v in np.percentile(x, [10, 50, 90])] if x.size else None

    return {"share": float(uncovered.mean()), "by_depth": bins,
            "offset_rel_uncovered_p10_50_90": pct(offset[uncovered]),
            "offset_rel_covered_p10_50_90": pct(offset[~uncovered])}


def seeds(args, kw: dict) -> dict:
    """``--seeds``: the same cloud with completion seeds 0..N-1; prints each and the
    spread, returns the runs and their summary."""
    rows = []
    for cs in range(args.seeds):
        rows.append(run(args.box, args.seed, None, completion_seed=cs, points=args.points,
                        **kw))
        r = rows[-1]
        print(f"completion seed {cs}: accuracy {100 * r['accuracy_rel']:.2f} %, coverage "
              f"{100 * r['coverage_2pct']:.1f} %, found {100 * r['found']:.1f} %, "
              f"{r['seconds']:.1f} s", flush=True)
        if "hole_radial_error" in r:
            h = r["hole_radial_error"]
            per = ", ".join(f"{100 * x['signed_median_rel']:+.2f}/{100 * x['mean_abs_rel']:.2f}"
                            for x in h["restarts"])
            print(f"  raw model in the hole, signed median/mean abs [% diag]: restarts {per}; "
                  f"combined {100 * h['combined']['signed_median_rel']:+.2f}/"
                  f"{100 * h['combined']['mean_abs_rel']:.2f}", flush=True)
    acc = np.array([100 * r["accuracy_rel"] for r in rows])
    cov = np.array([100 * r["coverage_2pct"] for r in rows])
    secs = np.array([r["seconds"] for r in rows])
    met = sum(r["accuracy_rel"] <= 0.01 and r["coverage_2pct"] >= 0.9 for r in rows)
    summary = {"accuracy_mean": float(acc.mean()), "accuracy_std": float(acc.std()),
               "coverage_mean": float(cov.mean()), "seconds_mean": float(secs.mean()),
               "met": int(met), "settings": {k: str(v) for k, v in kw.items()}}
    print(f"over {len(rows)} seeds: accuracy {acc.mean():.2f} +- {acc.std():.2f} %, coverage "
          f"{cov.mean():.1f} %, {secs.mean():.1f} s; accuracy and coverage targets met on "
          f"{met} of {len(rows)}")
    out = {"runs": rows, "summary": summary}
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


def main(argv: list[str] | None = None) -> dict | None:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bottle_completion",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--box", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=None)
    ap.add_argument("--network", default=None, help="CompletionConfig.network")
    ap.add_argument("--figure", default=None, help="a preview PNG of the completion")
    ap.add_argument("--json", default=None, help="write the measures here")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="other CompletionConfig fields, e.g. restarts=8 max_fit_points=2000")
    ap.add_argument("--seeds", type=int, default=0,
                    help="complete the same cloud with completion seeds 0..N-1, summarise")
    ap.add_argument("--points", type=int, default=50000, help="points sampled of the scan")
    args = ap.parse_args(argv)
    kw = {k: v for k, v in (("epochs", args.epochs), ("network", args.network)) if v}
    kw.update(parse_set(args.set))
    if "seed" in kw:
        ap.error("--set may not change seed (use --seed or --seeds)")
    if not SCANS.exists():
        print(f"skipped: {SCANS} is absent (the shared scans beside the project)")
        return None
    if args.seeds:
        return seeds(args, kw)
    out = run(args.box, args.seed, args.figure, points=args.points, **kw)
    print(json.dumps(out, indent=1))
    ok = (out["found"] >= 0.9 and out["false_flag"] < 0.05 and out["accuracy_rel"] <= 0.01
          and out["coverage_2pct"] >= 0.9 and out["originals_bit_identical"])
    out["acceptance_met"] = bool(ok)
    print("acceptance (found >= 90 %, flagged < 5 %, accuracy <= 1 %, coverage >= 90 %,"
          f" bit-identical): {'met' if ok else 'NOT met'}")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
