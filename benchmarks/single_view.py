"""One camera's view: complete the side a depth camera could not see.

For each object (the shared scans, the bottle and the bunny, and two generated meshes, an
ellipsoid of semi-axes 0.6 x 0.4 x 0.3 and a closed cylinder of radius 0.5 and height 1,
each tilted so that their axes are off the cameras' circle)
and each camera direction (azimuth 0, 120, 240 degrees, 20 degrees above the horizon;
``--views`` picks), Open3D's raycasting renders one depth view: a pinhole camera
(40 degree field of view, 400 x 400 pixels) three bounding radii from the middle of the
bounding box, looking at it, z up. Its hits are the visible points (a seeded subsample of
at most ``--points``, noise-free). The hidden truth is a dense sample of the mesh
(``--truth`` points) less the points the camera sees (a ray from the camera reaches the
sample point before any other triangle, within 1e-4 of the diagonal).

Methods, each on the same visible points:

- ``cpun``, ``spline`` (and any other ``network``): ``o3d_cpun.complete(visible,
  viewpoint=extrinsic, network=...)``, the camera's 4 x 4 world -> camera extrinsic; the
  completed points are the prediction. ``cpun-centroid`` etc. run the same without the
  viewpoint (about the visible side's mean), to measure what the viewpoint brings.
- ``o3d-poisson-9``: Open3D's Poisson reconstruction at depth 9
  (:func:`benchmarks.common.open3d_poisson`, normals estimated and oriented by a consistent
  tangent plane, 1 % density quantile trimmed); the prediction is its surface sampled
  uniformly at the visible points' density (points per unit of visible area), keeping the
  points farther than tau from every visible point (the part not within the visible
  surface).

Scores against the hidden truth, tau = 1 % of the true mesh's bounding-box diagonal:
accuracy (mean distance prediction -> truth), completeness (truth -> prediction), F-score
at tau, seconds. For the completions also the report's ``view`` fields: the centre's
distance from the true mesh's centre of volume (% of the diagonal), and the low-confidence
flag (``report["view"]["low_confidence"]``, see docs/RESULTS.md) with whether the view
beats Poisson's F. Prints one line per view and method, then a markdown table, the mean F
per method, and the machine; ``--json`` writes every row. Prints "skipped" for the
scans without ../shared/data/scans (the generated shapes still run).

    python -m benchmarks.single_view [--objects bottle bunny ellipsoid cylinder]
        [--views 0 1 2] [--held-out] [--methods cpun spline o3d-poisson-9]
        [--points 25000] [--centre normals] [--set epochs=300] [--json out/single_view.json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.evaluation.metrics import completion_metrics
from o3d_cpun.core.geometry.view import CENTRE_METHODS
from o3d_cpun.optional import require

from benchmarks.common import FILES, SCANS, load_mesh, machine, open3d_poisson, parse_set

#: The objects: the shared scans and two generated meshes.
OBJECTS = ("bottle", "bunny", "ellipsoid", "cylinder")
#: Camera azimuths (degrees) of the development views, all at ``ELEVATION`` degrees above
#: the horizon; the held-out views (``--held-out``) lie between them, no estimate or
#: threshold was chosen on them.
AZIMUTHS = (0.0, 120.0, 240.0)
HELD_OUT_AZIMUTHS = (60.0, 180.0, 300.0)
ELEVATION = 20.0
#: The camera's distance from the bounding box's middle, in bounding radii.
DISTANCE = 3.0
FOV_DEG = 40.0
PIXELS = 400
PEERS = ("o3d-poisson-9",)
METHODS = ("cpun", "spline", "o3d-poisson-9")


def _turn(ax: int, deg: float) -> np.ndarray:
    """The rotation (3, 3) by ``deg`` degrees about axis ``ax``."""
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    i, j = [k for k in range(3) if k != ax]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


#: The generated shapes' fixed tilts (their symmetry axes off the cameras' circle, so that
#: no two views see the same thing).
TILTS = {"ellipsoid": _turn(0, 35.0) @ _turn(2, 30.0), "cylinder": _turn(2, 25.0) @ _turn(1, 70.0)}


def generated_mesh(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices, triangles) of a generated shape, turned by :data:`TILTS`:
    ``"ellipsoid"`` (semi-axes 0.6, 0.4, 0.3, from Open3D's sphere) or ``"cylinder"``
    (radius 0.5, height 1, closed)."""
    o3d = require("open3d", "open3d", "open3d-cpu")
    if name == "ellipsoid":
        m = o3d.geometry.TriangleMesh.create_sphere(radius=1.0, resolution=60)
        v = np.asarray(m.vertices) * np.array([0.6, 0.4, 0.3])
    elif name == "cylinder":
        m = o3d.geometry.TriangleMesh.create_cylinder(radius=0.5, height=1.0, resolution=120,
                                                      split=20)
        v = np.asarray(m.vertices)
    else:
        raise ValueError(f"unknown generated shape {name!r}")
    return v @ TILTS[name].T, np.asarray(m.triangles)


def object_mesh(name: str) -> tuple[np.ndarray, np.ndarray]:
    """The mesh of an object of :data:`OBJECTS` (FileNotFoundError for an absent scan)."""
    return load_mesh(name) if name in FILES else generated_mesh(name)


def camera(mesh, azimuth: float, elevation: float = ELEVATION) -> dict:
    """The pinhole camera looking at the mesh's bounding-box middle from ``azimuth``,
    ``elevation`` (degrees): ``eye`` (3,), ``extrinsic`` (4, 4) world -> camera
    (Open3D's convention: x right, y down, z forward), ``intrinsic`` (3, 3)."""
    v = np.asarray(mesh[0], dtype=np.float64)
    lo, hi = v.min(0), v.max(0)
    mid, radius = 0.5 * (lo + hi), 0.5 * float(np.linalg.norm(hi - lo))
    a, e = math.radians(azimuth), math.radians(elevation)
    d = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    eye = mid + DISTANCE * radius * d
    fwd = -d
    down = np.array([0.0, 0.0, -1.0]) - fwd * (-fwd[2])
    down /= np.linalg.norm(down)
    right = np.cross(down, fwd)
    rot = np.stack([right, down, fwd])
    ext = np.eye(4)
    ext[:3, :3], ext[:3, 3] = rot, -rot @ eye
    f = 0.5 * PIXELS / math.tan(math.radians(FOV_DEG) / 2)
    intr = np.array([[f, 0.0, PIXELS / 2], [0.0, f, PIXELS / 2], [0.0, 0.0, 1.0]])
    return {"eye": eye, "extrinsic": ext, "intrinsic": intr}


def render(mesh, cam: dict, n_points: int, n_truth: int, seed: int = 0) -> dict:
    """One depth view of ``mesh`` from ``cam``: ``visible`` (at most ``n_points`` hits, a
    seeded subsample), ``hidden`` (the dense sample's points the camera does not see),
    ``truth_all`` (the dense sample), ``visible_area`` (the area the camera sees) and
    ``diag`` (the mesh's bounding-box diagonal)."""
    o3d = require("open3d", "open3d", "open3d-cpu")
    from benchmarks.common import mesh_scene
    from benchmarks.real_scans import mesh_area
    scene = mesh_scene(mesh)
    rays = o3d.t.geometry.RaycastingScene.create_rays_pinhole(
        o3d.core.Tensor(cam["intrinsic"]), o3d.core.Tensor(cam["extrinsic"]),
        PIXELS, PIXELS)
    hit = scene.cast_rays(rays)
    t = hit["t_hit"].numpy().ravel()
    r = rays.numpy().reshape(-1, 6).astype(np.float64)
    ok = np.isfinite(t)
    vis = r[ok, :3] + t[ok, None] * r[ok, 3:]
    rng = np.random.default_rng(seed)
    if vis.shape[0] > n_points:
        vis = vis[np.sort(rng.choice(vis.shape[0], n_points, replace=False))]
    v, tri = mesh
    dense = shapes.sample_mesh(v, tri, n_truth, seed + 1)
    seen = seen_from(scene, cam["eye"], dense)
    lo, hi = np.asarray(v).min(0), np.asarray(v).max(0)
    return {"visible": vis, "hidden": dense[~seen], "truth_all": dense,
            "visible_area": mesh_area(np.asarray(v, np.float64), np.asarray(tri)) * seen.mean(),
            "diag": float(np.linalg.norm(hi - lo)), "hit_pixels": int(ok.sum())}


def seen_from(scene, eye: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(k,) bool: the points a camera at ``eye`` sees (no triangle before them)."""
    o3d = require("open3d", "open3d", "open3d-cpu")
    d = points - eye
    dist = np.linalg.norm(d, axis=1)
    rays = np.concatenate([np.tile(eye, (points.shape[0], 1)), d / dist[:, None]], axis=1)
    t = scene.cast_rays(o3d.core.Tensor(rays.astype(np.float32)))["t_hit"].numpy()
    diag = float(np.linalg.norm(points.max(0) - points.min(0)))
    return t >= dist - 1e-4 * diag - 1e-6 * dist


def volume_centre(mesh) -> np.ndarray:
    """The centre of volume of a closed mesh (signed tetrahedra about the origin)."""
    v, t = np.asarray(mesh[0], np.float64), np.asarray(mesh[1])
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    vol = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    if abs(vol.sum()) < 1e-12:
        return v.mean(0)
    return ((a + b + c) / 4.0 * vol[:, None]).sum(0) / vol.sum()


def poisson_prediction(visible: np.ndarray, area: float, tau: float, seed: int) -> np.ndarray:
    """Open3D Poisson depth 9 of the visible points, sampled at their density, less the
    part within ``tau`` of them."""
    from scipy.spatial import cKDTree

    from benchmarks.real_scans import mesh_area
    mv, mt = open3d_poisson(visible, 9)
    density = visible.shape[0] / max(area, 1e-300)
    n = int(min(max(density * mesh_area(mv, mt), 1), 2_000_000))
    p = shapes.sample_mesh(mv, mt, n, seed + 2)
    d, _ = cKDTree(visible).query(p)
    return p[d > tau]


def run_view(name: str, view: int, methods, points: int = 25000, truth: int = 200000,
             seed: int = 0, centre: str | None = None, held_out: bool = False,
             **overrides) -> dict:
    """Every method on one view of ``name`` (an index into :data:`AZIMUTHS`, or into
    :data:`HELD_OUT_AZIMUTHS` with ``held_out``); the row of metrics."""
    mesh = object_mesh(name)
    azimuths = HELD_OUT_AZIMUTHS if held_out else AZIMUTHS
    cam = camera(mesh, azimuths[view])
    case = render(mesh, cam, points, truth, seed)
    vis, hidden, diag = case["visible"], case["hidden"], case["diag"]
    tau = 0.01 * diag
    true_centre = volume_centre(mesh)
    row = {"object": name, "view": f"h{view}" if held_out else view,
           "azimuth": azimuths[view],
           "visible_points": int(vis.shape[0]), "hidden_points": int(hidden.shape[0]),
           "hidden_share": float(hidden.shape[0] / case["truth_all"].shape[0]),
           "methods": {}}
    for method in methods:
        t0 = time.perf_counter()
        extra: dict = {}
        if method in PEERS:
            pred = poisson_prediction(vis, case["visible_area"], tau, seed)
        else:
            network, _, variant = method.partition("-")
            kw = dict(overrides)
            if variant not in ("", "centroid"):
                raise ValueError(f"unknown method {method!r}")
            if variant != "centroid":
                kw["viewpoint"] = cam["extrinsic"]
            if centre is not None and variant != "centroid":
                from o3d_cpun.core.geometry import view as view_mod
                view_mod.CENTRE_METHOD = centre
            res = o3d_cpun.complete(vis, network=network, seed=seed, **kw)
            pred = res.completed_points
            rep = res.report
            vrep = rep.get("view") or {}
            extra = {"centre_error_rel": float(np.linalg.norm(
                         np.asarray(rep["centre"]) - true_centre) / diag),
                     "low_confidence": vrep.get("low_confidence"),
                     "median_confidence": vrep.get("median_confidence"),
                     "mean_confidence": float(res.confidence[res.completed_mask].mean())
                     if res.n_completed else 0.0,
                     # the completion's own median error estimate and the measured one
                     "estimated_median_rel": float(np.median(
                         res.estimated_error[res.completed_mask]) / diag)
                     if res.n_completed else None,
                     "measured_median_rel": float(np.median(
                         cKDTree(hidden).query(pred)[0]) / diag) if res.n_completed else None,
                     "missing_share": rep["missing_share"],
                     "max_extrapolation_deg": rep["max_extrapolation_deg"]}
        secs = time.perf_counter() - t0
        m = completion_metrics(pred, hidden, diag, tau=0.01)
        row["methods"][method] = {"seconds": secs, **m, **extra}
        flag = ""
        if "low_confidence" in extra:
            flag = (f"  centre {100 * extra['centre_error_rel']:.1f} %  conf "
                    f"{extra['mean_confidence']:.2f}  low {extra['low_confidence']}")
            if extra["estimated_median_rel"] is not None:
                flag += (f"  median error estimated {100 * extra['estimated_median_rel']:.2f}"
                         f" / measured {100 * extra['measured_median_rel']:.2f} %")
        print(f"{name} view {row['view']} {method:16s} acc {100 * m['accuracy_rel']:.2f} %  comp "
              f"{100 * m['completeness_rel']:.2f} %  F {m['fscore']:.3f}  n {m['n_predicted']}"
              f"  {secs:6.1f} s{flag}", flush=True)
    return row


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.single_view",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=list(OBJECTS), choices=list(OBJECTS))
    ap.add_argument("--views", nargs="+", type=int, default=list(range(len(AZIMUTHS))),
                    choices=range(len(AZIMUTHS)))
    ap.add_argument("--methods", nargs="+", default=list(METHODS))
    ap.add_argument("--points", type=int, default=25000, help="visible points kept per view")
    ap.add_argument("--truth", type=int, default=200000, help="dense truth sample per mesh")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--held-out", action="store_true",
                    help="the held-out camera azimuths (60, 180, 300 degrees)")
    ap.add_argument("--centre", default=None, choices=CENTRE_METHODS,
                    help="the centre estimate of the viewpoint completions (default: the "
                         "library's, core/geometry/view.py CENTRE_METHOD)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides for the completions (not network)")
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    kw = parse_set(args.set)
    if "network" in kw or "seed" in kw:
        ap.error("--set may not change network (use --methods) or seed (use --seed)")
    rows = []
    t_all = time.perf_counter()
    for name in args.objects:
        if name in FILES and not SCANS.exists():
            print(f"skipped {name}: {SCANS} is absent (the shared scans beside the project)")
            continue
        for view in args.views:
            rows.append(run_view(name, view, args.methods, args.points, args.truth,
                                 args.seed, args.centre, args.held_out, **kw))
    print("\n| object | view | hidden | method | accuracy [% diag] | completeness [% diag] "
          "| F-score (tau 1 %) | low confidence | seconds |\n"
          "| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for row in rows:
        for method, m in row["methods"].items():
            low = m.get("low_confidence")
            print(f"| {row['object']} | {row['view']} | {100 * row['hidden_share']:.0f} % | "
                  f"{method} | {100 * m['accuracy_rel']:.2f} | {100 * m['completeness_rel']:.2f}"
                  f" | {m['fscore']:.3f} | {'' if low is None else ('yes' if low else 'no')} | "
                  f"{m['seconds']:.1f} |")
    if rows:
        print()
        for method in args.methods:
            fs = [r["methods"][method]["fscore"] for r in rows if method in r["methods"]]
            print(f"mean F {method}: {np.mean(fs):.3f} over {len(fs)} views")
        peer = "o3d-poisson-9"
        for method in args.methods:
            if method == peer or peer not in args.methods:
                continue
            bad = [f"{r['object']} {r['view']}" for r in rows
                   if r["methods"][method]["fscore"] <= r["methods"][peer]["fscore"]
                   and not r["methods"][method].get("low_confidence")]
            print(f"{method}: views not above Poisson and not flagged: {bad or 'none'}")
    print(f"machine: {machine()}; {time.perf_counter() - t_all:.0f} s in all")
    if args.json:
        out = {"machine": machine(), "points": args.points, "overrides": kw, "rows": rows}
        write_text(args.json, json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
