"""Does the confidence mean something? Spearman correlation between the confidence of the
completed points and their true error (distance to the removed ground-truth surface).

Cases: ``bottle:K`` / ``bunny:K``, a real scan with box K of benchmarks/common.py removed
(skipped without ../shared/data/scans), and generated shapes (cone, cylinder, ellipsoid,
cuboid, sphere) with a cap removed. The default six are the cases the confidence was
developed on; ``--cases bottle:3 bunny:0 bunny:1 cuboid`` were held out from that;
``bottle:h0`` / ``bunny:h1`` ... use the boxes of ``common.HELD_OUT_BOXES``, which nothing
was tuned on. Target: rho <= -0.5.

    python -m benchmarks.confidence [--cases bottle:0 bunny:1 cone ellipsoid] [--epochs N]
        [--seeds 0 1] [--figure out/confidence.png] [--json out/confidence.json]
        [--terms] [--points out/confidence_points.npz]
        [--set network=spline]      # CompletionConfig overrides for every completion
        [--error-to surface]        # the true error measured to the whole true surface

Each case and seed is completed once. Prints, per case and completion seed, a JSON line and
then a table row: rho within the case, the mean confidence, the share of points within 1 %
of the diagonal and the mean error of the more and the less confident half; per seed the
rho of all cases' points pooled (does the confidence mean the same in every cloud?), and
the rho between each run's mean confidence and its mean error (does it rank clouds?).
``--terms`` also scores each term of the estimate alone (``confidence.error_terms``:
disagreement with the second model, restart spread, local fit residual, arc; rho of minus
the term against the error, so that -0.5 reads as for a confidence) and their sum.
``--figure`` draws, for the first seed, each case's error and confidence over the
(theta, phi) of the completion's frame.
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
from o3d_cpun.core.confidence import ESTIMATE_TERMS, error_terms
from o3d_cpun.optional import require

from benchmarks.common import incomplete_scan, mesh_scene, parse_set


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


#: The cases the confidence was developed on, and those held out from that (the docs'
#: "held-out command").
DEVELOPMENT_CASES = ["bottle:0", "bottle:1", "bottle:2", "cone", "ellipsoid", "cylinder"]
HELD_OUT_CASES = ["bottle:3", "bunny:0", "bunny:1", "cuboid", "bottle:h0", "bottle:h1",
                  "bunny:h0", "bunny:h1"]


def loaded_cases(specs):
    """``(spec, case)`` for each of ``specs`` (:func:`load_case`), printing and skipping
    those whose scan is absent."""
    for spec in specs:
        try:
            yield spec, load_case(spec)
        except FileNotFoundError as e:
            print(f"{spec}: skipped ({e})")


def load_case(spec: str) -> dict:
    """``"bottle:0"``, ``"bunny:h1"`` (a real scan with a box removed, benchmarks/common.py;
    FileNotFoundError without ../shared) or a generated shape's name (:func:`generated_case`)."""
    if ":" not in spec:
        return generated_case(spec)
    name, box = spec.split(":")
    return incomplete_scan(name, box=box)       # "0" or "h0": incomplete_scan reads both


#: ``--error-to``: what a completed point's true error is the distance to.
ERROR_TO = ("removed", "surface")


def true_error(case: dict, points: np.ndarray, error_to: str = "removed") -> np.ndarray:
    """Each point's (n,) distance to the removed part of the true surface (``"removed"``,
    a dense sample of it: the accuracy metric's truth) or to the whole true surface
    (``"surface"``: the scan's mesh, exactly, or the generated shape's dense sample). They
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


def incidence(res) -> np.ndarray:
    """|cos| of the angle between each completed point's ray from the completion's centre
    and its normal (the fitted surface's), (m,): a radial error ``dr`` moves a point by
    about ``|cos| * dr`` from a locally flat true surface, so where the ray grazes the
    surface a radial doubt costs little distance. 1 without normals (a completion
    without input normals returns none)."""
    mask = res.completed_mask
    if res.normals is None:
        return np.ones(int(mask.sum()))
    ray = res.points[mask].astype(np.float64) - res.frame.centre
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-300)
    n = res.normals[mask]
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return np.abs(np.sum(ray * n, axis=1))


def observed_gap(res) -> np.ndarray:
    """Each completed point's distance in space to the nearest observed point, (m,),
    relative to the observed points' bounding-box diagonal in the completion's working
    frame, the units of :func:`~o3d_cpun.core.confidence.error_terms`. Near the rim it is
    the arc ``r * angle`` where the completion meets the observed surface, larger where it
    stands off it (a step at the rim), smaller where another sheet of observed surface
    lies beside it."""
    mask = res.completed_mask
    q = res.frame.to_frame(res.points[~mask])
    diagonal = float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))
    gap = cKDTree(q).query(res.frame.to_frame(res.points[mask]))[0]
    return gap / max(diagonal, 1e-300)


def term_spearman(terms: dict[str, np.ndarray], err: np.ndarray) -> dict[str, float]:
    """rho of minus each :func:`~o3d_cpun.core.confidence.error_terms` term (``terms``, of a
    completion) and of minus their sum against the completed points' true error ``err``;
    nan where a term is constant (a single restart has no spread)."""
    out = {}
    for name, t in [*((k, terms[k]) for k in ESTIMATE_TERMS), ("sum", sum(terms.values()))]:
        t = np.nan_to_num(t, posinf=1e300)
        out[name] = float(spearmanr(-t, err).statistic) if np.ptp(t) > 0 else float("nan")
    return out


def measure(case: dict, arrays: dict | None = None, terms: dict | None = None,
            points: dict | None = None, error_to: str = "removed", **overrides) -> dict:
    """Complete ``case`` once (``overrides``: CompletionConfig fields) and score the
    confidence of its completed points against their :func:`true_error` to ``error_to``:
    ``points``, ``spearman`` (None with fewer than 3 points), the mean error (absolute and
    relative to the diagonal), the mean confidence, the share within 1 % of the diagonal,
    the mean error of the upper and lower half of the confidence and the confidence
    stage's seconds. With ``arrays`` (a dict), also store the per-point error, confidence
    and angles there (for pooling and the figure). With ``terms`` (a dict), fill it with
    :func:`term_spearman` of the completion. With ``points`` (a dict), fill it with the
    completed points' true error and confidence, each
    :func:`~o3d_cpun.core.confidence.error_terms` term, the :func:`incidence` of the ray
    and the :func:`observed_gap`, per point (``--points``)."""
    # placeholder input normals make the completion return the completed points' normals
    # (the fitted surface's), which :func:`incidence` needs; nothing else depends on them
    normals = (np.tile([0.0, 0.0, 1.0], (case["observed"].shape[0], 1))
               if points is not None else None)
    cfg = CompletionConfig(**overrides)
    # o3d_cpun.complete of an array is complete_points of it, which also takes normals
    res = complete_points(np.asarray(case["observed"]), cfg, normals=normals)
    new = res.completed_points
    if new.shape[0] < 3:
        return {"points": int(new.shape[0]), "spearman": None}
    err = true_error(case, new, error_to)
    # beside another reference, the default's rho of the same points, for comparison
    err_removed = true_error(case, new) if error_to != "removed" else None
    obs = case["observed"]
    diag = float(np.linalg.norm(obs.max(0) - obs.min(0)))
    s_new, s_obs = res.frame.angles(new), res.frame.angles(obs)
    per_point = error_terms(res) if terms is not None or points is not None else None
    conf = res.confidence[res.completed_mask]
    if terms is not None:
        terms.update(term_spearman(per_point, err))
    if points is not None:
        points.update(err_rel=err / diag, confidence=conf, incidence=incidence(res),
                      gap=observed_gap(res), **{f"term_{k}": v for k, v in per_point.items()})
    if arrays is not None:
        arrays.update(err_rel=err / diag, confidence=conf, theta=s_new.theta, phi=s_new.phi,
                      obs_theta=s_obs.theta, obs_phi=s_obs.phi)
    upper = conf >= np.median(conf)
    out = {"points": int(new.shape[0]), "spearman": float(spearmanr(conf, err).statistic),
           "mean_error": float(err.mean()), "mean_error_rel": float(err.mean() / diag),
           "mean_confidence": float(conf.mean()),
           # calibration: what share of the points is in fact within 1 % of the diagonal
           "share_within_1pct": float(np.mean(err < 0.01 * diag)),
           "error_upper_half_rel": float(err[upper].mean() / diag),
           "error_lower_half_rel": float(err[~upper].mean() / diag),
           "seconds_confidence": float(res.report["seconds"].get("confidence", 0.0))}
    if err_removed is not None:
        out.update(spearman_removed=float(spearmanr(conf, err_removed).statistic),
                   mean_error_removed_rel=float(err_removed.mean() / diag))
    return out


def pooled_spearman(per_case: list[dict]) -> float | None:
    """rho of every case's completed points together, each case weighted equally (a
    seeded subsample of the same size from each)."""
    per_case = [a for a in per_case if a]
    if not per_case:
        return None
    n = min(a["err_rel"].shape[0] for a in per_case)
    rng = np.random.default_rng(0)
    idx = [rng.choice(a["err_rel"].shape[0], size=n, replace=False) for a in per_case]
    conf = np.concatenate([a["confidence"][i] for a, i in zip(per_case, idx)])
    err = np.concatenate([a["err_rel"][i] for a, i in zip(per_case, idx)])
    return float(spearmanr(conf, err).statistic)


def figure(arrays: dict[str, dict], path: str) -> None:
    """Error and confidence of the completed points over (phi, theta), one row per case
    (``arrays``: case -> :func:`measure`'s arrays)."""
    mpl = require("matplotlib", "viz", "matplotlib")
    mpl.use("Agg")
    plt = require("matplotlib.pyplot", "viz", "matplotlib")

    cases = [c for c, a in arrays.items() if a]
    fig, axes = plt.subplots(len(cases), 2, figsize=(11, 3.2 * len(cases)), squeeze=False)
    for row, c in zip(axes, cases):
        a = arrays[c]
        step = max(1, a["obs_theta"].shape[0] // 4000)
        for ax, v, label, cmap in ((row[0], 100 * a["err_rel"], "error [% diag]", "magma"),
                                   (row[1], a["confidence"], "confidence", "viridis")):
            ax.scatter(a["obs_phi"][::step], a["obs_theta"][::step], s=0.5, c="0.8")
            vmax = np.quantile(v, 0.98) if label.startswith("error") else 1.0
            sc = ax.scatter(a["phi"], a["theta"], s=2, c=v, cmap=cmap, vmin=0, vmax=vmax)
            fig.colorbar(sc, ax=ax)
            ax.set_xlim(-np.pi, np.pi)
            ax.set_ylim(np.pi, 0)
            ax.set_title(f"{c}: {label}")
            ax.set_xlabel("phi")
            ax.set_ylabel("theta")
    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=80)
    finally:
        plt.close(fig)


def print_terms(terms: dict) -> None:
    """The ``--terms`` table: per case and seed, rho of each term alone and of the sum,
    then per term the runs it meets -0.5 on and its mean rho."""
    names = (*ESTIMATE_TERMS, "sum")
    print("\n| case | seed | " + " | ".join(names) + " |\n|" + " --- |" * (len(names) + 2))
    runs = [(c, seed, t) for c, seeds in terms.items() for seed, t in seeds.items()]
    for c, seed, t in runs:
        print(f"| {c} | {seed} | " + " | ".join(f"{t[k]:+.2f}" for k in names) + " |")
    cells = []
    for k in names:
        v = np.array([t[k] for _, _, t in runs], dtype=float)
        ok = v[np.isfinite(v)]
        cells.append(f"{int((ok <= -0.5).sum())} of {ok.size}, {ok.mean():+.2f}"
                     if ok.size else "-")
    print("| runs with rho <= -0.5, mean rho | | " + " | ".join(cells) + " |")


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.confidence",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=DEVELOPMENT_CASES,
                    help="bottle:K, bunny:K, bottle:hK or a generated shape's name")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0],
                    help="completion seeds (the clouds stay the same)")
    ap.add_argument("--epochs", type=int, default=None)
    ap.add_argument("--figure", default=None, help="PNG of error and confidence maps")
    ap.add_argument("--json", default=None, help="write the measures here")
    ap.add_argument("--terms", action="store_true",
                    help="also score each term of the estimate alone")
    ap.add_argument("--points", default=None, metavar="NPZ",
                    help="save each run's per-point true error, confidence, terms, "
                         "incidence and gap")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides (not seed: see --seeds)")
    ap.add_argument("--error-to", default="removed", choices=ERROR_TO,
                    help="the true error's reference: the removed part or the whole surface")
    args = ap.parse_args(argv)
    kw = {"epochs": args.epochs} if args.epochs else {}
    kw.update(parse_set(args.set))
    if "seed" in kw:
        ap.error("--set may not change seed (use --seeds)")
    out: dict = {"cases": {}, "pooled": {}, "overrides": kw, "error_to": args.error_to}
    arrays: dict = {}
    saved: dict = {}
    for c, case in loaded_cases(args.cases):
        for seed in args.seeds:
            a = arrays.setdefault(seed, {}).setdefault(c, {})
            terms = {} if args.terms else None
            pts = {} if args.points else None
            m = measure(case, arrays=a, terms=terms, points=pts, error_to=args.error_to,
                        seed=seed, **kw)
            out["cases"].setdefault(c, {})[str(seed)] = m
            print(c, seed, json.dumps(m), flush=True)
            if pts:
                saved.update({f"{c}/{seed}/{k}": v for k, v in pts.items()})
            if terms:           # empty where fewer than 3 points were completed
                out.setdefault("terms", {}).setdefault(c, {})[str(seed)] = terms
                print(c, "terms", seed, json.dumps(terms), flush=True)
    print("\n| case | seed | points | Spearman rho | mean confidence | share within 1 % | "
          "mean error, upper / lower half of confidence [% diag] |\n"
          "| --- | --- | --- | --- | --- | --- | --- |")
    for c, seeds in out["cases"].items():
        for seed, m in seeds.items():
            if m.get("spearman") is None:
                continue
            rho = f"{m['spearman']:+.2f}"
            if "spearman_removed" in m:     # --error-to surface: beside the default's
                rho += f" (removed part: {m['spearman_removed']:+.2f})"
            print(f"| {c} | {seed} | {m['points']} | {rho} | {m['mean_confidence']:.2f} | "
                  f"{m['share_within_1pct']:.2f} | {100 * m['error_upper_half_rel']:.2f} / "
                  f"{100 * m['error_lower_half_rel']:.2f} |")
    print("\n| seed | cases with rho <= -0.5 | mean rho | pooled rho |\n"
          "| --- | --- | --- | --- |")
    for seed, per_case in arrays.items():
        rhos = [out["cases"][c][str(seed)]["spearman"] for c in per_case]
        rhos = [r for r in rhos if r is not None]
        pooled = pooled_spearman(list(per_case.values()))
        out["pooled"][str(seed)] = {
            "met": int(sum(r <= -0.5 for r in rhos)), "cases": len(rhos),
            "mean_rho": float(np.mean(rhos)) if rhos else None, "pooled_rho": pooled}
        if rhos:
            print(f"| {seed} | {sum(r <= -0.5 for r in rhos)} of {len(rhos)} | "
                  f"{np.mean(rhos):+.2f} | {pooled:+.2f} |")
    # across clouds: does a cloud's mean confidence tell how wrong its completion is?
    runs = [(m["mean_confidence"], m["mean_error_rel"]) for c in out["cases"].values()
            for m in c.values() if m.get("spearman") is not None]
    if len(runs) >= 3:
        rho = float(spearmanr(*zip(*runs)).statistic)
        out["across_clouds"] = {"runs": len(runs), "rho": rho}
        print(f"rho(mean confidence, mean error) over {len(runs)} runs = {rho:+.2f}")
    if "terms" in out:
        print_terms(out["terms"])
    if args.figure and arrays:
        figure(arrays[args.seeds[0]], args.figure)
        print(f"figure: {args.figure}")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    if args.points:
        with atomic_path(args.points) as tmp:
            np.savez_compressed(tmp, **saved)
        print(f"per-point arrays: {args.points} ({len(saved)} keys, case/seed/name)")
    return out


if __name__ == "__main__":
    main()
