"""Does the confidence mean something? Spearman correlation between the confidence of the
completed points and their true error (distance to the removed ground-truth surface).

Cases: ``bottle:K`` / ``bunny:K``, a real scan with box K of benchmarks/scans.py removed
(skipped without ../shared), and generated shapes (cone, cylinder, ellipsoid, cuboid, sphere)
with a cap removed. The default six are the cases the confidence was developed on;
``--cases bottle:3 bunny:0 bunny:1 cuboid`` were held out from that; ``bottle:h0`` /
``bunny:h1`` ... use the boxes of ``scans.HELD_OUT_BOXES``, which nothing was tuned on.
Target of the confidence issue: rho <= -0.5.

    python benchmarks/confidence.py [--cases bottle:0 bunny:1 cone ellipsoid] [--epochs N]
        [--modes estimate agreement extrapolation] [--seeds 0 1] [--figure out/confidence.png]
        [--json out/confidence.json] [--terms] [--points out/confidence_points.npz]
        [--set network=spline]      # CompletionConfig overrides for every completion
        [--error-to surface]        # the true error measured to the whole true surface

Each case and seed is completed once, with the first of ``--modes``; the other modes score
the same completed points (their confidence recomputed from the result, as a completion with
that mode would give it, to rounding). Per case, mode and completion seed: rho within the
case; per mode and seed also the rho of all cases' points pooled (does a confidence mean the
same in every cloud?), and per mode the rho between each run's mean confidence and its mean
error (does it rank clouds?). ``--terms`` also scores each term of the default estimate
alone (``pipeline.error_terms``: disagreement with the second model, restart spread, local
fit residual, arc; rho of minus the term against the error, so that -0.5 reads as for a
confidence) and their sum. ``--figure``
draws, for the first seed and mode, each case's error and confidence over the (theta, phi)
of the completion's frame.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import spearmanr

from o3d_cpun.atomic import atomic_path, write_text
from o3d_cpun.config import CompletionConfig, config_fields
from o3d_cpun.core import shapes
from o3d_cpun.core.pipeline import (ESTIMATE_TERMS, complete_points, error_terms,
                                    frame_angles, frame_points, recompute_confidence)

try:
    from benchmarks.protocol import parse_set
    from benchmarks.scans import incomplete_scan, mesh_scene
except ImportError:
    from protocol import parse_set
    from scans import incomplete_scan, mesh_scene


def generated_case(name: str, seed: int = 0):
    pts, _ = shapes.sample_shape(name, 30000, seed)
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
    """``"bottle:0"``, ``"bunny:h1"`` (a real scan with a box removed, benchmarks/scans.py;
    FileNotFoundError without ../shared) or a generated shape's name (:func:`generated_case`)."""
    if ":" not in spec:
        return generated_case(spec)
    name, box = spec.split(":")
    return incomplete_scan(name, box=box)       # "0" or "h0": scans.incomplete_scan reads both


TERMS = ESTIMATE_TERMS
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
    import open3d as o3d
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
    ray = res.points[mask].astype(np.float64) - np.asarray(res.report["centre"])
    ray /= np.maximum(np.linalg.norm(ray, axis=1, keepdims=True), 1e-300)
    n = res.normals[mask]
    n = n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)
    return np.abs(np.sum(ray * n, axis=1))


def observed_gap(res) -> np.ndarray:
    """Each completed point's distance in space to the nearest observed point, (m,),
    relative to the observed points' bounding-box diagonal in the completion's working
    frame, the units of :func:`~o3d_cpun.core.pipeline.error_terms`. Near the rim it is
    the arc ``r * angle`` where the completion meets the observed surface, larger where it
    stands off it (a step at the rim), smaller where another sheet of observed surface
    lies beside it."""
    mask = res.completed_mask
    q = frame_points(res, res.points[~mask])
    diagonal = float(np.linalg.norm(q.max(axis=0) - q.min(axis=0)))
    gap = cKDTree(q).query(frame_points(res, res.points[mask]))[0]
    return gap / max(diagonal, 1e-300)


def term_spearman(terms: dict[str, np.ndarray], err: np.ndarray) -> dict[str, float]:
    """rho of minus each :func:`~o3d_cpun.core.pipeline.error_terms` term (``terms``, of a
    completion) and of minus their sum against the completed points' true error ``err``;
    nan where a term is constant (a single restart has no spread)."""
    out = {}
    for name, t in [*((k, terms[k]) for k in TERMS), ("sum", sum(terms.values()))]:
        t = np.nan_to_num(t, posinf=1e300)
        out[name] = float(spearmanr(-t, err).statistic) if np.ptp(t) > 0 else float("nan")
    return out


def measure(case: dict, modes: list[str], arrays: dict | None = None,
            terms: dict | None = None, points: dict | None = None,
            error_to: str = "removed", **overrides) -> dict[str, dict]:
    """Complete ``case`` once (with ``confidence=modes[0]``) and score each mode's
    confidence of the same completed points (the others recomputed from the result,
    ``pipeline.recompute_confidence``). With ``arrays`` (mode -> dict), also store each
    mode's per-point error, confidence and angles there (for pooling and the figure). With
    ``terms`` (a dict), fill it with :func:`term_spearman` of the completion. With ``points``
    (a dict), fill it with the completed points' true error and first mode's confidence,
    each :func:`~o3d_cpun.core.pipeline.error_terms` term, the :func:`incidence` of the
    ray and the :func:`observed_gap`, per point (``--points``).
    ``error_to``: the true error's reference, :func:`true_error`."""
    # placeholder input normals make the completion return the completed points' normals
    # (the fitted surface's), which :func:`incidence` needs; nothing else depends on them
    normals = (np.tile([0.0, 0.0, 1.0], (case["observed"].shape[0], 1))
               if points is not None else None)
    cfg = CompletionConfig().replace(confidence=modes[0], **overrides)
    # o3d_cpun.complete of an array is complete_points of it, which also takes normals
    res = complete_points(np.asarray(case["observed"]), cfg, normals=normals)
    new = res.completed_points
    if new.shape[0] < 3:
        return {mode: {"points": int(new.shape[0]), "spearman": None} for mode in modes}
    err = true_error(case, new, error_to)
    # beside another reference, the default's rho of the same points, for comparison
    err_removed = true_error(case, new) if error_to != "removed" else None
    obs = case["observed"]
    diag = float(np.linalg.norm(obs.max(0) - obs.min(0)))
    s_new, s_obs = frame_angles(res, new), frame_angles(res, obs)
    per_point = error_terms(res) if terms is not None or points is not None else None
    if terms is not None:
        terms.update(term_spearman(per_point, err))
    if points is not None:
        points.update(err_rel=err / diag, confidence=res.confidence[res.completed_mask],
                      incidence=incidence(res), gap=observed_gap(res),
                      **{f"term_{k}": v for k, v in per_point.items()})
    out = {}
    for mode in modes:
        t = time.perf_counter()
        if mode == modes[0]:
            conf = res.confidence[res.completed_mask]
            secs = {"seconds_confidence": float(res.report["seconds"].get("confidence", 0.0))}
        else:
            conf = recompute_confidence(res, mode)
            # the whole recompute (directions recovered, prediction, neighbours, second
            # model), not comparable with a completion's "confidence" stage
            secs = {"seconds_recompute": time.perf_counter() - t}
        rho = spearmanr(conf, err).statistic
        if arrays is not None:
            arrays[mode].update(err_rel=err / diag, confidence=conf, theta=s_new.theta,
                                phi=s_new.phi, obs_theta=s_obs.theta, obs_phi=s_obs.phi)
        upper = conf >= np.median(conf)
        out[mode] = {
            "points": int(new.shape[0]), "spearman": float(rho),
            "mean_error": float(err.mean()), "mean_error_rel": float(err.mean() / diag),
            "mean_confidence": float(conf.mean()),
            # calibration: what share of the points is in fact within 1 % of the diagonal
            "share_within_1pct": float(np.mean(err < 0.01 * diag)),
            "error_upper_half_rel": float(err[upper].mean() / diag),
            "error_lower_half_rel": float(err[~upper].mean() / diag), **secs}
        if err_removed is not None:
            out[mode].update(spearman_removed=float(spearmanr(conf, err_removed).statistic),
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
    """Error and confidence of the completed points over (phi, theta), one row per case."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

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
    fig.savefig(path, dpi=80)
    plt.close(fig)


def print_terms(terms: dict) -> None:
    """The ``--terms`` table: per case and seed, rho of each term alone and of the sum,
    then per term the runs it meets -0.5 on and its mean rho."""
    names = (*TERMS, "sum")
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=DEVELOPMENT_CASES)
    modes = next(f for f in config_fields() if f.name == "confidence").metadata["choices"]
    ap.add_argument("--modes", nargs="+", default=list(modes), choices=list(modes),
                    help="CompletionConfig.confidence")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0],
                    help="completion seeds (the clouds stay the same)")
    ap.add_argument("--epochs", type=int, default=None)
    ap.add_argument("--figure", default=None, help="PNG of error and confidence maps")
    ap.add_argument("--json", default=None)
    ap.add_argument("--terms", action="store_true",
                    help="also score each term of the default estimate alone")
    ap.add_argument("--points", default=None, metavar="NPZ",
                    help="save each run's per-point true error, confidence, terms, "
                         "incidence and gap (confidence_rules.py reads them)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides (not confidence: see --modes)")
    ap.add_argument("--error-to", default="removed", choices=ERROR_TO,
                    help="the true error is the distance to the removed part of the surface "
                         "(the default, the accuracy metric's) or to the whole surface")
    args = ap.parse_args()
    kw = {"epochs": args.epochs} if args.epochs else {}
    kw.update(parse_set(args.set))
    if "confidence" in kw or "seed" in kw:
        ap.error("--set may not change confidence (use --modes) or seed (use --seeds)")
    out: dict = {"cases": {}, "pooled": {}, "overrides": kw, "error_to": args.error_to}
    arrays: dict = {}
    saved: dict = {}
    for c, case in loaded_cases(args.cases):
        for seed in args.seeds:
            a = {mode: arrays.setdefault((mode, seed), {}).setdefault(c, {})
                 for mode in args.modes}
            terms = {} if args.terms else None
            pts = {} if args.points else None
            for mode, m in measure(case, args.modes, arrays=a, terms=terms, points=pts,
                                   error_to=args.error_to, seed=seed, **kw).items():
                out["cases"].setdefault(c, {}).setdefault(mode, {})[str(seed)] = m
                print(c, mode, seed, json.dumps(m), flush=True)
            if pts:
                saved.update({f"{c}/{seed}/{k}": v for k, v in pts.items()})
            if terms:           # empty where fewer than 3 points were completed
                out.setdefault("terms", {}).setdefault(c, {})[str(seed)] = terms
                print(c, "terms", seed, json.dumps(terms), flush=True)
    print("\n| case | confidence | seed | points | Spearman rho | mean confidence | share within "
          "1 % | mean error, upper / lower half of confidence [% diag] |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- |")
    for c, modes in out["cases"].items():
        for mode, seeds in modes.items():
            for seed, m in seeds.items():
                if m.get("spearman") is None:
                    continue
                rho = f"{m['spearman']:+.2f}"
                if "spearman_removed" in m:     # --error-to surface: beside the default's
                    rho += f" (removed part: {m['spearman_removed']:+.2f})"
                print(f"| {c} | {mode} | {seed} | {m['points']} | {rho} | "
                      f"{m['mean_confidence']:.2f} | {m['share_within_1pct']:.2f} | "
                      f"{100 * m['error_upper_half_rel']:.2f} / "
                      f"{100 * m['error_lower_half_rel']:.2f} |")
    print("\n| confidence | seed | cases with rho <= -0.5 | mean rho | pooled rho |\n"
          "| --- | --- | --- | --- | --- |")
    for (mode, seed), per_case in arrays.items():
        rhos = [out["cases"][c][mode][str(seed)]["spearman"] for c in per_case]
        rhos = [r for r in rhos if r is not None]
        pooled = pooled_spearman(list(per_case.values()))
        out["pooled"].setdefault(mode, {})[str(seed)] = {
            "met": int(sum(r <= -0.5 for r in rhos)), "cases": len(rhos),
            "mean_rho": float(np.mean(rhos)) if rhos else None, "pooled_rho": pooled}
        if rhos:
            print(f"| {mode} | {seed} | {sum(r <= -0.5 for r in rhos)} of {len(rhos)} | "
                  f"{np.mean(rhos):+.2f} | {pooled:+.2f} |")
    # across clouds: does a cloud's mean confidence tell how wrong its completion is?
    for mode in args.modes:
        runs = [(m["mean_confidence"], m["mean_error_rel"]) for c in out["cases"].values()
                for m in c.get(mode, {}).values() if m.get("spearman") is not None]
        if len(runs) >= 3:
            rho = float(spearmanr(*zip(*runs)).statistic)
            out.setdefault("across_clouds", {})[mode] = {"runs": len(runs), "rho": rho}
            print(f"{mode}: rho(mean confidence, mean error) over {len(runs)} runs = {rho:+.2f}")
    if "terms" in out:
        print_terms(out["terms"])
    if args.figure:
        figure(arrays[(args.modes[0], args.seeds[0])], args.figure)
        print(f"figure: {args.figure}")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    if args.points:
        with atomic_path(args.points) as tmp:
            np.savez_compressed(tmp, **saved)
        print(f"per-point arrays: {args.points} ({len(saved)} keys, case/seed/name)")


if __name__ == "__main__":
    main()
