"""The main job: complete a generated incomplete cloud end to end (no download needed).

An ellipsoid of 20,000 points loses a cap of its surface (the "scanner" missed it); the
missing region is detected, the CPUN is fitted to the observed points, the hole is filled
at the observed density, and the result is written as a coloured PLY and a PNG.

    bash scripts/demo.sh            # = python samples/demo.py
    python samples/demo.py --epochs 100 --out out/
    python samples/demo.py --preset fast --no-poisson

It also times Open3D Poisson depth 9 (normals, orientation, reconstruction) on the same
cloud and prints the completion's time as a multiple of it, with the CPU model.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.presets import apply_preset, preset_names


def open3d_poisson(points: np.ndarray, depth: int = 9):
    """Open3D's Poisson surface of ``points`` (n, 3), the yardstick: normals estimated
    (radius 2 % of the diagonal, at most 30 neighbours), oriented by a consistent tangent
    plane (k = 15), then the reconstruction at ``depth``, its vertices below the 1 %
    quantile of the density trimmed. Returns the open3d TriangleMesh."""
    o3d = o3d_cpun.import_open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    diag = float(np.linalg.norm(points.max(0) - points.min(0)))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.02 * diag, max_nn=30))
    pcd.orient_normals_consistent_tangent_plane(15)
    mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=depth)
    dens = np.asarray(dens)
    mesh.remove_vertices_by_mask(dens < np.quantile(dens, 0.01))
    return mesh


def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo's "model name", else ``platform.processor()``,
    else the architecture), printed beside the timing."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out"))
    ap.add_argument("--epochs", type=int, default=None, help="default: the preset's")
    ap.add_argument("--network", default="cpun", choices=list(o3d_cpun.config.NETWORKS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--preset", default="default", choices=preset_names())
    ap.add_argument("--no-poisson", action="store_true",
                    help="skip timing Open3D Poisson depth 9 on the same cloud as a yardstick")
    args = ap.parse_args()

    pts, nrm = shapes.ellipsoid(20000, seed=args.seed)
    removed = shapes.cut_cap(pts, direction=[0.6, -0.5, 0.6], angle=np.radians(35))
    o3d = o3d_cpun.import_open3d()
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts[~removed]))
    print(f"input: {len(pcd.points)} observed points, {removed.sum()} removed (ground truth)")

    from tqdm import tqdm
    epochs = args.epochs or apply_preset(args.preset).epochs
    bar = tqdm(total=epochs, desc="fitting", unit="epoch", leave=False, disable=None)

    def progress(epoch, epochs, loss):
        bar.n = epoch
        bar.set_postfix(loss=f"{loss:.2e}")
        bar.refresh()

    t = time.perf_counter()
    res = o3d_cpun.complete(pcd, preset=args.preset, epochs=epochs, network=args.network,
                            seed=args.seed, progress=progress)
    bar.close()
    secs = time.perf_counter() - t
    print(f"completed in {secs:.1f} s: {res.n_completed} points added in "
          f"{len(res.missing_regions)} region(s)")
    if not args.no_poisson:
        t = time.perf_counter()
        open3d_poisson(np.asarray(pcd.points), 9)
        poisson = time.perf_counter() - t
        print(f"yardstick: Open3D Poisson depth 9 (normals, orientation, reconstruction) on the "
              f"same cloud took {poisson:.1f} s; this completion took {secs / poisson:.1f}x that "
              f"({cpu_model()})")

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
