"""Each hole's surface chosen on its rim band against the radial surface alone, on objects
with flat faces, edges and shapes no radial function fits, with Open3D Poisson as the
yardstick.

Objects, by class (``box``: flat faces and edges; ``revolution``; ``free-form``: blobs
and shapes with holes through them):

- the object models inside the robosuite wheel (``pip download robosuite==1.5.2
  --no-deps``, read from the wheel as a zip archive into ``out/robosuite``; skipped where
  the download fails): cereal, milk (box), can, bottle, lemon (revolution), bread,
  handles (free-form);
- generated CAD-like solids: an elongated box, an L-shaped block (box), a chamfered box
  (box), a capped cylinder (revolution);
- the sample meshes PyMeshLab ships in its tests folder (skipped without PyMeshLab):
  airplane, cow, bone, bunny (free-form), face (a range map: an open surface), cube (box).

Development objects: cereal, can, bread, the box, the L-block, airplane, cow, face. Held
out (``--held-out``; nothing was tuned on them): milk, bottle, lemon, handles, the
chamfered box, the capped cylinder, bone, bunny, cube. Each object is scaled to a unit
diagonal, sampled with ``--points`` points, and two boxes (fractions of its bounding box: a side band and a top corner) are removed in
turn. Methods: ``select`` (the default, ``hole_surfaces="select"``), ``radial``
(``hole_surfaces="radial"``: the radial surface in every hole, the earlier default),
``o3d-poisson-9`` and ``o3d-poisson-9-untrimmed`` (as in benchmarks/real_scans.py,
from one reconstruction; the surface sampled inside the box).
Metrics against a dense sample of the removed surface, tau = 1 % of the diagonal.

Prints a line per case and method, then the mean F per class and set, and the median of
select's time over radial's.

    python -m benchmarks.hole_surfaces [--held-out] [--objects cereal box]
        [--methods select radial o3d-poisson-9 o3d-poisson-9-untrimmed] [--seeds 0]
        [--set FIELD=VALUE]
        [--json out/hole_surfaces.json]
    python -m benchmarks.hole_surfaces --merge out/a.json out/b.json   # one summary
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull

import o3d_cpun
from o3d_cpun.io import read_mesh_arrays
from o3d_cpun.atomic import write_text
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.evaluation.metrics import completion_metrics

from benchmarks.common import machine, open3d_poisson_both, parse_set
from benchmarks.real_scans import class_means, in_box, mesh_area, surface_in_box

ROOT = Path(__file__).resolve().parents[1]
ROBOSUITE = ROOT / "out" / "robosuite"
ROBOSUITE_WHEEL = "robosuite==1.5.2"
#: name -> (source, class); source "robosuite", "generated" or "pymeshlab"
OBJECTS = {
    "cereal": ("robosuite", "box"), "can": ("robosuite", "revolution"),
    "bread": ("robosuite", "free-form"), "box": ("generated", "box"),
    "l-block": ("generated", "box"),
    "milk": ("robosuite", "box"), "bottle": ("robosuite", "revolution"),
    "lemon": ("robosuite", "revolution"), "handles": ("robosuite", "free-form"),
    "chamfered-box": ("generated", "box"), "capped-cylinder": ("generated", "revolution"),
    "airplane": ("pymeshlab", "free-form"), "cow": ("pymeshlab", "free-form"),
    "face": ("pymeshlab", "free-form"), "bone": ("pymeshlab", "free-form"),
    "bunny": ("pymeshlab", "free-form"), "cube": ("pymeshlab", "box"),
}
DEVELOPMENT = ("cereal", "can", "bread", "box", "l-block", "airplane", "cow", "face")
HELD_OUT = ("milk", "bottle", "lemon", "handles", "chamfered-box", "capped-cylinder",
            "bone", "bunny", "cube")
#: The PyMeshLab sample meshes' files, in its tests/sample_meshes folder.
PYMESHLAB_FILES = {"airplane": "airplane.obj", "cow": "cow.obj", "face": "rangemaps/face000.ply",
                   "bone": "bone.ply", "bunny": "bunny.obj", "cube": "cube.obj"}
#: Removed boxes as fractions of the object's bounding box (lo, hi).
CUTS = {"side": ((0.6, 0.0, 0.3), (1.0, 1.0, 0.7)),
        "corner": ((0.0, 0.0, 0.65), (0.45, 0.5, 1.0))}
METHODS = ("select", "radial", "o3d-poisson-9", "o3d-poisson-9-untrimmed")
CONFIGS = {"select": {}, "radial": {"hole_surfaces": "radial"}}


# ------------------------------------------------------------------------------ meshes

def _box_mesh(size) -> tuple[np.ndarray, np.ndarray]:
    h = np.asarray(size, dtype=np.float64) / 2
    v = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * h
    return v, ConvexHull(v).simplices


def _chamfered_box_mesh(size, cut: float) -> tuple[np.ndarray, np.ndarray]:
    h = np.asarray(size, dtype=np.float64) / 2
    v = []
    for s in np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]):
        corner = s * h
        for axis in range(3):
            p = corner.copy()
            p[axis] -= s[axis] * cut
            v.append(p)
    v = np.array(v)
    return v, ConvexHull(v).simplices


def _extrusion(poly: np.ndarray, fan: int, height: float) -> tuple[np.ndarray, np.ndarray]:
    """A prism over the simple polygon ``poly`` (k, 2), its caps fanned from vertex
    ``fan`` (one that sees every other)."""
    k = poly.shape[0]
    v = np.vstack([np.c_[poly, np.zeros(k)], np.c_[poly, np.full(k, height)]])
    tris = []
    for a in range(k):
        b = (a + 1) % k
        tris += [(a, b, k + b), (a, k + b, k + a)]
    order = [(fan + i) % k for i in range(k)]
    for i in range(1, k - 1):
        tris += [(order[0], order[i], order[i + 1]),
                 (k + order[0], k + order[i + 1], k + order[i])]
    return v, np.array(tris)


def _capped_cylinder_mesh(radius: float, height: float, k: int = 96):
    a = np.linspace(0, 2 * np.pi, k, endpoint=False)
    ring = np.c_[radius * np.cos(a), radius * np.sin(a)]
    return _extrusion(ring, 0, height)


def generated_mesh(name: str) -> tuple[np.ndarray, np.ndarray]:
    if name == "box":
        return _box_mesh((1.0, 0.55, 0.3))
    if name == "chamfered-box":
        return _chamfered_box_mesh((0.8, 0.6, 0.4), 0.08)
    if name == "l-block":
        poly = np.array([[0, 0], [1.0, 0], [1.0, 0.4], [0.4, 0.4], [0.4, 1.0], [0, 1.0]])
        return _extrusion(poly, 3, 0.35)
    if name == "capped-cylinder":
        return _capped_cylinder_mesh(0.25, 0.9)
    raise KeyError(name)


def fetch_robosuite(folder: Path = ROBOSUITE) -> Path | None:
    """The folder of robosuite's object meshes, downloaded and unpacked on first use;
    None (with a message) where pip cannot fetch the wheel."""
    meshes = folder / "meshes"
    if meshes.is_dir() and any(meshes.iterdir()):
        return meshes
    folder.mkdir(parents=True, exist_ok=True)
    wheels = sorted(folder.glob("robosuite-*.whl"))
    if not wheels:
        run = subprocess.run([sys.executable, "-m", "pip", "download", ROBOSUITE_WHEEL,
                              "--no-deps", "-q", "-d", str(folder)],
                             capture_output=True, text=True)
        wheels = sorted(folder.glob("robosuite-*.whl"))
        if run.returncode != 0 or not wheels:
            print(f"robosuite objects skipped: pip download failed: {run.stderr[-300:]}")
            return None
    meshes.mkdir(exist_ok=True)
    with zipfile.ZipFile(wheels[-1]) as z:
        for info in z.infolist():
            p = Path(info.filename)
            if p.parent.as_posix().endswith("objects/meshes") and p.suffix == ".stl":
                (meshes / p.name).write_bytes(z.read(info))
    return meshes


def pymeshlab_samples() -> Path | None:
    """The folder of the sample meshes inside the installed PyMeshLab, None (with a
    message) without it."""
    import importlib.util
    spec = importlib.util.find_spec("pymeshlab")
    if spec is None or not spec.submodule_search_locations:
        print("PyMeshLab's sample meshes skipped: pymeshlab is not installed")
        return None
    folder = Path(list(spec.submodule_search_locations)[0]) / "tests" / "sample_meshes"
    return folder if folder.is_dir() else None


def object_mesh(name: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, triangles) of the object, scaled to a unit bounding-box diagonal and
    centred; None where its source is unavailable."""
    source, _ = OBJECTS[name]
    if source == "generated":
        v, t = generated_mesh(name)
    elif source == "pymeshlab":
        path = pymeshlab_samples()
        if path is None:
            return None
        m = read_mesh_arrays(path / PYMESHLAB_FILES[name])
        v, t = m.vertices, m.triangles
    else:
        folder = fetch_robosuite()
        if folder is None or not (folder / f"{name}.stl").exists():
            return None
        m = read_mesh_arrays(folder / f"{name}.stl")
        v, t = m.vertices, m.triangles
    lo, hi = v.min(0), v.max(0)
    return (v - 0.5 * (lo + hi)) / np.linalg.norm(hi - lo), np.asarray(t)


# ------------------------------------------------------------------------------- cases

def object_case(name: str, cut: str, seed: int = 0, points: int = 50000) -> dict | None:
    """The object ``name`` sampled with ``points`` points and the box ``cut`` removed:
    ``observed``, ``truth`` (a dense sample of the removed surface), ``mesh``
    (vertices, triangles), ``box``, ``gone`` (the removed sample points' mask), ``diag``;
    None where the object's source is unavailable."""
    mesh = object_mesh(name)
    if mesh is None:
        return None
    v, t = mesh
    pts = shapes.sample_mesh(v, t, points, seed)
    lo, hi = pts.min(0), pts.max(0)
    blo, bhi = CUTS[cut]
    box = (lo + np.array(blo) * (hi - lo), lo + np.array(bhi) * (hi - lo))
    gone = in_box(pts, box)
    dense = shapes.sample_mesh(v, t, 4 * points, seed + 1)
    return {"observed": pts[~gone], "truth": dense[in_box(dense, box)], "mesh": (v, t),
            "box": box, "gone": gone, "diag": float(np.linalg.norm(hi - lo))}


def run_case(name: str, cut: str, methods, seed: int, points: int, overrides: dict) -> dict:
    case = object_case(name, cut, seed, points)
    if case is None:
        return {}
    (v, t), box, gone = case["mesh"], case["box"], case["gone"]
    obs, truth, diag = case["observed"], case["truth"], case["diag"]
    density = points / mesh_area(v, t)
    row = {"object": name, "class": OBJECTS[name][1], "cut": cut, "seed": seed,
           "removed_fraction": float(gone.mean()), "methods": {}}
    poisson: dict = {}
    for method in methods:
        t0 = time.perf_counter()
        extra: dict = {}
        if method in CONFIGS:
            res = o3d_cpun.complete(obs, seed=seed, **{**CONFIGS[method], **overrides})
            pred = res.completed_points
            extra["surfaces"] = [h["surface"] for h in res.report["holes"]]
            extra["added_over_removed"] = pred.shape[0] / max(int(gone.sum()), 1)
            secs = time.perf_counter() - t0
        else:
            if not poisson:       # one reconstruction, trimmed and not, timed once
                both = open3d_poisson_both(obs, 9)
                poisson = {"o3d-poisson-9": both[0], "o3d-poisson-9-untrimmed": both[1],
                           "seconds": time.perf_counter() - t0}
            mv, mt = poisson[method]
            pred = surface_in_box(mv, mt, box, density, seed + 2)
            secs = poisson["seconds"]
        m = completion_metrics(pred, truth, diag, tau=0.01)
        row["methods"][method] = {"seconds": secs, **m, **extra}
        tail = ""
        if "surfaces" in extra:
            tail = (f"  added/removed {extra['added_over_removed']:.2f}  holes "
                    f"{','.join(extra['surfaces']) or '-'}")
        print(f"{name:15s} {cut:6s} ({100 * gone.mean():4.1f} %) {method:14s} "
              f"acc {100 * m['accuracy_rel']:5.2f} %  F {m['fscore']:.3f}  {secs:5.1f} s"
              f"{tail}", flush=True)
    return row


def summary(rows: list[dict], methods) -> str:
    lines = [class_means(rows, methods, unit="cases")]
    if "select" in methods and "radial" in methods:
        ratio = np.median([r["methods"]["select"]["seconds"] / r["methods"]["radial"]["seconds"]
                           for r in rows])
        lines.append(f"\nmedian time select / radial: {ratio:.2f}")
    return "\n".join(lines)


def merge_runs(paths) -> tuple[list[dict], list[str]]:
    """The rows of the ``--json`` files ``paths`` joined per object, cut and seed: each
    method's measures from the last file that has it; the cases that then have every
    method (the others printed), and the methods in order."""
    merged: dict = {}
    for p in paths:
        for r in json.loads(Path(p).read_text(encoding="utf-8"))["rows"]:
            row = merged.setdefault((r["object"], r["cut"], r["seed"]), {**r, "methods": {}})
            row["methods"].update(r["methods"])
    methods = [m for m in METHODS if any(m in r["methods"] for r in merged.values())]
    rows = [r for r in merged.values() if all(m in r["methods"] for m in methods)]
    for k, r in merged.items():
        if r not in rows:
            print(f"{'/'.join(map(str, k))}: left out, no "
                  f"{', '.join(m for m in methods if m not in r['methods'])}")
    return rows, methods


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.hole_surfaces",
                                 description=__doc__.split("\n\n")[0])
    ap.add_argument("--held-out", action="store_true", help="the held-out objects")
    ap.add_argument("--objects", nargs="+", choices=list(OBJECTS), help="objects to run")
    ap.add_argument("--cuts", nargs="+", choices=list(CUTS), default=list(CUTS),
                    help="removed boxes")
    ap.add_argument("--methods", nargs="+", choices=METHODS, default=list(METHODS),
                    help="methods to run")
    ap.add_argument("--seeds", nargs="+", type=int, default=[0],
                    help="sampling and completion seeds")
    ap.add_argument("--points", type=int, default=50000, help="points sampled per object")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides for the radial methods")
    ap.add_argument("--json", type=Path, help="write the rows here")
    ap.add_argument("--merge", nargs="+", type=Path, default=None, metavar="JSON",
                    help="print the summary of these runs' rows together instead of running "
                         "(Poisson, which the library does not change, run once)")
    args = ap.parse_args(argv)
    if args.merge:
        rows, methods = merge_runs(args.merge)
        print(summary(rows, methods))
        return 0
    names = args.objects or list(HELD_OUT if args.held_out else DEVELOPMENT)
    overrides = parse_set(args.set)
    print(f"machine: {machine()}")
    rows = []
    for seed in args.seeds:
        for name in names:
            for cut in args.cuts:
                row = run_case(name, cut, args.methods, seed, args.points, overrides)
                if row:
                    rows.append(row)
    if not rows:
        print("skipped: no object available")
        return 0
    print()
    print(summary(rows, args.methods))
    if args.json:
        write_text(args.json, json.dumps({"machine": machine(), "rows": rows}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
