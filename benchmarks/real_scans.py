"""The real-scan task of paper section 3.2, CPUN against what users would pick instead.

For each object (the YCB mustard bottle, the Stanford bunny; ../shared/data/scans) and each
removed box of benchmarks/common.py (5 % to 25 % of the surface), the same incomplete
50,000-point cloud goes to every method:

- ``cpun``, ``nn-l``, ``sh``, ``spline``, ``auto``: ``o3d_cpun.complete`` with that ``network``
  (detection, fitting, generation at the observed density), defaults otherwise; its
  completed points are the prediction. ``auto`` chooses among cpun, nn, nn-l and sh per
  cloud on a pseudo-hole of observed points (``core/models/select.py``).
- ``o3d-poisson-8``, ``o3d-poisson-9``: Open3D normals (hybrid KD-tree search), oriented
  by a consistent tangent plane (k = 15), Poisson reconstruction at that depth, vertices
  below the 1 % density quantile trimmed (Open3D's documented recipe); the prediction is
  the surface sampled at the input's density and kept inside the removed box.
  ``o3d-poisson-9-untrimmed``: the same at depth 9 without the trimming, which removes
  exactly the hole's fill (its vertices have the lowest densities).
- ``meshlab-poisson``: PyMeshLab normals for point clouds (k = 10) turned outward, screened
  Poisson at depth 9; the prediction is sampled likewise.

The two Poisson peers are told where the hole is (points are kept inside the true box);
the radial models find it themselves. Metrics against a dense sample of the true removed
surface, tau = 1 % of the bounding-box diagonal: accuracy (mean distance prediction ->
truth), completeness (truth -> prediction), F-score at tau, seconds (the whole method:
normals and orientation included for Poisson; detection and generation for the radial
models). Writes a Fig. 5 style figure per object (one column per method, the largest box).

Prints one line per case and method (for the radial models also the completed points
within 5 % of the diagonal of the box and their accuracy, a diagnostic: points filling
the scan's own holes elsewhere count as errors in the score; and how many holes were
completed about a local centre), then a markdown table of all of them, the mean F per
object class (the bottle a surface of revolution, the bunny free-form) and, where
both ran, complete()'s wall time over Open3D Poisson depth 9's. Prints "skipped" without
../shared/data/scans.

    python -m benchmarks.real_scans [--objects bottle bunny] [--boxes 0 1 2 h0]
        [--methods cpun nn-l sh spline auto o3d-poisson-8 o3d-poisson-9
                   o3d-poisson-9-untrimmed meshlab-poisson]
        [--epochs N] [--set restarts=2] [--json out/real_scans.json] [--figures out]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

import o3d_cpun
from o3d_cpun.atomic import atomic_path, write_text
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.evaluation.metrics import completion_metrics, detection_metrics
from o3d_cpun.optional import require

from benchmarks.common import (BOXES, FILES, SCANS, incomplete_scan, machine, open3d_poisson,
                               parse_set)

RADIAL = ("cpun", "nn", "nn-l", "sh", "spline", "auto")
#: Each scan's object class, as benchmarks/hole_surfaces.py names them.
CLASSES = {"bottle": "revolution", "bunny": "free-form"}
PEERS = ("o3d-poisson-8", "o3d-poisson-9", "o3d-poisson-9-untrimmed", "meshlab-poisson")
#: Run by default (NN, the paper's same-size ReLU network, on request: ``--methods nn``).
METHODS = ("cpun", "nn-l", "sh", "spline", "auto") + PEERS


def mesh_area(v: np.ndarray, t: np.ndarray) -> float:
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    return float(0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum())


def in_box(p: np.ndarray, box) -> np.ndarray:
    lo, hi = box
    return np.all((p >= lo) & (p <= hi), axis=1)


def surface_in_box(v: np.ndarray, t: np.ndarray, box, density: float, seed: int) -> np.ndarray:
    """Points of the mesh (v, t) inside ``box``, uniform by area at ``density`` per unit area."""
    if t.shape[0] == 0:
        return np.zeros((0, 3))
    n = int(min(max(density * mesh_area(v, t), 1), 2_000_000))
    p = shapes.sample_mesh(v, t, n, seed)
    return p[in_box(p, box)]


#: The completed points "near the box": within this share of the diagonal of the removed
#: box (a diagnostic: the holes of the scan itself lie elsewhere and count as errors in
#: the accuracy, which stays the score).
NEAR_BOX = 0.05


def near_box(pred: np.ndarray, box, diag: float) -> np.ndarray:
    """(k,) bool: the points of ``pred`` within ``NEAR_BOX * diag`` of ``box``."""
    lo, hi = box
    gap = np.maximum(np.maximum(lo - pred, pred - hi), 0.0)
    return np.linalg.norm(gap, axis=1) <= NEAR_BOX * diag


def meshlab_poisson(obs: np.ndarray, depth: int = 9) -> tuple[np.ndarray, np.ndarray]:
    ml = require("pymeshlab", "meshlab", "pymeshlab")
    from meshlab_filter import poisson_threads
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=np.ascontiguousarray(obs, dtype=np.float64)), "cloud")
    ms.compute_normal_for_point_clouds(k=10)
    nrm = ms.current_mesh().vertex_normal_matrix()
    if np.mean(np.einsum("ij,ij->i", nrm, obs - obs.mean(0)) > 0) < 0.5:
        nrm = -nrm        # consistent but of either sign: turn it outward as a whole
    ms.add_mesh(ml.Mesh(vertex_matrix=obs, v_normals_matrix=nrm), "oriented")
    ms.generate_surface_reconstruction_screened_poisson(depth=depth,
                                                        threads=poisson_threads(0))
    m = ms.current_mesh()
    return m.vertex_matrix(), m.face_matrix()


def run_case(name: str, box: int, methods, seed: int = 0, points: int = 50000,
             **overrides) -> tuple[dict, np.ndarray, dict]:
    """Every method of ``methods`` on the scan ``name`` with box ``box`` removed
    (:func:`~benchmarks.common.incomplete_scan` of ``points`` points); ``overrides`` go to
    the radial models' CompletionConfig. Returns the row (``object``, ``box``,
    ``removed_fraction``, ``points_in``, ``methods``: method -> metrics and seconds), the
    observed points and each method's predicted points."""
    case = incomplete_scan(name, box=box, n=points, seed=seed)
    obs, truth, diag = case["observed"], case["truth"], case["diag"]
    v, t = case["mesh"]
    density = points / mesh_area(v, t)      # the input's points per unit area
    out = {"object": name, "class": CLASSES.get(name, "free-form"), "box": box,
           "removed_fraction": case["fraction"],
           "points_in": int(obs.shape[0]), "methods": {}}
    preds = {}
    for method in methods:
        t0 = time.perf_counter()
        extra: dict = {}
        if method in RADIAL:
            res = o3d_cpun.complete(obs, network=method, seed=seed, **overrides)
            pred = res.completed_points
            extra = detection_metrics(res, obs, case["removed"])
            extra["epochs_run"] = res.report["fit"].get("epochs_run")
            near = near_box(pred, case["box"], diag)
            extra["points_near_box"] = int(near.sum())
            extra["accuracy_near_box_rel"] = (
                completion_metrics(pred[near], truth, diag, tau=0.01)["accuracy_rel"]
                if near.any() else None)
            extra["local_centres"] = [{k: e[k] for k in ("rim_points", "centre",
                                                          "points_added", "why")}
                                      for e in res.report["centres"]]
            if method in ("sh", "auto"):
                extra["sh_degree"] = res.report["fit"].get("sh_degree")
            if method == "auto":
                sel = res.report["fit"].get("selection", {})
                extra["choice"], extra["scores"] = sel.get("choice"), sel.get("scores")
                extra["selection"] = {k: sel.get(k) for k in
                                      ("margins_se", "pseudo_hole", "hidden_points")}
        elif method in PEERS:
            if method.startswith("o3d-poisson"):
                mv, mt = open3d_poisson(obs, int(method.split("-")[2]),
                                        trim=not method.endswith("untrimmed"))
            else:
                mv, mt = meshlab_poisson(obs)
            pred = surface_in_box(mv, mt, case["box"], density, seed + 2)
        else:
            raise ValueError(f"unknown method {method!r}; known: {RADIAL + PEERS}")
        secs = time.perf_counter() - t0
        m = completion_metrics(pred, truth, diag, tau=0.01)
        out["methods"][method] = {"seconds": secs, **m, **extra}
        preds[method] = pred
        near = ""
        if extra.get("accuracy_near_box_rel") is not None:
            near = (f"  near the box {extra['points_near_box']} of {pred.shape[0]} at "
                    f"{100 * extra['accuracy_near_box_rel']:.2f} %, local centres "
                    f"{sum(e['centre'] == 'local' for e in extra['local_centres'])}")
        print(f"{name} box {box} ({100 * case['fraction']:.1f} %) {method:16s} "
              f"acc {100 * m['accuracy_rel']:.2f} %  comp {100 * m['completeness_rel']:.2f} %  "
              f"F {m['fscore']:.3f}  {secs:6.1f} s{near}", flush=True)
    return out, obs, preds


def figure(name: str, box: int, fraction: float, obs: np.ndarray, preds: dict, path: Path,
           view: tuple[float, float]) -> None:
    matplotlib = require("matplotlib", "viz", "matplotlib")
    matplotlib.use("Agg")
    plt = require("matplotlib.pyplot", "viz", "matplotlib")
    rng = np.random.default_rng(0)
    o = obs[rng.choice(obs.shape[0], min(12000, obs.shape[0]), replace=False)]
    lo, hi = obs.min(0), obs.max(0)
    mid, half = (lo + hi) / 2, (hi - lo).max() / 2
    cols = min(4, len(preds))
    rows = -(-len(preds) // cols)
    fig = plt.figure(figsize=(3.6 * cols, 3.6 * rows + 0.4), dpi=110)
    for k, (method, p) in enumerate(preds.items()):
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        ax.computed_zorder = False
        ax.scatter(*o.T, s=0.3, c=[(0.12, 0.35, 0.75)], depthshade=False)
        if p.shape[0]:
            p = p[rng.choice(p.shape[0], min(6000, p.shape[0]), replace=False)]
            ax.scatter(*p.T, s=0.6, c=[(1.0, 0.55, 0.0)], depthshade=False)
        for setlim, mm in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), mid):
            setlim(mm - half, mm + half)
        ax.view_init(elev=view[0], azim=view[1])
        ax.set_box_aspect((1, 1, 1))
        for ticks in (ax.set_xticklabels, ax.set_yticklabels, ax.set_zticklabels):
            ticks([])
        ax.set_title(method, fontsize=9)
    fig.suptitle(f"{name}, box {box} ({100 * fraction:.0f} % removed): observed blue, "
                 "predicted orange")
    fig.tight_layout()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png")
    finally:
        plt.close(fig)


VIEWS = {"bottle": (15, -90), "bunny": (20, -60)}


def class_means(rows: list[dict], methods=None, unit: str = "boxes") -> str:
    """The markdown table of each of ``methods``' (default: every method of ``rows``) mean
    F per object class (each row's ``class``) and over all; ``unit`` names the rows."""
    methods = methods or list(dict.fromkeys(m for r in rows for m in r["methods"]))
    lines = [f"| class | {unit} | " + " | ".join(f"mean F {m}" for m in methods) + " |",
             "| --- | --- | " + " | ".join("---" for _ in methods) + " |"]
    for g in sorted({r["class"] for r in rows}) + ["all"]:
        sel = [r for r in rows if g == "all" or r["class"] == g]
        cells = [np.mean([r["methods"][m]["fscore"] for r in sel if m in r["methods"]])
                 for m in methods]
        lines.append(f"| {g} | {len(sel)} | " + " | ".join(f"{x:.3f}" for x in cells) + " |")
    return "\n".join(lines)


def _box(text: str) -> int | str:
    """A ``--boxes`` item: an index into BOXES, or ``hK`` for HELD_OUT_BOXES[K]."""
    if text.startswith("h") and text[1:].isdigit():
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"a box is an index or hK, not {text!r}") from None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.real_scans",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--objects", nargs="+", default=list(FILES), choices=list(FILES))
    ap.add_argument("--boxes", nargs="+", type=_box, default=None,
                    help="box indices (default: all of benchmarks/common.py's BOXES); hK for "
                         "the held-out box K")
    ap.add_argument("--methods", nargs="+", default=list(METHODS),
                    choices=list(RADIAL + PEERS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=None, help="the radial models' epochs")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides for the radial models (not network)")
    ap.add_argument("--points", type=int, default=50000, help="points sampled per scan")
    ap.add_argument("--json", default=None, help="write the rows here")
    ap.add_argument("--figures", default=None, help="folder for real_scans_<object>.png")
    args = ap.parse_args(argv)
    kw = {"epochs": args.epochs} if args.epochs else {}
    kw.update(parse_set(args.set))
    if "network" in kw or "seed" in kw:
        ap.error("--set may not change network (use --methods) or seed (use --seed)")
    if not SCANS.exists():
        print(f"skipped: {SCANS} is absent (the shared scans beside the project)")
        return 0
    rows = []
    for name in args.objects:
        boxes = args.boxes if args.boxes is not None else range(len(BOXES[name]))
        biggest = None
        for b in boxes:
            row, obs, preds = run_case(name, b, args.methods, args.seed, args.points, **kw)
            rows.append(row)
            if biggest is None or row["removed_fraction"] > biggest[0]["removed_fraction"]:
                biggest = (row, obs, preds)
        if args.figures and biggest is not None:
            row, obs, preds = biggest
            figure(name, row["box"], row["removed_fraction"], obs, preds,
                   Path(args.figures) / f"real_scans_{name}.png", VIEWS[name])
    print("\n| object | box | removed | method | accuracy [% diag] | completeness [% diag] "
          "| F-score (tau 1 %) | seconds |\n| --- | --- | --- | --- | --- | --- | --- | --- |")
    for row in rows:
        for method, m in row["methods"].items():
            print(f"| {row['object']} | {row['box']} | {100 * row['removed_fraction']:.1f} % | "
                  f"{method} | {100 * m['accuracy_rel']:.2f} | {100 * m['completeness_rel']:.2f}"
                  f" | {m['fscore']:.3f} | {m['seconds']:.1f} |")
    print("\n" + class_means(rows))
    # end to end: complete() against Open3D Poisson depth 9
    for row in rows:
        ms = row["methods"]
        if "cpun" in ms and "o3d-poisson-9" in ms:
            print(f"{row['object']} box {row['box']}: complete() / Open3D Poisson depth 9 "
                  f"wall time = {ms['cpun']['seconds'] / ms['o3d-poisson-9']['seconds']:.2f}")
    if args.json:
        out = {"machine": machine(), "points": args.points, "overrides": kw, "rows": rows}
        write_text(args.json, json.dumps(out, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
