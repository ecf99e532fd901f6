"""What the benchmarks share: the Table-1 protocol (shapes, splits, losses, the paper's
values), the real scans of ../shared/data/scans with box-shaped parts removed (paper
section 3.2), Open3D's Poisson reconstruction as a peer and yardstick, ``--set FIELD=VALUE``
overrides and the machine's description.

Run the benchmarks from the repository root as ``python -m benchmarks.NAME``.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

import numpy as np

from o3d_cpun.config import config_fields
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.geometry.spherical import to_spherical
from o3d_cpun.errors import ConfigError
from o3d_cpun.optional import require

# --------------------------------------------------------------------- Table-1 protocol

#: Training-and-interpolation share per shape (paper section 2.2).
TRAIN_FRACTION = {"cone": 0.45, "cylinder": 0.45, "ellipsoid": 0.70, "cuboid": 0.95}
#: The CompletionConfig fields the protocol fixes: ``--set`` of table1 and figures may not
#: change them (the scripts' own options set epochs, seed and engine).
PROTOCOL_FIELDS = frozenset({"network", "lr", "epochs", "seed", "engine"})
#: lr0 of NN and NN-L per shape (paper section 2.4); the CPUN always uses 0.01.
NN_LR = {"cone": 0.1, "cylinder": 0.1, "ellipsoid": 0.01, "cuboid": 0.01}
#: The paper's Table 1 [1e-4]: (interp, extrap, total) per shape and network.
PAPER = {
    "cone": {"cpun": (0.065, 2.939, 1.638), "nn": (1.516, 5.565, 3.732),
             "nn-l": (10.874, 17.909, 14.724)},
    "cylinder": {"cpun": (0.099, 2.061, 1.178), "nn": (5.988, 16.190, 11.601),
                 "nn-l": (32.601, 42.456, 38.024)},
    "ellipsoid": {"cpun": (0.297, 75.618, 26.052), "nn": (4.615, 947.080, 326.844),
                  "nn-l": (1.012, 639.980, 219.500)},
    "cuboid": {"cpun": (17.538, 63.950, 19.452), "nn": (74.498, 272.860, 82.660),
               "nn-l": (25.050, 178.540, 31.370)},
}
SPLITS = ("azimuth", "polar")


def split_case(shape: str, seed: int = 0, split: str = "azimuth", n: int = 30000
               ) -> tuple[dict, dict]:
    """(train, extrap), each a dict of ``theta``, ``phi``, ``r`` (k,) float64 arrays: ``n``
    points of ``shape`` in spherical coordinates about the complete cloud's centroid, the
    :data:`TRAIN_FRACTION` with the smallest phi (``split="azimuth"``) or the largest
    theta (``"polar"``) for training, the rest for extrapolation."""
    if split not in SPLITS:
        raise ConfigError(f"split must be one of {SPLITS}, not {split!r}")
    pts, _ = shapes.sample_shape(shape, n, seed)
    s = to_spherical(pts)                    # about the centroid of the complete cloud
    key = s.phi if split == "azimuth" else -s.theta   # smallest phi / largest theta
    order = np.argsort(key, kind="stable")
    k = int(round(TRAIN_FRACTION[shape] * len(s)))
    tr, ex = order[:k], order[k:]
    pick = lambda i: {"theta": s.theta[i], "phi": s.phi[i], "r": s.r[i]}  # noqa: E731
    return pick(tr), pick(ex)


def losses(model, train: dict, extrap: dict) -> dict:
    """MSE of r on the interpolation set, the extrapolation set and pooled (the paper's total)."""
    ei = (model.predict(train["theta"], train["phi"]) - train["r"]) ** 2
    ee = (model.predict(extrap["theta"], extrap["phi"]) - extrap["r"]) ** 2
    return {"interp": float(ei.mean()), "extrap": float(ee.mean()),
            "total": float(np.concatenate([ei, ee]).mean())}


# ------------------------------------------------------------------ --set FIELD=VALUE

def parse_set(items: list[str]) -> dict:
    """``--set FIELD=VALUE ...`` as CompletionConfig overrides, each value of its field's
    type: a number where the field holds one (``restarts=8``), ``true``/``false`` (also
    ``1``/``0``, ``on``/``off``, ``yes``/``no``) for a switch (``strict=true``),
    comma-separated integers for the layers (``layers=20,240``), ``none`` for a field whose
    default is None (``lr=none``), else the string. Raises ConfigError for a malformed
    item; the values themselves are validated by CompletionConfig (which also names an
    unknown field)."""
    fields = {f.name: f for f in config_fields()}
    truth = {"true": True, "1": True, "on": True, "yes": True,
             "false": False, "0": False, "off": False, "no": False}
    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set wants FIELD=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        f = fields.get(k)
        if f is None:
            out[k] = v                  # CompletionConfig names the unknown field
            continue
        if f.default is None and v.lower() == "none":
            out[k] = None
        elif isinstance(f.default, bool):
            if v.lower() not in truth:
                raise ConfigError(f"--set {k} wants true or false, got {v!r}")
            out[k] = truth[v.lower()]
        elif f.metadata["kind"] == "layers":
            try:
                out[k] = tuple(int(x) for x in v.split(","))
            except ValueError:
                raise ConfigError(f"--set {k} wants comma-separated integers, got {v!r}") \
                    from None
        elif (isinstance(f.default, (int, float)) or
              (f.default is None and "float" in str(f.type))):
            try:
                out[k] = int(v)
            except ValueError:
                try:
                    out[k] = float(v)
                except ValueError:
                    raise ConfigError(f"--set {k} wants a number, got {v!r}") from None
        else:
            out[k] = v
    return out


# ------------------------------------------------------------------------- real scans

SCANS = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "scans"
FILES = {"bottle": "ycb_mustard_bottle.ply", "bunny": "stanford_bunny.ply"}

#: Boxes as fractions of the bounding box (lo, hi): removed parts of 5 % to 25 % of the
#: surface. The first is the bottle's acceptance case (12 % of its surface).
BOXES = {
    "bottle": [((0.55, 0.0, 0.45), (1.0, 1.0, 0.75)), ((0.0, 0.0, 0.8), (1.0, 1.0, 1.0)),
               ((0.0, 0.6, 0.2), (0.6, 1.0, 0.5)), ((0.5, 0.0, 0.4), (1.0, 1.0, 0.8))],
    "bunny": [((0.64, 0.0, 0.3), (1.0, 1.0, 1.0)), ((0.0, 0.0, 0.75), (0.5, 1.0, 1.0)),
              ((0.3, 0.7, 0.0), (0.8, 1.0, 0.6))],
}
#: Boxes no method was tuned on, for held-out checks (``box="h0"``, ``"h1"``, ...; used by
#: benchmarks/confidence.py). Not part of the real-scan table.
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


def load_mesh(name: str) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (k, 3) float64, triangles (t, 3) int) of the named scan;
    FileNotFoundError when ../shared/data/scans is absent."""
    path = SCANS / FILES[name]
    if not path.exists():
        raise FileNotFoundError(f"{path} is absent: this needs ../shared/data/scans")
    o3d = require("open3d", "open3d", "open3d-cpu")
    m = o3d.io.read_triangle_mesh(str(path))
    return np.asarray(m.vertices), np.asarray(m.triangles)


def mesh_scene(mesh):
    """An Open3D raycasting scene of ``mesh`` ((vertices, triangles), as ``load_mesh``
    and the ``"mesh"`` of :func:`incomplete_scan` give it): exact distances and nearest
    triangles."""
    o3d = require("open3d", "open3d", "open3d-cpu")
    v, t = mesh
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.core.Tensor(np.asarray(v, dtype=np.float32)),
                        o3d.core.Tensor(np.asarray(t, dtype=np.uint32)))
    return scene


def incomplete_scan(name: str, box: int | str | tuple = 0, n: int = 50000, seed: int = 0,
                    n_truth: int | None = None) -> dict:
    """Sample ``n`` points, remove box ``box`` (an index into :data:`BOXES`, ``"hK"``
    for :data:`HELD_OUT_BOXES`, or the corners ``(lo, hi)`` of another box as fractions
    of the bounding box); returns a dict with ``observed``,
    ``removed`` (the sampled points in the box), ``truth`` (a dense sample of the removed
    surface), ``diag`` (bounding-box diagonal), ``fraction`` (removed share of the area),
    ``box`` (its corners) and ``mesh`` (the scan's vertices and triangles). The truth is
    sampled from ``n_truth`` points over the whole scan (default ``4 * n``).
    FileNotFoundError when ../shared/data/scans is absent."""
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
    dense = shapes.sample_mesh(v, t, 4 * n if n_truth is None else n_truth, seed + 1)
    return {"observed": pts[~cut], "removed": pts[cut],
            "truth": dense[shapes.cut_box(dense, b0, b1)],
            "diag": float(np.linalg.norm(hi - lo)), "fraction": float(cut.mean()),
            "box": (b0, b1), "mesh": (v, t)}


# ---------------------------------------------------------------------- Poisson peer

#: Open3D's documented trimming: vertices below this quantile of the Poisson density.
TRIM_QUANTILE = 0.01


def open3d_poisson(points: np.ndarray, depth: int, trim: bool = True
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Open3D's Poisson surface of ``points`` (n, 3): normals estimated (hybrid KD-tree
    search, radius 2 % of the diagonal, 30 neighbours), oriented by a consistent tangent
    plane (k = 15), reconstruction at ``depth``, and with ``trim`` the vertices below the
    :data:`TRIM_QUANTILE` of the density removed. Returns (vertices (k, 3), triangles (t, 3))."""
    trimmed, untrimmed = open3d_poisson_both(points, depth)
    return trimmed if trim else untrimmed


def open3d_poisson_both(points: np.ndarray, depth: int) -> tuple[tuple, tuple]:
    """:func:`open3d_poisson` trimmed and untrimmed from one reconstruction: ((vertices,
    triangles), (vertices, triangles))."""
    o3d = require("open3d", "open3d", "open3d-cpu")
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    diag = float(np.linalg.norm(points.max(0) - points.min(0)))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=0.02 * diag, max_nn=30))
    pcd.orient_normals_consistent_tangent_plane(15)
    mesh, dens = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(pcd, depth=depth)
    dens = np.asarray(dens)
    whole = (np.asarray(mesh.vertices).copy(), np.asarray(mesh.triangles).copy())
    mesh.remove_vertices_by_mask(dens < np.quantile(dens, TRIM_QUANTILE))
    return (np.asarray(mesh.vertices), np.asarray(mesh.triangles)), whole


# ---------------------------------------------------------------------------- machine

def cpu_model() -> str:
    """The CPU's model name (/proc/cpuinfo's "model name", else ``platform.processor()``,
    else the architecture)."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine() -> str:
    """One line on the machine a timing was taken on: CPU model, cores available, Python,
    torch and the load average."""
    import torch

    from o3d_cpun.batch.runner import available_cores
    load = f"{os.getloadavg()[0]:.2f}" if hasattr(os, "getloadavg") else "?"
    return (f"{cpu_model()}, {available_cores()} cores available, Python "
            f"{platform.python_version()}, torch {torch.__version__}, load average {load}")
