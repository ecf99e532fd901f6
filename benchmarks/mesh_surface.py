"""The surface in the hole: the mesh of the completed cloud against Open3D Poisson of the
incomplete one, on the real scans with box-shaped parts removed (paper section 3.2).

For each (object, box) of benchmarks/common.py (the YCB mustard bottle and the Stanford
bunny of ../shared/data/scans, 5 % to 25 % of the surface removed), the same incomplete
50,000-point cloud goes to:

- ``cpun-mesh``: ``complete_points`` at the defaults (its seed and ``--epochs``), then
  ``o3d_cpun.mesh.surface.reconstruct_mesh`` of the augmented cloud at ``--depth`` (screened
  Poisson, the normals estimated and turned away from the completion's centre, trimmed to
  the cloud's extent);
- ``o3d-poisson``: Open3D Poisson of the incomplete cloud at ``--depth``, normals estimated
  and oriented as benchmarks/common.py's peer does (hybrid KD-tree search, a consistent
  tangent plane, vertices below the 1 % density quantile trimmed).

Metrics against a dense sample of the true surface inside the removed box, relative to the
bounding-box diagonal: accuracy, the mean distance from the mesh's vertices inside the box
to that sample (none when no vertex is inside); completeness, the mean distance from the
sample to the mesh's nearest vertex. Seconds are the whole method (the completion included).
Prints one line per case and method, then a markdown table with each method's mean and
the machine. Prints "skipped" without ../shared/data/scans.

    python -m benchmarks.mesh_surface [--boxes bottle:0 bunny:2] [--seed 0] [--epochs N]
        [--depth 9] [--points 50000] [--set restarts=2] [--json out/mesh_surface.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.atomic import write_text
from o3d_cpun.errors import CompletionError
from o3d_cpun.mesh.surface import reconstruct_mesh

from benchmarks.common import (SCANS, box_names, incomplete_scan, machine, open3d_poisson,
                               parse_set)

METHODS = ("cpun-mesh", "o3d-poisson")


def parse_box(item: str) -> tuple[str, int | str]:
    """``"bottle:0"`` -> ("bottle", 0); ``"bunny:h1"`` -> ("bunny", "h1") (a held-out box)."""
    known = box_names() + box_names(held_out=True)
    name, _, box = item.partition(":")
    key = (name, int(box) if box.isdigit() else box)
    if key not in known:
        raise ValueError(f"unknown box {item!r}; known: "
                         f"{' '.join(f'{o}:{b}' for o, b in known)}")
    return key


def surface_scores(vertices: np.ndarray, case: dict) -> dict:
    """Accuracy and completeness of a mesh's ``vertices`` against ``case``'s true removed
    surface, in units of the diagonal, and the vertices inside the box."""
    lo, hi = case["box"]
    inside = vertices[np.all((vertices >= lo) & (vertices <= hi), axis=1)]
    truth, diag = case["truth"], case["diag"]
    acc = None
    if inside.shape[0]:
        acc = float(cKDTree(truth).query(inside)[0].mean() / diag)
    comp = (float(cKDTree(vertices).query(truth)[0].mean() / diag)
            if vertices.shape[0] else None)
    return {"accuracy_rel": acc, "completeness_rel": comp,
            "vertices_in_box": int(inside.shape[0]), "vertices": int(vertices.shape[0])}


def run_case(name: str, box: int | str, seed: int, points: int, depth: int,
             overrides: dict) -> dict:
    """Both methods on scan ``name`` with box ``box`` removed; the row of the table."""
    case = incomplete_scan(name, box=box, n=points, seed=seed)
    obs = case["observed"]
    row = {"object": name, "box": box, "removed_fraction": case["fraction"],
           "points_in": int(obs.shape[0]), "methods": {}}
    for method in METHODS:
        t0 = time.perf_counter()
        extra: dict = {}
        if method == "cpun-mesh":
            res = complete_points(obs, CompletionConfig(seed=seed, **overrides))
            t1 = time.perf_counter()
            mesh = reconstruct_mesh(res, depth=depth)
            vertices = mesh.vertices
            lo, hi = case["box"]
            inside = np.all((vertices >= lo) & (vertices <= hi), axis=1)
            extra = {"points_added": res.n_completed, "completion_seconds": t1 - t0,
                     "boundary_edges": mesh.report["boundary_edges"],
                     # the share of the mesh in the hole that the mesh calls completed
                     "completed_share_in_box": (float(mesh.completed[inside].mean())
                                                if inside.any() else None)}
        else:
            vertices, _ = open3d_poisson(obs, depth)
        secs = time.perf_counter() - t0
        m = surface_scores(np.asarray(vertices, dtype=np.float64), case)
        row["methods"][method] = {"seconds": secs, **m, **extra}
        print(f"{name} box {box} ({100 * case['fraction']:.1f} %) {method:11s} "
              f"acc {_pct(m['accuracy_rel'])} %  comp {_pct(m['completeness_rel'])} %  "
              f"{m['vertices_in_box']} vertices in the box  {secs:6.1f} s", flush=True)
    return row


def _pct(x: float | None) -> str:
    return "-" if x is None else f"{100 * x:.2f}"


def _mean(rows: list[dict], method: str, key: str) -> float | None:
    vals = [r["methods"][method][key] for r in rows]
    return None if any(v is None for v in vals) or not vals else float(np.mean(vals))


def table(rows: list[dict]) -> str:
    lines = ["| object | box | removed | method | vertices in box | accuracy [% diag] "
             "| completeness [% diag] | seconds |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        for method, m in r["methods"].items():
            lines.append(f"| {r['object']} | {r['box']} | {100 * r['removed_fraction']:.1f} % "
                         f"| {method} | {m['vertices_in_box']} | {_pct(m['accuracy_rel'])} | "
                         f"{_pct(m['completeness_rel'])} | {m['seconds']:.1f} |")
    for method in METHODS:
        lines.append(f"| mean | {len(rows)} boxes | | {method} | | "
                     f"{_pct(_mean(rows, method, 'accuracy_rel'))} | "
                     f"{_pct(_mean(rows, method, 'completeness_rel'))} | "
                     f"{_mean(rows, method, 'seconds') or 0:.1f} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.mesh_surface",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--boxes", nargs="+", default=None, metavar="OBJECT:BOX",
                    help="cases as object:index (default: every box of benchmarks/common.py)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the sampling and the fit")
    ap.add_argument("--epochs", type=int, default=None, help="the completion's epochs")
    ap.add_argument("--depth", type=int, default=9, help="octree depth of both surfaces")
    ap.add_argument("--points", type=int, default=50000, help="points sampled per scan")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides of the completion (not seed)")
    ap.add_argument("--json", default=None, help="write the rows and the machine here")
    args = ap.parse_args(argv)
    try:
        boxes = [parse_box(b) for b in args.boxes] if args.boxes else box_names()
        overrides = parse_set(args.set)
    except (ValueError, CompletionError) as e:
        ap.error(str(e))
    if "seed" in overrides:
        ap.error("--set may not change seed (use --seed)")
    if args.epochs:
        overrides["epochs"] = args.epochs
    if not SCANS.exists():
        print(f"skipped: {SCANS} is absent (the shared scans beside the project)")
        return 0
    print(f"machine: {machine()}", flush=True)
    rows = [run_case(name, box, args.seed, args.points, args.depth, overrides)
            for name, box in boxes]
    print()
    print(table(rows))
    print(f"\nmachine: {machine()}")
    if args.json:
        out = {"machine": machine(), "points": args.points, "depth": args.depth,
               "seed": args.seed, "overrides": overrides, "rows": rows}
        write_text(args.json, json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
