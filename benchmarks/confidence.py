"""Does the estimated error say how wrong a completion is? Per hole: the completed points'
median estimated error (``CompletionResult.estimated_error``) against their measured
median error (the distance to the removed ground-truth surface), and the Spearman rho of
the confidence against the error within the hole.

Cases: ``bottle:K`` / ``bunny:K``, a real scan with box K of benchmarks/common.py removed
(``bottle:hK`` ... for ``common.HELD_OUT_BOXES``; skipped without ../shared/data/scans);
generated shapes (cone, cylinder, ellipsoid, cuboid, sphere) with a 40-degree cap
removed; ``OBJECT/CUT``, an object of benchmarks/hole_surfaces.py with its box removed
(robosuite's meshes, skipped where pip cannot fetch them, and the generated solids). One
removed part per case: the case is the hole. Development cases (the default) and
held-out ones (``--held-out``; nothing was tuned on them) as in those benchmarks.
Targets: the estimated median within 2x of the measured one (both counted as at least
``RESOLUTION`` of the diagonal, the truth sample's own spacing); rho <= -0.5.

    python -m benchmarks.confidence [--held-out] [--cases bottle:0 cone cereal/side]
        [--seeds 0 1] [--json out/confidence.json] [--set FIELD=VALUE]
        [--error-to surface]        # the true error measured to the whole true surface
        [--growth 1.5]              # the estimate's growth exponent for this run
    python -m benchmarks.confidence --plot out/conf_dev.json out/conf_ho.json \\
        --figure docs/calibration.png

Each case and seed is completed once. Prints a JSON line per case and seed, then a table
row: points, estimated and measured median error [% of the diagonal], their ratio, rho,
the share of points within 1 % of the diagonal against the mean confidence (the chance
the confidence claims), what a filter at confidence 0.5 keeps (points, of them within
1 %, of all within 1 %); then per seed the holes within 2x and the runs at rho <= -0.5.
``--plot`` draws the estimated against the measured median of every hole of the given
runs, and the share of points within 1 % of the diagonal per confidence bin (the
confidence's reliability), from their ``--json`` files.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import spearmanr

from o3d_cpun.atomic import atomic_path, write_text
from o3d_cpun.config import CompletionConfig
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.complete import complete_points
from o3d_cpun.optional import require

from benchmarks.common import incomplete_scan, mesh_scene, parse_set
from benchmarks import hole_surfaces


def generated_case(name: str, seed: int = 0, n: int = 30000) -> dict:
    """``n`` points of the generated shape ``name`` with a 40-degree cap removed:
    ``observed``, ``truth`` (a dense sample of the removed cap) and ``surface`` (a dense
    sample of the whole shape)."""
    pts, _ = shapes.sample_shape(name, n, seed)
    cut = shapes.cut_cap(pts, [0.7, -0.5, 0.5], np.radians(40))
    dense, _ = shapes.sample_shape(name, 200000, seed + 1)
    # the cap is taken about the complete cloud's centroid; the same directions select it
    d = dense - pts.mean(0)
    u = np.array([0.7, -0.5, 0.5]) / np.linalg.norm([0.7, -0.5, 0.5])
    keep = (d / np.linalg.norm(d, axis=1, keepdims=True)) @ u >= np.cos(np.radians(40))
    return {"observed": pts[~cut], "truth": dense[keep], "surface": dense}


#: The cases the estimate was developed on, and those held out from that.
DEVELOPMENT_CASES = ["bottle:0", "bottle:1", "bottle:2", "cone", "ellipsoid", "cylinder",
                     *(f"{o}/{c}" for o in hole_surfaces.DEVELOPMENT
                       for c in hole_surfaces.CUTS)]
HELD_OUT_CASES = ["bottle:3", "bunny:0", "bunny:1", "cuboid", "bottle:h0", "bottle:h1",
                  "bunny:h0", "bunny:h1",
                  *(f"{o}/{c}" for o in hole_surfaces.HELD_OUT for c in hole_surfaces.CUTS)]
#: Errors below this share of the diagonal are counted as this (the truth sample's
#: spacing: a point on the true surface lies about this far from the nearest sample).
RESOLUTION = 0.001


def loaded_cases(specs):
    """``(spec, case)`` for each of ``specs`` (:func:`load_case`), printing and skipping
    those whose data is absent."""
    for spec in specs:
        try:
            yield spec, load_case(spec)
        except FileNotFoundError as e:
            print(f"{spec}: skipped ({e})")


def load_case(spec: str) -> dict:
    """``"bottle:0"``, ``"bunny:h1"`` (a real scan with a box removed, benchmarks/common.py;
    FileNotFoundError without ../shared), ``"cereal/side"`` (an object of
    benchmarks/hole_surfaces.py; FileNotFoundError where its mesh is unavailable) or a
    generated shape's name (:func:`generated_case`)."""
    if "/" in spec:
        name, cut = spec.split("/")
        case = hole_surfaces.object_case(name, cut)
        if case is None:
            raise FileNotFoundError(f"the mesh of {name} is unavailable")
        return case
    if ":" not in spec:
        return generated_case(spec)
    name, box = spec.split(":")
    return incomplete_scan(name, box=box)       # "0" or "h0": incomplete_scan reads both


#: ``--error-to``: what a completed point's true error is the distance to.
ERROR_TO = ("removed", "surface")


def true_error(case: dict, points: np.ndarray, error_to: str = "removed") -> np.ndarray:
    """Each point's (n,) distance to the removed part of the true surface (``"removed"``,
    a dense sample of it: the accuracy metric's truth) or to the whole true surface
    (``"surface"``: the mesh, exactly, or the generated shape's dense sample). They
    differ for a completed point that lies on the observed surface, outside the removed
    part (a flagged cell that was not missing, or a direction that also sees another
    sheet of the surface): "removed" counts its distance to the hole, "surface" counts it
    as on the surface."""
    if error_to == "removed":
        return cKDTree(case["truth"]).query(points)[0]
    if error_to != "surface":
        raise ValueError(f"error_to must be one of {ERROR_TO}, not {error_to!r}")
    if "mesh" not in case:
        return cKDTree(case["surface"]).query(points)[0]
    o3d = require("open3d", "open3d", "open3d-cpu")
    scene = mesh_scene(case["mesh"])
    return scene.compute_distance(o3d.core.Tensor(points.astype(np.float32))).numpy().astype(
        np.float64)


#: Confidence bins of the reliability figure.
BINS = np.linspace(0.0, 1.0, 6)


def measure(case: dict, error_to: str = "removed", **overrides) -> dict:
    """Complete ``case`` once (``overrides``: CompletionConfig fields) and score its
    completed points' estimated error and confidence against their :func:`true_error`:
    ``points``, the estimated and measured median error relative to the diagonal (each at
    least :data:`RESOLUTION`) and their ratio, ``spearman`` of the confidence against the
    error (None with fewer than 3 points), the mean confidence, the share within 1 % of
    the diagonal, the mean error of the more and the less confident half, per confidence
    bin (:data:`BINS`) the points and how many lie within 1 %, and the confidence
    stage's seconds."""
    cfg = CompletionConfig(**overrides)
    # o3d_cpun.complete of an array is complete_points of it
    res = complete_points(np.asarray(case["observed"]), cfg)
    new = res.completed_points
    if new.shape[0] < 3:
        return {"points": int(new.shape[0]), "spearman": None}
    err = true_error(case, new, error_to)
    obs = case["observed"]
    diag = float(np.linalg.norm(obs.max(0) - obs.min(0)))
    conf = res.confidence[res.completed_mask]
    est = res.estimated_error[res.completed_mask]
    est_med = max(float(np.median(est)) / diag, RESOLUTION)
    err_med = max(float(np.median(err)) / diag, RESOLUTION)
    within = err < 0.01 * diag
    upper = conf >= np.median(conf)
    b = np.clip(np.digitize(conf, BINS[1:-1]), 0, len(BINS) - 2)
    rho = spearmanr(conf, err).statistic if np.ptp(conf) > 0 else np.nan
    return {"points": int(new.shape[0]),
            "estimated_median_rel": est_med, "measured_median_rel": err_med,
            "ratio": est_med / err_med,
            "spearman": None if not np.isfinite(rho) else float(rho),
            "mean_error_rel": float(err.mean() / diag),
            "mean_confidence": float(conf.mean()),
            "share_within_1pct": float(within.mean()),
            # the documented filter: the points within 1 % that confidence > 0.5 keeps
            "within_1pct": int(within.sum()),
            "within_1pct_kept_at_half": int((within & (conf > 0.5)).sum()),
            "kept_at_half": int((conf > 0.5).sum()),
            "error_upper_half_rel": float(err[upper].mean() / diag),
            # None where every point has the same confidence
            "error_lower_half_rel": (float(err[~upper].mean() / diag) if (~upper).any()
                                     else None),
            "bin_points": np.bincount(b, minlength=len(BINS) - 1).tolist(),
            "bin_within": np.bincount(b, weights=within, minlength=len(BINS) - 1).tolist(),
            "surfaces": [h["surface"] for h in res.report["holes"]],
            "seconds_confidence": float(res.report["seconds"].get("confidence", 0.0))}


def within_2x(m: dict) -> bool:
    """The hole's estimated median error is within a factor of 2 of its measured one."""
    return 0.5 <= m["ratio"] <= 2.0


def figure(runs: list[tuple[str, dict]], path: str) -> None:
    """The calibration figure: per hole of each run (``runs``: (label, the JSON of a run))
    the estimated against the measured median error, and the share of points within 1 %
    of the diagonal per confidence bin against the bin's confidence."""
    mpl = require("matplotlib", "viz", "matplotlib")
    mpl.use("Agg")
    plt = require("matplotlib.pyplot", "viz", "matplotlib")
    fig, (ax, rel) = plt.subplots(1, 2, figsize=(10, 4.4))
    lo, hi = 100 * RESOLUTION / 1.5, 30.0
    line = np.array([lo, hi])
    ax.fill_between(line, line / 2, line * 2, color="0.9", label="within 2x")
    ax.plot(line, line, color="0.5", lw=0.8)
    centres = 0.5 * (BINS[1:] + BINS[:-1])
    rel.plot([0, 1], [0, 1], color="0.5", lw=0.8)
    for (label, run), marker in zip(runs, "os^D"):
        ms = [m for seeds in run["cases"].values() for m in seeds.values()
              if m.get("ratio") is not None]
        x = [100 * m["measured_median_rel"] for m in ms]
        y = [100 * m["estimated_median_rel"] for m in ms]
        inside = sum(within_2x(m) for m in ms)
        ax.scatter(x, y, marker=marker, s=22, label=f"{label}: {inside} of {len(ms)}")
        pts = np.sum([m["bin_points"] for m in ms], axis=0)
        ok = np.sum([m["bin_within"] for m in ms], axis=0)
        has = pts > 0
        rel.plot(centres[has], ok[has] / pts[has], marker=marker, label=label)
        print(f"{label}: {inside} of {len(ms)} holes within 2x; share within 1 % per "
              "confidence bin " + ", ".join(
                  f"{a:.1f}-{b:.1f}: {k / n:.2f} of {int(n)}" if n else f"{a:.1f}-{b:.1f}: -"
                  for a, b, k, n in zip(BINS[:-1], BINS[1:], ok, pts)))
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlim(lo, hi)
    ax.set_ylim(lo, hi)
    ax.set_xlabel("measured median error of the hole [% of diagonal]")
    ax.set_ylabel("estimated median error [% of diagonal]")
    ax.legend(fontsize=8, loc="upper left")
    rel.set_xlabel("confidence (bin centre)")
    rel.set_ylabel("share of points within 1 % of the diagonal")
    rel.set_xlim(0, 1)
    rel.set_ylim(0, 1)
    rel.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=80)
    finally:
        plt.close(fig)


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.confidence",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=None,
                    help="bottle:K, bunny:K, bottle:hK, OBJECT/CUT or a generated shape's name")
    ap.add_argument("--held-out", action="store_true", help="the held-out cases")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0],
                    help="completion seeds (the clouds stay the same)")
    ap.add_argument("--json", default=None, help="write the measures here")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides (not seed: see --seeds)")
    ap.add_argument("--error-to", default="removed", choices=ERROR_TO,
                    help="the true error's reference: the removed part or the whole surface")
    ap.add_argument("--growth", type=float, default=None,
                    help="the estimate's growth exponent (confidence.GROWTH) for this run")
    ap.add_argument("--plot", nargs="+", default=None, metavar="JSON",
                    help="draw --figure from these runs' --json files instead of running")
    ap.add_argument("--figure", default=None, help="PNG of the calibration (with --plot)")
    args = ap.parse_args(argv)
    if args.plot:
        if not args.figure:
            ap.error("--plot needs --figure")
        runs = []
        for p in args.plot:
            with open(p, encoding="utf-8") as f:
                run = json.load(f)
            runs.append((run.get("label", p), run))
        figure(runs, args.figure)
        print(f"figure: {args.figure}")
        return {}
    kw = parse_set(args.set)
    if args.growth is not None:
        from o3d_cpun.core import confidence
        confidence.GROWTH = args.growth
    if "seed" in kw:
        ap.error("--set may not change seed (use --seeds)")
    cases = args.cases or (HELD_OUT_CASES if args.held_out else DEVELOPMENT_CASES)
    from o3d_cpun.core.confidence import GROWTH
    out: dict = {"label": "held out" if args.held_out else "development", "cases": {},
                 "summary": {}, "overrides": kw, "error_to": args.error_to,
                 "growth": GROWTH}
    for c, case in loaded_cases(cases):
        for seed in args.seeds:
            m = measure(case, error_to=args.error_to, seed=seed, **kw)
            out["cases"].setdefault(c, {})[str(seed)] = m
            print(c, seed, json.dumps(m), flush=True)
    print("\n| case | seed | points | surfaces | estimated / measured median [% diag] | ratio |"
          " rho | within 1 % / mean confidence | confidence > 0.5: kept / good kept / good |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for c, seeds in out["cases"].items():
        for seed, m in seeds.items():
            if m.get("ratio") is None:
                continue
            rho = "-" if m["spearman"] is None else f"{m['spearman']:+.2f}"
            print(f"| {c} | {seed} | {m['points']} | {','.join(m['surfaces'])} | "
                  f"{100 * m['estimated_median_rel']:.2f} / "
                  f"{100 * m['measured_median_rel']:.2f} | {m['ratio']:.2f} | {rho} | "
                  f"{m['share_within_1pct']:.2f} / {m['mean_confidence']:.2f} | "
                  f"{m['kept_at_half']} / {m['within_1pct_kept_at_half']} / "
                  f"{m['within_1pct']} |")
    print("\n| seed | holes within 2x | median ratio | runs with rho <= -0.5 | mean rho |\n"
          "| --- | --- | --- | --- | --- |")
    for seed in map(str, args.seeds):
        ms = [s[seed] for s in out["cases"].values() if s[seed].get("ratio") is not None]
        rhos = [m["spearman"] for m in ms if m["spearman"] is not None]
        inside = sum(within_2x(m) for m in ms)
        summ = {"holes": len(ms), "within_2x": inside,
                "median_ratio": float(np.median([m["ratio"] for m in ms])) if ms else None,
                "rho_met": int(sum(r <= -0.5 for r in rhos)), "rho_runs": len(rhos),
                "mean_rho": float(np.mean(rhos)) if rhos else None}
        out["summary"][seed] = summ
        if ms:
            mean_rho = "-" if summ["mean_rho"] is None else f"{summ['mean_rho']:+.2f}"
            print(f"| {seed} | {inside} of {len(ms)} | {summ['median_ratio']:.2f} | "
                  f"{summ['rho_met']} of {len(rhos)} | {mean_rho} |")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
