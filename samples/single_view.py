"""One depth camera's view of the YCB mustard bottle, completed on the side it could not see.

Renders one depth view of ../shared/data/scans/ycb_mustard_bottle.ply with Open3D's
raycasting (a pinhole camera, 40 degree field of view, 400 x 400 pixels, three bounding
radii from the middle of the bounding box, 20 degrees above the horizon, z up: the
single-view benchmark's camera), completes the visible points with
``o3d_cpun.complete(visible, viewpoint=extrinsic)`` (the camera's 4 x 4 world -> camera
extrinsic) and writes into the output folder:

- ``single_view_bottle.png``: the visible points (blue-grey), the completed ones (coloured
  by confidence) and the hidden true surface (grey), facing the completed side and in
  profile;
- ``single_view_bottle_completed.ply``: the completed cloud (the visible points, then the
  completed ones, with the fields ``completed`` and ``confidence``);
- ``single_view_bottle_report.json``: the completion's report (``view`` holds the camera,
  the centre estimate and the low-confidence flag).

Skips with a message when the scan is absent. Files are written atomically; the input
mesh is only read.

    python samples/single_view.py [OUT] [--view 0] [--preset fast] [--scans DIR]
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.evaluation.metrics import completion_metrics
from o3d_cpun.io import read_mesh_arrays
from o3d_cpun.presets import preset_names

#: The shared scans folder beside the project root (not copied into the repository).
SCANS = Path(__file__).resolve().parents[2] / "shared" / "data" / "scans"
#: The camera directions (degrees of azimuth, ``--view`` picks one), all 20 degrees up.
AZIMUTHS = (0.0, 120.0, 240.0)
ELEVATION = 20.0
DISTANCE = 3.0                  # the camera's distance from the middle, in bounding radii
FOV_DEG = 40.0
PIXELS = 400


def camera(vertices: np.ndarray, azimuth: float) -> dict:
    """The pinhole camera looking at the bounding box's middle from ``azimuth`` degrees
    (and :data:`ELEVATION` up): ``eye`` (3,), ``extrinsic`` (4, 4) world -> camera
    (Open3D's convention: x right, y down, z forward) and ``intrinsic`` (3, 3)."""
    lo, hi = vertices.min(0), vertices.max(0)
    mid, radius = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
    a, e = math.radians(azimuth), math.radians(ELEVATION)
    d = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    eye = mid + DISTANCE * radius * d
    fwd = -d
    down = np.array([0.0, 0.0, -1.0]) - fwd * (-fwd[2])      # z up in the world
    down /= np.linalg.norm(down)
    rot = np.stack([np.cross(down, fwd), down, fwd])          # rows: right, down, forward
    ext = np.eye(4)
    ext[:3, :3], ext[:3, 3] = rot, -rot @ eye
    f = 0.5 * PIXELS / math.tan(math.radians(FOV_DEG) / 2)
    intr = np.array([[f, 0.0, PIXELS / 2], [0.0, f, PIXELS / 2], [0.0, 0.0, 1.0]])
    return {"eye": eye, "extrinsic": ext, "intrinsic": intr}


def seen_from(scene, eye: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(k,) bool: the points a camera at ``eye`` sees (no triangle of ``scene``, an Open3D
    RaycastingScene, lies before them, within 1e-4 of the points' diagonal)."""
    o3d = o3d_cpun.import_open3d()
    d = points - eye
    dist = np.linalg.norm(d, axis=1)
    rays = np.concatenate([np.tile(eye, (points.shape[0], 1)), d / dist[:, None]], axis=1)
    t = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    diag = float(np.linalg.norm(points.max(0) - points.min(0)))
    return t >= dist - 1e-4 * diag - 1e-6 * dist


def render(vertices: np.ndarray, triangles: np.ndarray, cam: dict, n_points: int,
           n_truth: int, seed: int = 0) -> dict:
    """One depth view of the mesh from ``cam``: ``visible`` (the camera's hits, a seeded
    subsample of at most ``n_points``), ``hidden`` (the points of a dense ``n_truth``
    sample of the mesh the camera does not see), ``truth_all`` (that dense sample) and
    ``diag`` (the mesh's bounding-box diagonal)."""
    o3d = o3d_cpun.import_open3d()
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(vertices.astype(np.float32)),
                        o3d.core.Tensor(triangles.astype(np.uint32)))
    rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        o3d.core.Tensor(cam["intrinsic"]), o3d.core.Tensor(cam["extrinsic"]), PIXELS, PIXELS)
    t = scene.cast_rays(rays)["t_hit"].numpy().ravel()
    r = rays.numpy().reshape(-1, 6).astype(np.float64)
    ok = np.isfinite(t)
    vis = r[ok, :3] + t[ok, None] * r[ok, 3:]
    if vis.shape[0] > n_points:
        rng = np.random.default_rng(seed)
        vis = vis[np.sort(rng.choice(vis.shape[0], n_points, replace=False))]
    dense = shapes.sample_mesh(vertices, triangles, n_truth, seed + 1)
    seen = seen_from(scene, cam["eye"], dense)
    return {"visible": vis, "hidden": dense[~seen], "truth_all": dense,
            "diag": float(np.linalg.norm(vertices.max(0) - vertices.min(0)))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", nargs="?", type=Path, default=Path("out"),
                    help="output folder (default ./out)")
    ap.add_argument("--view", type=int, default=0, choices=(0, 1, 2),
                    help="camera direction: azimuth 0, 120 or 240 degrees")
    ap.add_argument("--preset", default="default", choices=preset_names())
    ap.add_argument("--points", type=int, default=25000, help="visible points kept")
    ap.add_argument("--scans", type=Path, default=SCANS, metavar="DIR",
                    help="folder holding ycb_mustard_bottle.ply (default: %(default)s)")
    args = ap.parse_args(argv)
    source = args.scans / "ycb_mustard_bottle.ply"
    if not source.exists():
        print(f"skipped: {source} is absent (this sample needs ../shared/data/scans)")
        return 0
    out = args.out.resolve()
    if out == source.parent.resolve():
        ap.error(f"{args.out} is the scans folder: write the outputs elsewhere")
    mesh = read_mesh_arrays(source)
    v, tri = mesh.vertices, mesh.triangles
    cam = camera(v, AZIMUTHS[args.view])
    case = render(v, tri, cam, args.points, 200000)
    vis, hidden = case["visible"], case["hidden"]
    print(f"camera at {np.round(cam['eye'], 3).tolist()}: {vis.shape[0]} visible points; "
          f"{100 * hidden.shape[0] / case['truth_all'].shape[0]:.0f} % of the surface hidden")
    res = o3d_cpun.complete(vis, preset=args.preset, viewpoint=cam["extrinsic"])
    view = res.report["view"]
    m = completion_metrics(res.completed_points, hidden, case["diag"])
    print(f"{res.n_completed} points added; centre estimated "
          f"{1000 * view['centre_shift']:.1f} mm behind the visible side's mean "
          f"({view['centre_method']}); {100 * view['unseen_share']:.0f} % of the directions "
          f"unseen; against the hidden truth: accuracy {100 * m['accuracy_rel']:.2f} %, "
          f"completeness {100 * m['completeness_rel']:.2f} % of the diagonal, F "
          f"{m['fscore']:.3f}; low confidence: {view['low_confidence']}")
    out.mkdir(parents=True, exist_ok=True)
    o3d_cpun.write_completed(out / "single_view_bottle_completed.ply", res)
    # azimuth 0 of the preview faces the completed points, 90 shows the depth in profile
    o3d_cpun.save_preview(res, out / "single_view_bottle.png", truth=hidden,
                          title="mustard bottle, one depth view: visible (blue-grey), "
                                "completed (by confidence), hidden truth (grey)",
                          views=((15, 0), (15, 90)))
    write_text(out / "single_view_bottle_report.json",
               json.dumps(res.report.to_dict(), indent=1))
    print(f"wrote {out}/single_view_bottle.png, single_view_bottle_completed.ply, "
          "single_view_bottle_report.json")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
