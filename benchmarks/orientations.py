"""Does the orientation rule of ``pose="auto"`` pick a good frame? Each axis-aligned
orientation of the principal frame that puts the longest axis on z is forced in turn on
the same incomplete bottle and the accuracy is measured.

``pose="auto"`` chooses among the 24 orientations by the clearance of the missing cells
from the poles and the seam (``core/pose.py``); this compares that score with the
accuracy each orientation actually gives.

    python benchmarks/orientations.py [--box 0] [--seed 0] [--json out/orientations.json]
"""

from __future__ import annotations

import argparse
import json
from unittest import mock

import numpy as np

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core import pose
from o3d_cpun.core.metrics import completion_metrics

try:
    from benchmarks.scans import incomplete_scan
except ImportError:
    from scans import incomplete_scan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--box", type=int, default=0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    case = incomplete_scan("bottle", box=args.box, seed=args.seed)
    choose = pose.choose_orientation
    auto = o3d_cpun.complete(case["observed"], seed=args.seed).report["pose"]["orientation"]
    rows = []
    for k, m in enumerate(pose.orientations()):
        if int(np.argmax(np.abs(m[2]))) != 0:
            continue
        forced = lambda dirs, k=k: (k, choose(dirs)[1])  # noqa: E731
        with mock.patch.object(pose, "choose_orientation", forced):
            res = o3d_cpun.complete(case["observed"], seed=args.seed)
        R = np.asarray(res.report["pose"]["rotation"])
        centre_dir = case["removed"].mean(0) - case["observed"].mean(0)
        h = R @ centre_dir
        row = {"orientation": k, "chosen_by_auto": k == auto,
               "clearance_deg": res.report["pose"]["clearance_deg"],
               "input_z_up": bool(R[2, 2] > 0),
               "hole_phi_deg": float(np.degrees(np.arctan2(h[1], h[0]))),
               "accuracy_rel": completion_metrics(res.completed_points, case["truth"],
                                                  case["diag"])["accuracy_rel"]}
        rows.append(row)
        print(f"orientation {k:2d}{' (auto)' if row['chosen_by_auto'] else '       '} "
              f"clearance {row['clearance_deg']:5.1f} deg, bottle "
              f"{'upright   ' if row['input_z_up'] else 'upside down'}, hole at phi "
              f"{row['hole_phi_deg']:6.0f} deg: accuracy {100 * row['accuracy_rel']:.2f} %",
              flush=True)
    if args.json:
        write_text(args.json, json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
