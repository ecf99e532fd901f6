"""Which second opinion should the confidence's disagreement term be measured against?

The default estimate (``confidence="estimate"``) adds ``|r_out - r_sh|``: the completed
radius against a spherical-harmonics fit of the observed points. Since session 14 the
completed radius carries the residual spline (``rim_model="spline"``), the harmonics do
not, so near the rim the term measures the correction rather than doubt. This script
completes each case once with the defaults and scores, on the same completed points,
the estimate with other second opinions:

- ``current``: the default, ``|r_out - r_sh|``;
- ``sh+spline``: the harmonics carried through a residual spline as the completion's (its
  band around the completed directions instead of the missing cells' samples, without
  the cap of ``corrected_radius``; the harmonics alone where it cannot be fitted);
- ``spline``: the thin-plate spline network (``network="spline"``), supported around the
  completed directions;
- ``both``: the mean of the last two;
- ``+correction``: the default plus the size of the rim correction, ``|r_out - r_fit|``;
- and each disagreement alone.

Spearman rho of minus each estimate against the completed points' true error (distance to
the removed truth, as benchmarks/confidence.py); target of the confidence issue: -0.5.

    python benchmarks/confidence_second.py [--cases bottle:0 cone ...] [--seed 0]
        [--json out/confidence_second.json]

Uses the pipeline's internal helpers (``_recovered``, ``_second_opinion``,
``_estimate_terms``): it studies the
estimate's parts, it is not an interface.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
from scipy.stats import spearmanr

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.config import CompletionConfig
from o3d_cpun.core.pipeline import (_estimate_terms, _recovered, _second_opinion,
                                    local_residual)
from o3d_cpun.core.regressor import RadialRegressor
from o3d_cpun.core.rim import SplineFitError, spline_residuals
from o3d_cpun.core.spherical import unit_directions

try:
    from benchmarks.confidence import (DEVELOPMENT_CASES, HELD_OUT_CASES, loaded_cases,
                                       true_error)
except ImportError:
    from confidence import DEVELOPMENT_CASES, HELD_OUT_CASES, loaded_cases, true_error

#: The development cases of benchmarks/confidence.py, then its held-out ones.
CASES = DEVELOPMENT_CASES + HELD_OUT_CASES


def opinions(res) -> dict[str, np.ndarray]:
    """Per completed point, relative to the frame's diagonal: the default terms
    (``term_*``), the other disagreements (``dis_shc``, ``dis_spline``) and the size of
    the rim correction (``correction``)."""
    sph, new, nearest, r_fit, spread, d = _recovered(res)
    cfg = CompletionConfig(**res.report["config"])
    sh = _second_opinion(res.model, sph, cfg)
    # the completed directions stand in for the missing cells' samples the completion used
    targets = unit_directions(new.theta, new.phi)[::3]
    r_sh = sh.predict(new.theta, new.phi)
    try:
        r_shc = r_sh + spline_residuals(sh, sph, targets, new.theta, new.phi, nearest,
                                        math.radians(cfg.rim_correction))
    except SplineFitError:
        r_shc = r_sh
    spl = RadialRegressor(cfg.replace(network="spline")).fit(sph.theta, sph.phi, sph.r,
                                                              support=targets)
    # error_terms(res) would refit the same harmonics; these are its terms from this fit
    terms = _estimate_terms(new.r, r_sh, spread, nearest,
                            local_residual(res.model, sph, new.theta, new.phi))
    out = {f"term_{k}": v / d for k, v in terms.items()}
    out.update(dis_shc=np.abs(new.r - r_shc) / d,
               dis_spline=np.abs(new.r - spl.predict(new.theta, new.phi)) / d,
               correction=np.abs(new.r - r_fit) / d)
    return out


def rules(z: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    rest = z["term_spread"] + z["term_local_residual"] + z["term_arc"]
    return {"current": z["term_disagreement"] + rest, "sh+spline": z["dis_shc"] + rest,
            "spline": z["dis_spline"] + rest,
            "both": 0.5 * (z["dis_shc"] + z["dis_spline"]) + rest,
            "+correction": z["term_disagreement"] + z["correction"] + rest,
            "disagreement alone": z["term_disagreement"],
            "sh+spline alone": z["dis_shc"], "spline alone": z["dis_spline"],
            "correction alone": z["correction"]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=CASES)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    rho: dict[str, dict[str, float]] = {}
    for c, case in loaded_cases(args.cases):
        res = o3d_cpun.complete(case["observed"], seed=args.seed)
        if res.n_completed < 3:
            print(f"{c}: fewer than 3 points completed")
            continue
        obs = case["observed"]
        err = true_error(case, res.completed_points) / float(
            np.linalg.norm(obs.max(0) - obs.min(0)))
        for name, t in rules(opinions(res)).items():
            t = np.nan_to_num(t, nan=1e300, posinf=1e300)
            rho.setdefault(name, {})[c] = float(spearmanr(-t, err).statistic)
        print(c, json.dumps({k: round(v[c], 3) for k, v in rho.items()}), flush=True)
    cases = list(next(iter(rho.values()))) if rho else []
    print("\n| estimate | " + " | ".join(cases) + " | rho <= -0.5 | mean |\n|"
          + " --- |" * (len(cases) + 3))
    for name, per in rho.items():
        v = np.array([per[c] for c in cases])
        print(f"| {name} | " + " | ".join(f"{x:+.2f}" for x in v)
              + f" | {int((v <= -0.5).sum())} of {v.size} | {v.mean():+.3f} |")
    if args.json:
        write_text(args.json, json.dumps({"seed": args.seed, "rho": rho}, indent=1))


if __name__ == "__main__":
    main()
