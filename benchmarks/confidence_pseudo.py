"""Can a pseudo-hole say which confidence rule ranks a cloud's errors?

The confidence estimate adds four terms (``pipeline.error_estimate``); per cloud one
term alone often ranks the true error better than their sum, but which one changes from
cloud to cloud (docs/BENCHMARKS.md, "Confidence"). This probe asks whether the observed
points can tell: for each case it completes the cloud with the defaults, then hides a
pseudo-hole of observed points shaped like the detected holes (``select.pseudo_hole``,
the one ``network="auto"`` scores on when ``--shift`` equals its ``auto_shift``), fits
the same model on the rest, computes the four terms at the hidden directions as the
completion would (second opinion, restart spread, local residual and arc, all from the
visible points; the prediction carried through the rim correction) and each rule's
Spearman rho there against the known radial error. The rule with the best rho on the
pseudo-hole is then scored on the real hole's completed points against their true error
(distance to the removed truth, as benchmarks/confidence.py).

    python benchmarks/confidence_pseudo.py [--cases bottle:0 cone ...] [--seeds 0 1 2]
        [--held-out] [--shift 2] [--json out/confidence_pseudo.json]

Rules are those of benchmarks/confidence_rules.py (``RULES`` names the subset tried) plus
each term alone. Uses the pipeline's internal helpers: it studies a calibration, it is not
an interface. The completion is the default one; only the confidence is studied.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.stats import spearmanr

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.config import CompletionConfig
from o3d_cpun.core.generate import nearest_angle_to
from o3d_cpun.core.pipeline import (ESTIMATE_TERMS, _estimate_terms, _recovered,
                                    _second_opinion, error_terms, local_residual)
from o3d_cpun.core.regressor import RadialRegressor
from o3d_cpun.core.select import hidden_prediction, pseudo_hole, visible_samples

try:
    from benchmarks.confidence import (DEVELOPMENT_CASES, HELD_OUT_CASES, loaded_cases,
                                       true_error)
    from benchmarks.confidence_rules import combinations
except ImportError:
    from confidence import DEVELOPMENT_CASES, HELD_OUT_CASES, loaded_cases, true_error
    from confidence_rules import combinations

#: The rules of confidence_rules.combinations the calibration chooses among (the default
#: first); each term alone is added.
RULES = ("sum (default)", "without the arc", "arc counted twice", "without the spread",
         "without the local residual")


def rule_values(terms: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each rule's combined error (larger: less trusted) from per-point terms."""
    run = {f"term_{k}": v for k, v in terms.items()}
    comb = combinations(run)
    out = {name: comb[name] for name in RULES}
    for k in ESTIMATE_TERMS:
        out[f"{k} alone"] = np.nan_to_num(terms[k], posinf=1e3)
    return out


def rhos(values: dict[str, np.ndarray], err: np.ndarray) -> dict[str, float]:
    """rho of minus each rule's value against ``err`` (-0.5 reads as for a confidence);
    nan where a rule is constant."""
    return {k: (float(spearmanr(-v, err).statistic) if np.ptp(v) > 0 else float("nan"))
            for k, v in values.items()}


def pseudo_terms(res, shift: float = 1.0
                 ) -> tuple[dict[str, np.ndarray] | None, np.ndarray | None, str, int]:
    """The four terms (relative to the frame's diagonal) at a pseudo-hole's directions and
    the radial error of the prediction there, from a refit without the hidden points;
    (None, None, how, 0) when there is no usable pseudo-hole."""
    sph, _, _, _, _, diagonal = _recovered(res)
    cfg = CompletionConfig(**res.report["config"])
    # the completion's own detection, made in this frame (re-centring is off by default)
    hidden, how = pseudo_hole(res.detection, sph.theta, sph.phi, cfg.validation_fraction or 0.1,
                              shift=shift)
    if hidden.sum() < 3 or (~hidden).sum() < cfg.min_points:
        return None, None, how, int(hidden.sum())
    th, ph, r = sph.theta, sph.phi, sph.r
    seen = ~hidden
    model = RadialRegressor(cfg).fit(th[seen], ph[seen], r[seen])
    pred = hidden_prediction(model, th, ph, r, hidden, cfg.rim_correction, cfg.rim_model)
    _, spread = model.predict_with_spread(th[hidden], ph[hidden])
    visible = visible_samples(th, ph, r, seen)
    r_second = _second_opinion(model, visible, cfg).predict(th[hidden], ph[hidden])
    e_local = local_residual(model, visible, th[hidden], ph[hidden])
    nearest = nearest_angle_to(th[seen], ph[seen], th[hidden], ph[hidden])
    d = max(diagonal, 1e-300)
    terms = {k: v / d for k, v in _estimate_terms(pred, r_second, spread, nearest,
                                                   e_local).items()}
    return terms, np.abs(pred - r[hidden]) / d, how, int(hidden.sum())


def run_case(spec: str, case: dict, seed: int, shift: float = 1.0) -> dict:
    t0 = time.perf_counter()
    res = o3d_cpun.complete(case["observed"], seed=seed)
    new = res.completed_points
    if new.shape[0] < 3:
        return {"case": spec, "seed": seed, "points": int(new.shape[0])}
    err = true_error(case, new)
    real = rhos(rule_values(error_terms(res)), err)
    t1 = time.perf_counter()
    terms, perr, how, n_hidden = pseudo_terms(res, shift)
    out = {"case": spec, "seed": seed, "points": int(new.shape[0]), "real": real,
           "pseudo_hole": how, "hidden_points": n_hidden,
           "seconds_completion": t1 - t0}
    if terms is None:
        out.update(pseudo=None, chosen="sum (default)")
    else:
        pseudo = rhos(rule_values(terms), perr)
        finite = {k: v for k, v in pseudo.items() if np.isfinite(v)}
        out.update(pseudo=pseudo, chosen=min(finite, key=finite.get),
                   pseudo_mean_error_rel=float(perr.mean()))
    out["calibrated"] = real[out["chosen"]]
    out["default"] = real["sum (default)"]
    out["seconds_pseudo"] = time.perf_counter() - t1
    return out


def summary(runs: list[dict]) -> str:
    runs = [r for r in runs if "real" in r]
    lines = ["| case | seed | pseudo-hole | chosen rule | rho pseudo-hole, chosen / default "
             "| rho real, default | rho real, calibrated | best rule on the real hole |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in runs:
        p = r["pseudo"] or {}
        best = min(r["real"], key=lambda k: r["real"][k])
        lines.append(
            f"| {r['case']} | {r['seed']} | {r['pseudo_hole']} ({r['hidden_points']}) | "
            f"{r['chosen']} | {p.get(r['chosen'], float('nan')):+.2f} / "
            f"{p.get('sum (default)', float('nan')):+.2f} | {r['default']:+.2f} | "
            f"{r['calibrated']:+.2f} | {best} ({r['real'][best]:+.2f}) |")
    d = np.array([r["default"] for r in runs])
    c = np.array([r["calibrated"] for r in runs])
    lines.append("")
    b = np.array([min(r["real"].values()) for r in runs])
    lines.append(f"default: {int((d <= -0.5).sum())} of {d.size} at rho <= -0.5, mean "
                 f"{d.mean():+.3f}; calibrated: {int((c <= -0.5).sum())} of {c.size}, mean "
                 f"{c.mean():+.3f}; the best rule per run (chosen with the truth): "
                 f"{int((b <= -0.5).sum())} of {b.size}, mean {b.mean():+.3f}")
    arc = [r for r in runs if r["pseudo"]]
    lines.append("arc alone ranks better than the sum: on the pseudo-hole in "
                 f"{sum(r['pseudo']['arc alone'] < r['pseudo']['sum (default)'] for r in arc)}"
                 f" of {len(arc)} runs, on the real hole in "
                 f"{sum(r['real']['arc alone'] < r['real']['sum (default)'] for r in arc)}")
    # does the pseudo-hole's ranking of the rules follow the real hole's?
    agree = [float(spearmanr([r["pseudo"][k] for k in r["real"]],
                             [r["real"][k] for k in r["real"]]).statistic)
             for r in runs if r["pseudo"] and all(np.isfinite(v) for v in r["pseudo"].values())]
    if agree:
        lines.append(f"rank correlation of the rules' rho, pseudo-hole against real hole, "
                     f"mean over {len(agree)} runs: {np.mean(agree):+.2f}")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=None)
    ap.add_argument("--held-out", action="store_true",
                    help="the held-out cases of benchmarks/confidence.py")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--shift", type=float, default=1.0,
                    help="the pseudo-hole is the hole moved by this many of its widths (1: "
                         "beside it, as network='auto' places it; 2: with a hole's width "
                         "of observed surface between them)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    specs = args.cases or (HELD_OUT_CASES if args.held_out else DEVELOPMENT_CASES)
    runs = []
    for spec, case in loaded_cases(specs):
        for seed in args.seeds:
            r = run_case(spec, case, seed, args.shift)
            runs.append(r)
            if "real" in r:
                print(f"{spec} seed {seed}: {r['pseudo_hole']} pseudo-hole, chose "
                      f"{r['chosen']!r}: real rho {r['default']:+.2f} -> "
                      f"{r['calibrated']:+.2f} ({r['seconds_completion']:.0f} + "
                      f"{r['seconds_pseudo']:.0f} s)", flush=True)
    print()
    print(summary(runs))
    if args.json:
        write_text(args.json, json.dumps({"shift": args.shift, "runs": runs}, indent=1))


if __name__ == "__main__":
    main()
