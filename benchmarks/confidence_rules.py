"""Other ways of combining the confidence estimate's four terms, scored offline on the
per-point arrays ``benchmarks/confidence.py --points`` saves (no completion is re-run).

The default estimate adds its four lengths (``pipeline.error_estimate``). Each rule below
ranks the completed points by another combination of the same terms; the score is, per run,
the Spearman rho of minus the combination against the true error (so -0.5 reads as for a
confidence), then the runs at or below -0.5 and the mean rho:

    python benchmarks/confidence.py --modes estimate --seeds 0 1 2 --terms \\
        --points out/confidence_points.npz
    python benchmarks/confidence_rules.py out/confidence_points.npz [more.npz ...]
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy.stats import rankdata, spearmanr

from o3d_cpun.core.pipeline import ESTIMATE_TERMS as TERMS


def load_runs(path: str) -> dict[tuple[str, str], dict[str, np.ndarray]]:
    """(case, seed) -> {"err_rel", "confidence", "term_<name>"} and, in files saved since
    sessions 19 and 20, "incidence" and "gap", from a ``--points`` file."""
    with np.load(path) as d:
        runs: dict = {}
        for key in d.files:
            case, seed, name = key.split("/")
            runs.setdefault((case, seed), {})[name] = d[key]
    return runs


def _share(x: np.ndarray) -> np.ndarray:
    """Each value's rank within the run, as a share in (0, 1]."""
    return rankdata(x) / x.size


def combinations(run: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Each rule's combined error (larger: less trusted) for one run's points. Capped
    predictions (an infinite spread) count as a large finite value."""
    t = {k: np.nan_to_num(run["term_" + k], posinf=1e3) for k in TERMS}
    total = sum(t.values())
    stack = np.stack(list(t.values()))
    out = {
        "sum (default)": total,
        "root sum of squares": np.sqrt((stack ** 2).sum(0)),
        "largest term": stack.max(0),
        "sum of within-run ranks": sum(_share(v) for v in t.values()),
        "product": np.exp(np.log(stack + 1e-3).sum(0)),
        "arc counted twice": total + t["arc"],
        "arc counted half": total - 0.5 * t["arc"],
        "without the arc": total - t["arc"],
        # rim_model="spline" removes the model's misfit at the rim from the completion
        "without the local residual": total - t["local_residual"],
        "without the local residual, arc twice": total - t["local_residual"] + t["arc"],
        # bending (the default since session 17) pulls the restarts to one smooth
        # continuation in the hole, so they can agree where all are wrong
        "without the spread": total - t["spread"],
    }
    if "incidence" in run:      # saved since session 19
        # a radial doubt dr moves a point about |cos| * dr from a locally flat surface
        cos = run["incidence"]
        out.update({"sum x incidence": total * cos,
                    "sum x incidence, at least 0.25": total * np.maximum(cos, 0.25),
                    "sum x incidence, at least 0.5": total * np.maximum(cos, 0.5),
                    "radial terms x incidence, arc as is":
                        (total - t["arc"]) * cos + t["arc"],
                    # the other way round: where the ray grazes, r is steep, and a small
                    # error in direction is a large one in place
                    "sum / incidence, at least 0.25": total / np.maximum(cos, 0.25),
                    "sum / incidence, at least 0.5": total / np.maximum(cos, 0.5)})
    if "gap" in run:            # saved since session 20
        # the distance in space to the nearest observed point: the arc where the
        # completion meets the observed surface, more where it stands off it
        gap = run["gap"]
        out.update({"gap alone": gap,
                    "gap for the arc": total - t["arc"] + gap,
                    "sum + gap": total + gap,
                    "sum + step (gap beyond the arc)": total + np.maximum(gap - t["arc"], 0.0),
                    "gap for the arc, without the local residual":
                        total - t["arc"] - t["local_residual"] + gap})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points", nargs="+", help="files written by confidence.py --points")
    args = ap.parse_args()
    for path in args.points:
        runs = load_runs(path)
        rhos: dict[str, list[float]] = {}
        for run in runs.values():
            for name, e in combinations(run).items():
                rhos.setdefault(name, []).append(float(spearmanr(-e, run["err_rel"]).statistic))
        gaps = [float(np.median(run["gap"] / np.maximum(run["term_arc"], 1e-300)))
                for run in runs.values() if "gap" in run]
        if gaps:
            print(f"\n{path}: the gap over the arc at the median completed point, per run: "
                  f"{min(gaps):.2f} to {max(gaps):.2f}")
        labels = [f"{c} {s}" for c, s in runs]
        print(f"\n{path}: {len(runs)} runs\n\n| rule | rho <= -0.5 | mean rho | "
              + " | ".join(labels) + " |\n|" + " --- |" * (len(labels) + 3))
        for name, v in rhos.items():
            a = np.array(v)
            print(f"| {name} | {int((a <= -0.5).sum())} of {a.size} | {a.mean():+.3f} | "
                  + " | ".join(f"{x:+.2f}" for x in a) + " |")


if __name__ == "__main__":
    main()
