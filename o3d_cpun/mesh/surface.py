"""A triangle surface of a completed cloud: Open3D's screened Poisson reconstruction of the
augmented cloud, trimmed to the cloud's extent, with per-vertex completion flags.

>>> from o3d_cpun import complete_points
>>> from o3d_cpun.mesh.surface import reconstruct_mesh, write_mesh
>>> result = complete_points(points)
>>> surface = reconstruct_mesh(result)              # MeshResult: NumPy arrays
>>> write_mesh("surface.ply", surface)              # vertices coloured, flags as scalars

The reconstruction needs an oriented normal per point. The result's normals are used where
it has them (the completed points carry the fitted surface's outward normals, the observed
points the input's); where it has none they are estimated from the 30 nearest neighbours,
oriented consistently along the cloud and turned, as a whole, away from the completion's
centre, which lies inside a star-shaped object.

Screened Poisson closes the surface and reaches past the points where they stop. Removed
are: vertices of low Poisson density (below the ``trim`` quantile) that also lie farther
than :data:`TRIM_SPACINGS` point spacings from every point (a quantile alone would always
remove its share, and so open holes in a closed completed surface where its points are
sparsest); vertices outside the cloud's bounding box enlarged by ``margin`` of its
diagonal; then the pieces smaller than :data:`MIN_PIECE_SHARE` of the triangles. Each
remaining vertex takes the completion flag and the confidence of its nearest cloud point.

The normals are estimated in :mod:`o3d_cpun.mesh.normals`, the surface is written out by
:mod:`o3d_cpun.mesh.files`; :class:`MeshResult` (:mod:`o3d_cpun.mesh.result`) and the writers
are importable from here too.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ..errors import ConfigError, DegenerateCloudError, InputError, TooFewPointsError
from .files import to_open3d_mesh, write_mesh
from .normals import NORMAL_NEIGHBOURS, ORIENT_NEIGHBOURS, _oriented_normals, _unit
from .result import MeshResult, _Cloud

__all__ = ["MeshResult", "reconstruct_mesh", "to_open3d_mesh", "write_mesh",
           "MIN_MESH_POINTS", "NORMAL_NEIGHBOURS", "ORIENT_NEIGHBOURS", "TRIM_SPACINGS",
           "MIN_PIECE_SHARE", "MAX_DEPTH"]

#: Fewer points than this make no surface worth a reconstruction.
MIN_MESH_POINTS = 10
#: Pieces of the trimmed surface with fewer triangles than this share of all of them are
#: removed (trimming leaves specks where the Poisson surface grazed the box).
MIN_PIECE_SHARE = 0.01
#: A low-density vertex is trimmed only this many point spacings (the median distance
#: of a point to its nearest neighbour) or more from every point: the Poisson surface
#: of a sampled surface lies within about one spacing of its points, and bridges the gaps
#: a completion leaves at its seam (up to five spacings wide in the tests' clouds).
TRIM_SPACINGS = 6.0
#: The deepest octree allowed: depth 12 already means up to 4096^3 cells.
MAX_DEPTH = 12


# ------------------------------------------------------------------------------ checks

def _check_options(depth: Any, trim: Any, margin: Any, threads: Any) -> tuple[int, float,
                                                                                float, int]:
    def integer(name: str, v: Any, lo: int, hi: int) -> int:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)) \
                or not lo <= v <= hi:
            raise ConfigError(f"{name} must be an integer from {lo} to {hi}, got {v!r}")
        return int(v)

    def number(name: str, v: Any, lo: float, hi: float, closed_hi: bool, what: str) -> float:
        ok = isinstance(v, (int, float, np.integer, np.floating)) and \
            not isinstance(v, (bool, np.bool_)) and math.isfinite(float(v)) and \
            lo <= float(v) and (float(v) <= hi if closed_hi else float(v) < hi)
        if not ok:
            raise ConfigError(f"{name} must be {what}, got {v!r}")
        return float(v)

    depth = integer("depth", depth, 1, MAX_DEPTH)
    trim = 0.0 if trim is None else number("trim", trim, 0.0, 1.0, False,
                                           "a density quantile in [0, 1) or None")
    margin = number("margin", margin, 0.0, math.inf, False,
                    "a share of the diagonal >= 0")
    threads = integer("threads", threads, 1, 1024)
    return depth, trim, margin, threads


def _check_result(result: Any) -> _Cloud:
    """The arrays of a CompletionResult, checked once: InputError naming what is wrong."""
    need = ("points", "completed_mask", "confidence", "normals", "frame")
    missing = [a for a in need if not hasattr(result, a)]
    if missing:
        raise InputError(f"reconstruct_mesh wants a CompletionResult (from complete or "
                         f"complete_points), got a {type(result).__name__} without "
                         f"{', '.join(missing)}")
    pts = np.asarray(result.points)
    if pts.ndim != 2 or pts.shape[1] != 3 or pts.dtype.kind not in "fiu":
        raise InputError(f"the result's points must be an (n, 3) array of numbers, got shape "
                         f"{pts.shape} of {pts.dtype}")
    n = pts.shape[0]
    if n < MIN_MESH_POINTS:
        raise TooFewPointsError(f"the result holds {n} point(s); a surface needs at least "
                                f"{MIN_MESH_POINTS}")
    pts = np.ascontiguousarray(pts, dtype=np.float64)
    bad = ~np.isfinite(pts).all(axis=1)
    if bad.any():
        raise InputError(f"{int(bad.sum())} of the result's points have NaN or inf "
                         f"coordinates (the first is row {int(np.argmax(bad))})")
    mask = np.asarray(result.completed_mask)
    if mask.shape != (n,) or mask.dtype != np.bool_:
        raise InputError(f"the result's completed_mask must be ({n},) bool like its points, "
                         f"got shape {mask.shape} of {mask.dtype}")
    conf = np.asarray(result.confidence, dtype=np.float64)
    if conf.shape != (n,) or not (np.isfinite(conf) & (conf >= 0) & (conf <= 1)).all():
        raise InputError(f"the result's confidence must be ({n},) values in [0, 1], got shape "
                         f"{conf.shape}")
    nrm = None
    if result.normals is not None:
        nrm = np.array(result.normals, dtype=np.float64)
        if nrm.shape != (n, 3):
            raise InputError(f"the result's normals must be ({n}, 3) like its points, got "
                             f"{nrm.shape}")
    centre = np.asarray(getattr(result.frame, "centre", None), dtype=np.float64)
    if centre.shape != (3,) or not np.isfinite(centre).all():
        raise InputError(f"the result's frame.centre must be three finite numbers, got "
                         f"{getattr(result.frame, 'centre', None)!r}")
    # a flat or straight cloud has no inside for Poisson to close
    sv = np.linalg.svd(pts - pts.mean(axis=0), compute_uv=False)
    if not sv[0] > 0 or sv[2] <= 1e-9 * sv[0]:
        kind = "identical" if not sv[0] > 0 else ("collinear" if sv[1] <= 1e-9 * sv[0]
                                                  else "coplanar")
        raise DegenerateCloudError(f"the result's {n} points are {kind}: they bound no volume "
                                   "that a closed surface could wrap")
    return _Cloud(pts, mask.copy(), conf.copy(), nrm, centre.copy())


# ---------------------------------------------------------------------------- trimming

def _keep_vertices(v: np.ndarray, t: np.ndarray, keep: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The mesh with only the triangles whose three vertices are kept and are distinct,
    and only the vertices those triangles use (in their old order). Returns (vertices,
    triangles, old index of each vertex)."""
    tri = t[keep[t].all(axis=1)]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    used = np.zeros(v.shape[0], dtype=bool)
    used[tri.ravel()] = True
    old = np.flatnonzero(used)
    new_of = np.full(v.shape[0], -1, dtype=np.int64)
    new_of[old] = np.arange(old.size)
    return v[old], new_of[tri], old


def _small_pieces(n_vertices: int, tri: np.ndarray) -> np.ndarray:
    """(k,) bool, the vertices of connected pieces with fewer than MIN_PIECE_SHARE of the
    triangles."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    if tri.shape[0] == 0:
        return np.zeros(n_vertices, dtype=bool)
    rows = np.concatenate([tri[:, 0], tri[:, 1], tri[:, 2]])
    cols = np.concatenate([tri[:, 1], tri[:, 2], tri[:, 0]])
    graph = coo_matrix((np.ones(rows.size, dtype=np.int8), (rows, cols)),
                       shape=(n_vertices, n_vertices))
    _, label = connected_components(graph, directed=False)
    per_piece = np.bincount(label[tri[:, 0]], minlength=label.max() + 1)
    small = per_piece < MIN_PIECE_SHARE * tri.shape[0]
    small[np.argmax(per_piece)] = False       # never the largest piece
    return small[label]


def _boundary_edges(tri: np.ndarray) -> int:
    """Edges with one triangle: 0 for a closed surface."""
    e = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    _, count = np.unique(e, axis=0, return_counts=True)
    return int((count == 1).sum())


def _vertex_normals(v: np.ndarray, tri: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """(k, 3) unit area-weighted vertex normals (summed in a fixed order, so the same
    mesh gives the same bits); ``fallback`` where the faces around a vertex cancel."""
    face = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    acc = np.zeros_like(v)
    for k in range(3):
        np.add.at(acc, tri[:, k], face)
    out, ok = _unit(acc)
    out[~ok] = fallback[~ok]
    return out


# ------------------------------------------------------------------------ reconstruct

def reconstruct_mesh(result: Any, *, depth: int = 9, trim: float | None = 0.01,
                     margin: float = 0.02, threads: int = 1) -> MeshResult:
    """A closed-as-possible triangle surface of a completed cloud (screened Poisson).

    Parameters
    ----------
    result : CompletionResult, from :func:`o3d_cpun.complete` or
        :func:`o3d_cpun.complete_points`; all of its points (observed and completed) are
        the samples.
    depth : int, 1 to 12; the octree depth of the Poisson solve (a grid of at most
        2**depth cells along the longest side).
    trim : float in [0, 1) or None; vertices below this quantile of the Poisson density
        (the least supported by points) are removed where they lie farther than
        :data:`TRIM_SPACINGS` point spacings from every point. 0 or None keeps them.
    margin : float >= 0; vertices outside the cloud's axis-aligned bounding box enlarged
        by this share of its diagonal on every side are removed.
    threads : int >= 1; threads of the Poisson solve. One gives the same bits on every
        run; more are faster but Open3D's parallel solve then differs in the last digits.

    Returns
    -------
    MeshResult
        ``vertices`` (k, 3) float64, ``triangles`` (t, 3) int64, ``vertex_normals``,
        per-vertex ``completed`` and ``confidence`` (those of the nearest cloud point),
        ``triangle_completed`` (a majority of its vertices completed) and a ``report``.

    Raises
    ------
    ImportError : open3d is not installed (``pip install 'o3d-cpun[open3d]'``).
    ConfigError : a bad ``depth``, ``trim``, ``margin`` or ``threads``.
    InputError : not a completion result, or arrays of the wrong shape or content.
    TooFewPointsError : fewer than :data:`MIN_MESH_POINTS` points.
    DegenerateCloudError : identical, collinear or coplanar points, or nothing left of the
        surface after trimming.
    """
    t0 = time.perf_counter()
    depth, trim, margin, threads = _check_options(depth, trim, margin, threads)
    cloud = _check_result(result)
    from ..optional import import_open3d
    o3d = import_open3d()
    from scipy.spatial import cKDTree

    pts = cloud.points
    normals, normals_from = _oriented_normals(o3d, cloud)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd.normals = o3d.utility.Vector3dVector(normals)
    surface, density = o3d.geometry.TriangleMesh.create_from_point_cloud_poisson(
        pcd, depth=depth, n_threads=threads)
    v = np.asarray(surface.vertices, dtype=np.float64).copy()
    t = np.asarray(surface.triangles, dtype=np.int64).copy()
    density = np.asarray(density, dtype=np.float64)
    if v.shape[0] == 0 or t.shape[0] == 0:
        raise DegenerateCloudError(f"the screened Poisson reconstruction of the {len(pts)} "
                                   f"points at depth {depth} has no triangles")

    tree = cKDTree(pts)
    low = np.zeros(v.shape[0], dtype=bool)
    if trim > 0:
        gaps = tree.query(pts, k=2)[0][:, 1]
        gaps = gaps[gaps > 0]                 # repeated points are no spacing
        spacing = float(np.median(gaps)) if gaps.size else 0.0
        far = tree.query(v, k=1)[0] > TRIM_SPACINGS * spacing
        low = far & (density < np.quantile(density, trim))
    diag = float(np.linalg.norm(pts.max(axis=0) - pts.min(axis=0)))
    lo, hi = pts.min(axis=0) - margin * diag, pts.max(axis=0) + margin * diag
    outside = ~np.all((v >= lo) & (v <= hi), axis=1)
    v, t, _ = _keep_vertices(v, t, ~(low | outside))
    small = _small_pieces(v.shape[0], t)
    v, t, _ = _keep_vertices(v, t, ~small)
    if t.shape[0] == 0:
        raise DegenerateCloudError(
            f"nothing of the Poisson surface is left to mesh: trimming (trim={trim}, "
            f"margin={margin}) removed all of it; lower trim or raise margin")

    _, nearest = tree.query(v, k=1)
    completed = cloud.completed[nearest]
    confidence = cloud.confidence[nearest]
    vertex_normals = _vertex_normals(v, t, normals[nearest])
    tri_completed = completed[t].sum(axis=1) >= 2
    report = {"depth": depth, "trim": trim, "margin": margin, "threads": threads,
              "normals": normals_from, "poisson_vertices": int(density.shape[0]),
              "removed_low_density": int(low.sum()),
              "removed_outside_box": int((outside & ~low).sum()),
              "removed_small_pieces": int(small.sum()),
              "vertices": int(v.shape[0]), "triangles": int(t.shape[0]),
              "boundary_edges": _boundary_edges(t),
              "seconds": time.perf_counter() - t0}
    return MeshResult(vertices=v, triangles=t, vertex_normals=vertex_normals,
                      completed=completed, confidence=confidence,
                      triangle_completed=tri_completed, report=report)
