"""Does anything observable tell which clouds were completed worst? Across the benchmark
runs, the Spearman correlation of each cloud's true mean error with two per-cloud signals:
the mean confidence of its completed points, and the mean error of the same model on the
pseudo-hole (the observed points hidden beside the hole and predicted by a second fit,
``benchmarks/confidence_pseudo.py``). No completion is run; the two scripts' JSON files
are joined by case and seed. They must come from the same code and machine, so that the
completions are the same; the script stops where the completed point counts differ (a
check that catches most mismatches, not a proof of the same completion). The true error
is relative to the observed diagonal in the input's axes, the pseudo-hole's to the one
in the completion's working frame (the pose turns the box), so each cloud's two values
differ by its own factor near 1:

    python benchmarks/confidence.py --modes estimate --seeds 0 1 2 --json out/conf.json
    python benchmarks/confidence_pseudo.py --seeds 0 1 2 --json out/cpseudo.json
    python benchmarks/cloud_quality.py out/conf.json out/cpseudo.json [more pairs ...]

For a pipeline that completes thousands of scans, a per-cloud signal that ranks the
clouds is what would let it send the worst to a person.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.stats import spearmanr


def load_confidence(path: str, mode: str = "estimate") -> dict[tuple[str, int], dict]:
    """(case, seed) -> the per-run figures of a ``confidence.py --json`` file."""
    with open(path) as f:
        cases = json.load(f)["cases"]
    return {(case, int(seed)): run for case, modes in cases.items()
            for seed, run in modes.get(mode, {}).items() if run.get("spearman") is not None}


def load_pseudo(path: str) -> dict[tuple[str, int], dict]:
    """(case, seed) -> the per-run record of a ``confidence_pseudo.py --json`` file."""
    with open(path) as f:
        runs = json.load(f)["runs"]
    return {(r["case"], int(r["seed"])): r for r in runs
            if r.get("pseudo_mean_error_rel") is not None}


def join(conf: dict, pseudo: dict) -> list[dict]:
    """The runs in both, with the true mean error, the mean confidence and the pseudo-hole
    error; a run whose completed point counts differ is a different completion and stops
    the script."""
    rows = []
    for key in sorted(set(conf) & set(pseudo)):
        c, p = conf[key], pseudo[key]
        if c["points"] != p["points"]:
            raise SystemExit(f"{key}: {c['points']} completed points in the confidence "
                             f"file, {p['points']} in the pseudo-hole file: not the same "
                             "completion (another machine or code?)")
        rows.append({"case": key[0], "seed": key[1], "error": c["mean_error_rel"],
                     "confidence": c["mean_confidence"],
                     "pseudo_error": p["pseudo_mean_error_rel"]})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("files", nargs="+",
                    help="pairs: a confidence.py JSON, then a confidence_pseudo.py JSON")
    args = ap.parse_args()
    if len(args.files) % 2:
        ap.error("give the files in pairs (confidence.py JSON, confidence_pseudo.py JSON)")
    print("| runs | n | rho(mean confidence, error) | rho(pseudo-hole error, error) |")
    print("| --- | --- | --- | --- |")
    for a, b in zip(args.files[::2], args.files[1::2]):
        rows = join(load_confidence(a), load_pseudo(b))
        if len(rows) < 3:
            print(f"| {b} | {len(rows)} | - | - |")
            continue
        err = np.array([r["error"] for r in rows])
        rc = spearmanr([r["confidence"] for r in rows], err).statistic
        rp = spearmanr([r["pseudo_error"] for r in rows], err).statistic
        print(f"| {b} | {len(rows)} | {rc:+.2f} | {rp:+.2f} |")


if __name__ == "__main__":
    main()
