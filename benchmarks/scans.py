"""The real scans of ../shared/data/scans with box-shaped parts removed (paper section 3.2)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from o3d_cpun.core import shapes

SCANS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "scans"
FILES = {"bottle": "ycb_mustard_bottle.ply", "bunny": "stanford_bunny.ply"}

#: Boxes as fractions of the bounding box (lo, hi): removed parts of 5 % to 25 % of the
#: surface. The first is the acceptance case of the completion issue (bottle: 14 %).
BOXES = {
    "bottle": [((0.55, 0.0, 0.45), (1.0, 1.0, 0.75)), ((0.0, 0.0, 0.8), (1.0, 1.0, 1.0)),
               ((0.0, 0.6, 0.2), (0.6, 1.0, 0.5)), ((0.5, 0.0, 0.4), (1.0, 1.0, 0.8))],
    "bunny": [((0.64, 0.0, 0.3), (1.0, 1.0, 1.0)), ((0.0, 0.0, 0.75), (0.5, 1.0, 1.0)),
              ((0.3, 0.7, 0.0), (0.8, 1.0, 0.6))],
}
#: Boxes no method was tuned on, for held-out checks (``box="h0"``, ``"h1"``, ...; first
#: used by benchmarks/confidence.py on 2026-12-14). Not part of the real-scan table.
HELD_OUT_BOXES = {
    "bottle": [((0.0, 0.0, 0.1), (0.45, 1.0, 0.4)), ((0.3, 0.0, 0.5), (0.7, 0.4, 0.8))],
    "bunny": [((0.0, 0.0, 0.0), (0.4, 1.0, 0.35)), ((0.4, 0.0, 0.5), (0.9, 0.35, 0.9))],
}


def box_names(held_out: bool = False) -> list[tuple[str, int | str]]:
    """Every (object, box) of :data:`BOXES`, or of :data:`HELD_OUT_BOXES` (as ``"hK"``)
    with ``held_out``, in order: the ``box`` argument of :func:`incomplete_scan`."""
    if held_out:
        return [(o, f"h{b}") for o, bs in HELD_OUT_BOXES.items() for b in range(len(bs))]
    return [(o, b) for o, bs in BOXES.items() for b in range(len(bs))]


def load_mesh(name: str):
    """(vertices, triangles) of the named scan; FileNotFoundError when ../shared is absent."""
    path = SCANS / FILES[name]
    if not path.exists():
        raise FileNotFoundError(f"{path} is absent: this needs ../shared/data/scans")
    import open3d as o3d
    m = o3d.io.read_triangle_mesh(str(path))
    return np.asarray(m.vertices), np.asarray(m.triangles)


def mesh_scene(mesh):
    """An Open3D raycasting scene of ``mesh`` ((vertices, triangles), as ``load_mesh``
    and the ``"mesh"`` of :func:`incomplete_scan` give it): exact distances and nearest
    triangles."""
    import open3d as o3d
    v, t = mesh
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(v, dtype=np.float32)),
                        o3d.core.Tensor(np.asarray(t, dtype=np.uint32)))
    return scene


def incomplete_scan(name: str, box: int | str | tuple = 0, n: int = 50000, seed: int = 0,
                    n_truth: int = 200000):
    """Sample ``n`` points, remove box ``box`` (an index into :data:`BOXES`, ``"hK"``
    for :data:`HELD_OUT_BOXES`, or the corners ``(lo, hi)`` of another box as fractions
    of the bounding box); returns a dict with ``observed``,
    ``removed`` (the sampled points in the box), ``truth`` (a dense sample of the removed
    surface), ``diag`` (bounding-box diagonal), ``fraction`` (removed share of the area),
    ``box`` (its corners) and ``mesh`` (the scan's vertices and triangles)."""
    v, t = load_mesh(name)
    pts = shapes.sample_mesh(v, t, n, seed)
    lo, hi = pts.min(0), pts.max(0)
    if isinstance(box, tuple):
        blo, bhi = box
    elif isinstance(box, str) and box.startswith("h"):
        blo, bhi = HELD_OUT_BOXES[name][int(box[1:])]
    else:
        blo, bhi = BOXES[name][int(box)]
    b0, b1 = lo + np.array(blo) * (hi - lo), lo + np.array(bhi) * (hi - lo)
    cut = shapes.cut_box(pts, b0, b1)
    dense = shapes.sample_mesh(v, t, n_truth, seed + 1)
    return {"observed": pts[~cut], "removed": pts[cut],
            "truth": dense[shapes.cut_box(dense, b0, b1)],
            "diag": float(np.linalg.norm(hi - lo)), "fraction": float(cut.mean()),
            "box": (b0, b1), "mesh": (v, t)}
