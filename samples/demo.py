"""The main job: complete a generated incomplete cloud end to end (no download needed).

An ellipsoid of 20,000 points loses a cap of its surface (the "scanner" missed it); the
missing region is detected, the CPUN is fitted to the observed points, the hole is filled
at the observed density, and the result is written as a coloured PLY and a PNG.

    bash scripts/demo.sh            # = python samples/demo.py
    python samples/demo.py --epochs 500 --out out/
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core import shapes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out"))
    ap.add_argument("--epochs", type=int, default=o3d_cpun.CompletionConfig().epochs)
    ap.add_argument("--network", default="cpun", choices=list(o3d_cpun.config.NETWORKS))
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    pts, nrm = shapes.ellipsoid(20000, seed=args.seed)
    removed = shapes.cut_cap(pts, direction=[0.6, -0.5, 0.6], angle=np.radians(35))
    o3d = o3d_cpun.import_open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[~removed]))
    print(f"input: {len(pcd.points)} observed points, {removed.sum()} removed (ground truth)")

    from tqdm import tqdm
    bar = tqdm(total=args.epochs, desc="fitting", unit="epoch", leave=False, disable=None)

    def progress(epoch, epochs, loss):
        bar.n = epoch
        bar.set_postfix(loss=f"{loss:.2e}")
        bar.refresh()

    t = time.perf_counter()
    res = o3d_cpun.complete(pcd, epochs=args.epochs, network=args.network, seed=args.seed,
                            progress=progress)
    bar.close()
    print(f"completed in {time.perf_counter() - t:.1f} s: {res.n_completed} points added in "
          f"{len(res.missing_regions)} region(s)")

    truth = pts[removed]
    new = res.completed_points
    diag = float(np.linalg.norm(pts.max(0) - pts.min(0)))
    if new.shape[0]:
        acc = cKDTree(truth).query(new)[0].mean() / diag
        cov = np.mean(cKDTree(new).query(truth)[0] < 0.02 * diag)
        print(f"accuracy: mean distance of completed points to the removed truth = "
              f"{100 * acc:.2f} % of the diagonal; {100 * cov:.1f} % of the removed truth has "
              "a completed point within 2 %")
    args.out.mkdir(parents=True, exist_ok=True)
    ply = o3d_cpun.write_completed(args.out / "demo_completed.ply", res)
    png = o3d_cpun.save_preview(res, args.out / "demo_completed.png",
                                title="ellipsoid: observed (blue-grey), completed (coloured by confidence)")
    write_text(args.out / "demo_report.json", json.dumps(res.report.to_dict(), indent=2))
    print(f"wrote {ply}, {png}, {args.out / 'demo_report.json'}")
    fit = res.report["fit"]
    print(json.dumps({k: res.report[k] for k in ("points_in", "points_added", "cells_missing",
                                                  "max_extrapolation_deg", "seconds")}, indent=1))
    print(f"training loss (CMSE, scaled units) {fit['final_loss']:.3e}; "
          f"training MSE of r {fit['train_mse']:.3e}; epochs run {fit['epochs_run']}")


if __name__ == "__main__":
    main()
