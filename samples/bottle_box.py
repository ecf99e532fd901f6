"""The real-scan task of the paper (section 3.2) on the YCB mustard bottle.

Samples 50,000 points from ../shared/data/scans/ycb_mustard_bottle.ply, removes a box-shaped
part (as the paper's red boxes), detects it, completes it with the CPUN and writes a figure
in the style of Fig. 5 (observed blue, completed orange, the removed truth grey), the
completed PLY and the report. Skips with a message when the scan is absent.

    python samples/bottle_box.py [--box 0] [--epochs 50] [--out out/bottle] [--scans DIR]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.evaluation.metrics import completion_metrics, detection_metrics
from o3d_cpun.io import read_mesh_arrays

#: The shared scans folder beside the project root (not copied into the repository).
SCANS = Path(__file__).resolve().parents[2] / "shared" / "data" / "scans"
#: The removed boxes as fractions (lo, hi) of the sampled points' bounding box, 5 % to 25 %
#: of the surface; box 0 is the acceptance case.
BOXES = [((0.55, 0.0, 0.45), (1.0, 1.0, 0.75)), ((0.0, 0.0, 0.8), (1.0, 1.0, 1.0)),
         ((0.0, 0.6, 0.2), (0.6, 1.0, 0.5)), ((0.5, 0.0, 0.4), (1.0, 1.0, 0.8))]


def incomplete_scan(path: Path, box: int, n: int = 50000, seed: int = 0) -> dict:
    """Sample ``n`` points of the mesh at ``path`` uniformly by area and remove those in
    box ``box`` of :data:`BOXES`. Returns ``observed`` (the points kept), ``removed`` (the
    points cut), ``truth`` (the removed part of a denser sample, ``4 * n`` points over the
    mesh), ``diag`` (the bounding-box diagonal) and ``fraction`` (the removed share of the
    surface)."""
    mesh = read_mesh_arrays(path)
    v, t = mesh.vertices, mesh.triangles
    pts = shapes.sample_mesh(v, t, n, seed)
    lo, hi = pts.min(0), pts.max(0)
    b0, b1 = (lo + np.array(f) * (hi - lo) for f in BOXES[box])
    cut = shapes.cut_box(pts, b0, b1)
    dense = shapes.sample_mesh(v, t, 4 * n, seed + 1)
    return {"observed": pts[~cut], "removed": pts[cut],
            "truth": dense[shapes.cut_box(dense, b0, b1)],
            "diag": float(np.linalg.norm(hi - lo)), "fraction": float(cut.mean())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--box", type=int, default=0, choices=range(len(BOXES)),
                    help="which of the removed boxes (default 0, the acceptance case)")
    ap.add_argument("--epochs", type=int, default=o3d_cpun.CompletionConfig().epochs)
    ap.add_argument("--network", default="cpun", choices=list(o3d_cpun.config.NETWORKS))
    ap.add_argument("--out", type=Path, default=Path("out/bottle"))
    ap.add_argument("--scans", type=Path, default=SCANS, metavar="DIR",
                    help="folder holding ycb_mustard_bottle.ply (default: %(default)s)")
    args = ap.parse_args()
    source = args.scans / "ycb_mustard_bottle.ply"
    if not source.exists():
        print(f"skipped: {source} is absent: this needs ../shared/data/scans")
        return 0
    case = incomplete_scan(source, args.box)
    obs = case["observed"]
    print(f"{obs.shape[0]} observed points; the box removed {100 * case['fraction']:.1f} % "
          "of the surface")
    res = o3d_cpun.complete(obs, epochs=args.epochs, network=args.network)
    m = {**detection_metrics(res, obs, case["removed"]),
         **completion_metrics(res.completed_points, case["truth"], case["diag"])}
    print(f"{res.n_completed} points added in {len(res.missing_regions)} region(s); "
          f"removed area found {100 * m['found']:.1f} %, observed area flagged "
          f"{100 * m['false_flag']:.1f} %; mean distance to the truth "
          f"{100 * m['accuracy_rel']:.2f} % of the diagonal")
    args.out.mkdir(parents=True, exist_ok=True)
    o3d_cpun.write_completed(args.out / "bottle_completed.ply", res)
    o3d_cpun.save_preview(res, args.out / "bottle_fig5.png", truth=case["truth"],
                          title=f"mustard bottle, {args.network.upper()}: observed (blue-grey), "
                          "completed (by confidence), removed truth (grey)",
                          views=((15, -90), (15, 0)))
    write_text(args.out / "report.json", json.dumps(res.report.to_dict(), indent=1))
    print(f"wrote {args.out}/bottle_completed.ply, bottle_fig5.png, report.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
