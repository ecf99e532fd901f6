"""How many points a completion adds to each real-scan box, and how good their normals
are, with and without the bending penalty (``bending``).

By default (``fill_surface="model"``) both come from the network's surface, not the
completed one: the points are counted per missing cell from the area of
``model.predict``'s surface (``generate.generate_directions``) and their normals are
that surface's (``generate.surface_frame``), before the residual spline moves the
points. The count is
set against the points sampled in the removed part; each normal against the scan
mesh's at the nearest point of the mesh (the angle ignores the sign). The observed
points are given the mesh's normals, so that the completion computes normals at all.
``fill_surface="completed"`` counts and orients on the completed surface instead.

    python benchmarks/completed_surface.py --json out/completed_surface16.json
    python benchmarks/completed_surface.py --set fill_surface=completed
"""

from __future__ import annotations

import argparse
import json
import platform

import numpy as np

from o3d_cpun import CompletionConfig
from o3d_cpun.atomic import write_text
from o3d_cpun.core.metrics import completion_metrics
from o3d_cpun.core.pipeline import complete_points

try:
    from benchmarks.recipe import parse
    from benchmarks.scans import BOXES, incomplete_scan, mesh_scene
except ImportError:  # run as a script from benchmarks/
    from recipe import parse
    from scans import BOXES, incomplete_scan, mesh_scene


def mesh_normals(scene, points: np.ndarray) -> np.ndarray:
    """(n, 3) unit normal of the triangle nearest each point, in a raycasting scene of
    the mesh (``scans.mesh_scene``)."""
    import open3d as o3d
    ans = scene.compute_closest_points(o3d.core.Tensor(points.astype(np.float32)))
    n = ans["primitive_normals"].numpy().astype(np.float64)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-300)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--objects", nargs="+", default=["bottle", "bunny"])
    ap.add_argument("--bending", nargs="+", type=float, default=[0.0, 1e-3])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--set", default="", help='other CompletionConfig fields for every run, '
                    'e.g. "fill_surface=completed"')
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    extra = parse(args.set)
    rows = []
    for obj in args.objects:
        for box in range(len(BOXES[obj])):
            case = incomplete_scan(obj, box=box, seed=args.seed)
            obs = case["observed"]
            removed = int(case["removed"].shape[0])
            scene = mesh_scene(case["mesh"])
            obs_normals = mesh_normals(scene, obs)
            for b in args.bending:
                cfg = CompletionConfig(**{**extra, "bending": b, "seed": args.seed})
                res = complete_points(obs, cfg, normals=obs_normals)
                pts = res.completed_points
                m = completion_metrics(pts, case["truth"], case["diag"])
                nc = res.normals[res.completed_mask]
                cos = np.abs(np.sum(nc * mesh_normals(scene, pts), axis=1))
                ang = np.degrees(np.arccos(np.clip(cos, 0.0, 1.0)))
                rows.append({"object": obj, "box": box, "bending": b, "removed": removed,
                             "completed": int(res.n_completed),
                             "ratio": res.n_completed / max(removed, 1),
                             "accuracy_rel": m["accuracy_rel"],
                             "coverage_2pct": m["coverage_2pct"],
                             "normal_median_deg": float(np.median(ang)) if ang.size else None,
                             "normal_within_30": float(np.mean(ang <= 30)) if ang.size else None})
                r = rows[-1]
                print(f"{obj} box {box} bending={b:g}: {r['completed']} completed for "
                      f"{removed} removed ({100 * r['ratio']:.0f} %), accuracy "
                      f"{100 * m['accuracy_rel']:.2f} %, normals median "
                      f"{r['normal_median_deg']:.1f} deg, {100 * r['normal_within_30']:.0f} % "
                      "within 30 deg", flush=True)
    print("\ncompleted points (share of the removed count) / median normal error [deg]\n")
    print("| box | removed | " + " | ".join(f"bending={b:g}" for b in args.bending) + " |")
    print("| --- | --- | " + " | ".join("---" for _ in args.bending) + " |")
    for obj in args.objects:
        for box in range(len(BOXES[obj])):
            rs = [r for r in rows if r["object"] == obj and r["box"] == box]
            cells = " | ".join(f"{r['completed']} ({100 * r['ratio']:.0f} %) / "
                               f"{r['normal_median_deg']:.1f}" for r in rs)
            print(f"| {obj} {box} | {rs[0]['removed']} | {cells} |")
    for b in args.bending:
        rs = [r for r in rows if r["bending"] == b]
        print(f"bending={b:g}: mean median normal error "
              f"{np.mean([r['normal_median_deg'] for r in rs]):.1f} deg, mean share within "
              f"30 deg {100 * np.mean([r['normal_within_30'] for r in rs]):.0f} %")
    if args.json:
        write_text(args.json, json.dumps({"machine": platform.platform(), "seed": args.seed,
                                          "set": extra, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
