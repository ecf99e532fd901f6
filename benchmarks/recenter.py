"""The unbiased centre: completion error with and without re-centring.

Cases: the Table-1 cone and cylinder with the 55 % largest-phi part removed (the azimuth
split's extrapolation set) and the bottle with its largest removed box (box 3 of
benchmarks/scans.py); with ``--cases``, also ``bottle-half`` and ``bunny-half``: the real
scans with the half of the bounding box at larger x removed (:data:`HALF_BOX`), a scan
seen from one side, the case the default re-centring is for. Error = mean distance from
the completed points to the removed truth and coverage, relative to the bounding-box
diagonal.

Four settings per case: no re-centring (``recenter_rounds=0``), re-centring forced
(``--rounds`` rounds, ``recenter_min_missing=0``), ``threshold`` (``--rounds`` rounds, only
when the detected regions cover at least the default ``recenter_min_missing`` of the
directions) and the library's defaults (re-centring off, so equal to ``off``).

    python benchmarks/recenter.py [--rounds 2] [--seeds 0 1] [--json out/recenter.json]
        [--cases cone cylinder bottle bottle-half bunny-half]
        [--settings off forced threshold]   # the default: off, forced
    python benchmarks/recenter.py --shares    # detected missing share of every case, fast

``--shares`` prints, for these cases and every real-scan box of benchmarks/scans.py (the
held-out ones too), at each of ``--seeds``, the
share of the directions (solid angle) that the first pass's detection marks missing, which
is what ``recenter_min_missing`` compares with (a one-epoch fit: detection only matters).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core import shapes
from o3d_cpun.core.metrics import completion_metrics

try:
    from benchmarks.scans import incomplete_scan
except ImportError:
    from scans import incomplete_scan


def azimuth_case(shape: str, seed: int):
    pts, _ = shapes.sample_shape(shape, 30000, seed)
    d = pts - pts.mean(0)
    phi = np.arctan2(d[:, 1], d[:, 0])
    order = np.argsort(phi, kind="stable")
    k = int(round(0.45 * pts.shape[0]))
    diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    return {"observed": pts[order[:k]], "truth": pts[order[k:]], "diag": diag}


def missing_share_of(points: np.ndarray) -> float:
    """The detected missing share of a completion's first pass. Detection does not depend
    on the fit, so a one-epoch fit without re-centring or the second-opinion confidence
    reports the same share as a full completion, in a second or two."""
    res = o3d_cpun.complete(points, epochs=1, restarts=1, recenter_rounds=0,
                            confidence="extrapolation")
    return res.report["missing_share"]


def shares(seeds) -> None:
    try:
        from benchmarks.scans import box_names
    except ImportError:
        from scans import box_names
    print("| case | seed | detected missing share |\n| --- | --- | --- |")
    for name in ("cone", "cylinder"):
        for seed in seeds:
            share = missing_share_of(azimuth_case(name, seed)["observed"])
            print(f"| {name} | {seed} | {100 * share:.1f} % |", flush=True)
    skipped = set()
    for obj, b in box_names() + box_names(held_out=True):
        if obj in skipped:
            continue
        for seed in seeds:
            try:
                obs = incomplete_scan(obj, box=b, seed=seed)["observed"]
            except FileNotFoundError as e:
                print(f"{obj} skipped: {e}")
                skipped.add(obj)
                break
            print(f"| {obj} box {b} | {seed} | {100 * missing_share_of(obs):.1f} % |",
                  flush=True)


#: The half of the bounding box removed in the ``-half`` cases (fractions, lo and hi).
HALF_BOX = ((0.5, 0.0, 0.0), (1.0, 1.0, 1.0))
#: The cases of the table, in order; the first three are the default. The real-scan ones
#: (:func:`real_case`) skip when ../shared/data/scans is absent.
CASES = ("cone", "cylinder", "bottle", "bottle-half", "bunny-half")
REAL_CASES = frozenset({"bottle", "bottle-half", "bunny-half"})


def real_case(name: str, seed: int) -> dict:
    """``bottle`` (box 3), ``bottle-half`` or ``bunny-half``."""
    if name == "bottle":
        return incomplete_scan("bottle", box=3, seed=seed)
    return incomplete_scan(name.split("-")[0], box=HALF_BOX, seed=seed)


#: The settings of the table: no re-centring, re-centring forced, re-centring at the
#: default threshold, the library's defaults.
SETTINGS = ("off", "forced", "threshold", "default")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--json", default=None)
    ap.add_argument("--shares", action="store_true",
                    help="only print each case's detected missing share (no fit)")
    ap.add_argument("--settings", nargs="+", default=["off", "forced"],
                    choices=list(SETTINGS),
                    help="which settings to run (default: off forced; 'default' equals "
                         "'off' while re-centring is off by default)")
    ap.add_argument("--cases", nargs="+", default=list(CASES[:3]), choices=list(CASES),
                    help="which cases to run (default: cone cylinder bottle)")
    args = ap.parse_args()
    if args.shares:
        shares(args.seeds)
        return
    every = {"off": {"recenter_rounds": 0},
             "forced": {"recenter_rounds": args.rounds, "recenter_min_missing": 0.0},
             "threshold": {"recenter_rounds": args.rounds},
             "default": {}}
    settings = {k: every[k] for k in args.settings}
    rows = []
    print("| case | seed | setting | missing share | rounds run | centre shift / diag | "
          "accuracy [% diag] | coverage 2 % | seconds |")
    print("| --- " * 9 + "|")
    for name in args.cases:
        for seed in args.seeds:
            if name in REAL_CASES:
                try:
                    case = real_case(name, seed)
                except FileNotFoundError as e:
                    print(f"{name} skipped: {e}")
                    break
            else:
                case = azimuth_case(name, seed)
            for setting, kw in settings.items():
                t = time.perf_counter()
                res = o3d_cpun.complete(case["observed"], seed=seed, **kw)
                secs = time.perf_counter() - t
                m = completion_metrics(res.completed_points, case["truth"], case["diag"])
                shift = np.linalg.norm(np.subtract(res.report["centre"], res.report["mean"]))
                rows.append({"case": name, "seed": seed, "setting": setting, "seconds": secs,
                             "missing_share": res.report["missing_share"],
                             "rounds_run": res.report["recenter_rounds_run"],
                             "shift_rel": float(shift / case["diag"]), **m})
                print(f"| {name} | {seed} | {setting} | "
                      f"{100 * res.report['missing_share']:.1f} % | "
                      f"{res.report['recenter_rounds_run']} | "
                      f"{shift / case['diag']:.3f} | {100 * m['accuracy_rel']:.2f} | "
                      f"{100 * m['coverage_2pct']:.1f} % | {secs:.1f} |", flush=True)
    if args.json:
        write_text(args.json, json.dumps({"rows": rows}, indent=1))


if __name__ == "__main__":
    main()
