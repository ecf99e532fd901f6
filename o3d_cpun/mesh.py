"""A triangle surface of a completed cloud: Open3D's screened Poisson reconstruction of the
augmented cloud, trimmed to the cloud's extent, with per-vertex completion flags.

>>> from o3d_cpun import complete_points
>>> from o3d_cpun.mesh import reconstruct_mesh, write_mesh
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
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path
from .colors import COMPLETED_COLOR, OBSERVED_COLOR, check_color
from .errors import (CloudFileError, ConfigError, DegenerateCloudError, InputError,
                     TooFewPointsError)

__all__ = ["MeshResult", "reconstruct_mesh", "to_open3d_mesh", "write_mesh",
           "MIN_MESH_POINTS", "NORMAL_NEIGHBOURS", "ORIENT_NEIGHBOURS", "TRIM_SPACINGS",
           "MIN_PIECE_SHARE", "MAX_DEPTH"]

#: Fewer points than this make no surface worth a reconstruction.
MIN_MESH_POINTS = 10
#: Neighbours of the normal estimate for points without normals.
NORMAL_NEIGHBOURS = 30
#: Neighbours of the graph along which estimated normals are oriented consistently.
ORIENT_NEIGHBOURS = 15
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


@dataclass(frozen=True, eq=False)
class MeshResult:
    """A reconstructed surface of a completed cloud (:func:`reconstruct_mesh`).

    Attributes
    ----------
    vertices : (k, 3) float64, in the cloud's units.
    triangles : (t, 3) int64, indices into ``vertices``, wound so that the face normals
        point out of the object.
    vertex_normals : (k, 3) float64, unit, outward (area-weighted face normals).
    completed : (k,) bool, True where the vertex's nearest cloud point is a completed one.
    confidence : (k,) float64 in [0, 1], the confidence of the vertex's nearest cloud point
        (1 near observed points).
    triangle_completed : (t,) bool, True where at least two of the triangle's three
        vertices are completed (the majority), so the completed triangles cover the filled
        hole up to the seam instead of stopping one triangle short of it.
    report : dict; ``depth``, ``trim``, ``margin``, ``threads``, ``normals`` (how many
        normals came from the result, how many were estimated and, where some were, how
        they were ``oriented``), ``poisson_vertices``
        (before trimming), ``removed_low_density``, ``removed_outside_box``,
        ``removed_small_pieces`` (vertices), ``vertices``, ``triangles``,
        ``boundary_edges`` (edges of one triangle: 0 for a closed surface) and ``seconds``.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    vertex_normals: np.ndarray
    completed: np.ndarray
    confidence: np.ndarray
    triangle_completed: np.ndarray
    report: dict = field(default_factory=dict)

    @property
    def n_vertices(self) -> int:
        return int(self.vertices.shape[0])

    @property
    def n_triangles(self) -> int:
        return int(self.triangles.shape[0])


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


@dataclass(frozen=True)
class _Cloud:
    points: np.ndarray          # (n, 3) float64
    completed: np.ndarray       # (n,) bool
    confidence: np.ndarray      # (n,) float64
    normals: np.ndarray | None  # (n, 3) float64
    centre: np.ndarray          # (3,) float64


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


# ---------------------------------------------------------------------------- normals

def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows scaled to unit length, rows that could be: finite and non-zero)."""
    with np.errstate(invalid="ignore", over="ignore"):
        length = np.linalg.norm(v, axis=1)
        ok = np.isfinite(length) & (length > 1e-300)
        out = np.zeros_like(v)
        out[ok] = v[ok] / length[ok, None]
    return out, ok


def _oriented_normals(o3d: Any, cloud: _Cloud) -> tuple[np.ndarray, dict]:
    """(n, 3) unit outward normals and where they came from.

    The fitted surface's normals (completed points) are outward already. The input's
    (observed points) may be wound inward as a whole, so they are negated together when
    most of them point towards the centre; one sign for all keeps a consistently oriented
    set consistent on folds that are not star-shaped. Rows without a usable normal get an
    estimate, oriented consistently over the cloud (a tangent-plane propagation) and then
    given the one sign that agrees with the normals the result has, or, without any,
    that turns most of them away from the centre. On the Stanford bunny that gets 99.99 %
    of the signs right where turning each normal away from the centre gets 90 % (its ears
    and chin face the centre)."""
    pts, n = cloud.points, cloud.points.shape[0]
    out = np.zeros((n, 3))
    have = np.zeros(n, dtype=bool)
    if cloud.normals is not None:
        out, have = _unit(cloud.normals)
        seen = have & ~cloud.completed
        if seen.any():
            inward = np.einsum("ij,ij->i", out[seen], pts[seen] - cloud.centre) < 0
            if inward.mean() > 0.5:
                out[~cloud.completed] *= -1.0
    where = {"from_result": int(have.sum()), "estimated": int((~have).sum())}
    if have.all():
        return out, where
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(min(NORMAL_NEIGHBOURS, n - 1)))
    radial, _ = _unit(pts - cloud.centre)
    try:
        pcd.orient_normals_consistent_tangent_plane(min(ORIENT_NEIGHBOURS, n - 1))
        where["oriented"] = "consistent tangent plane"
    except RuntimeError:       # Open3D refuses clouds whose neighbour graph it cannot span
        where["oriented"] = "away from the centre"
    est, ok = _unit(np.asarray(pcd.normals))
    if where["oriented"] == "consistent tangent plane":
        ref = have & ok
        agree = (np.einsum("ij,ij->i", est[ref], out[ref]) if ref.any()
                 else np.einsum("ij,ij->i", est[ok], radial[ok])) > 0
        if agree.mean() < 0.5:
            est = -est
    else:
        est[np.einsum("ij,ij->i", est, radial) < 0] *= -1.0
    # a point whose neighbours are all one point has no plane: point it away from the
    # centre (Poisson needs a direction for every sample)
    est[~ok] = radial[~ok]
    out[~have] = est[~have]
    return out, where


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
    from .open3d_adapter import import_open3d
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


# -------------------------------------------------------------------------- outputs

def _check_mesh(mesh: Any, what: str) -> MeshResult:
    if not isinstance(mesh, MeshResult):
        raise InputError(f"{what} wants a MeshResult (from reconstruct_mesh), got a "
                         f"{type(mesh).__name__}")
    return mesh


def _vertex_colors(mesh: MeshResult, completed_color: Any, observed_color: Any) -> np.ndarray:
    done = np.asarray(check_color("completed_color", completed_color), dtype=np.float64)
    seen = np.asarray(check_color("observed_color", observed_color), dtype=np.float64)
    return np.where(mesh.completed[:, None], done, seen)


def to_open3d_mesh(mesh_result: MeshResult, *, completed_color: Any = COMPLETED_COLOR,
                   observed_color: Any = OBSERVED_COLOR):
    """The surface as an ``open3d.geometry.TriangleMesh``: vertices, triangles, vertex
    normals and vertex colours, ``completed_color`` (RGB in [0, 1], orange by default)
    for completed vertices and ``observed_color`` (blue-grey) for the others.

    Raises ImportError without open3d, InputError for anything but a MeshResult,
    ConfigError for a bad colour."""
    mesh = _check_mesh(mesh_result, "to_open3d_mesh")
    colors = _vertex_colors(mesh, completed_color, observed_color)
    from .open3d_adapter import import_open3d
    o3d = import_open3d()
    out = o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices),
                                    o3d.utility.Vector3iVector(mesh.triangles.astype(np.int32)))
    out.vertex_normals = o3d.utility.Vector3dVector(mesh.vertex_normals)
    out.vertex_colors = o3d.utility.Vector3dVector(colors)
    return out


def write_mesh(path: str | os.PathLike, mesh_result: MeshResult, *,
               completed_color: Any = COMPLETED_COLOR,
               observed_color: Any = OBSERVED_COLOR) -> Path:
    """Write the surface to ``path`` as a binary PLY (little-endian), atomically.

    Per vertex: ``x y z`` and ``nx ny nz`` (double), ``red green blue`` (uchar;
    ``completed_color`` for completed vertices, ``observed_color`` for the others),
    ``completed`` (uchar, 1 for a completed vertex) and ``confidence`` (float, in [0, 1]),
    their copies ``scalar_completed`` and ``scalar_confidence`` (the properties CloudCompare
    opens as scalar fields) and ``quality`` = confidence (MeshLab's per-vertex scalar),
    as :func:`o3d_cpun.write_completed` writes them for clouds. Per face: ``vertex_indices``
    (a list of three ints) and ``completed`` (uchar, ``triangle_completed``). Open3D,
    PyMeshLab, CloudCompare and Blender read it.

    Returns the path. Raises CloudFileError for a suffix other than .ply or a failed
    write, InputError for anything but a MeshResult, ConfigError for a bad colour.
    """
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise CloudFileError(f"{path}: a mesh is written as .ply, not "
                             f"{path.suffix or '(no suffix)'!r}")
    mesh = _check_mesh(mesh_result, "write_mesh")
    rgb = np.round(_vertex_colors(mesh, completed_color, observed_color) * 255).astype(np.uint8)
    k, nt = mesh.n_vertices, mesh.n_triangles
    if k and mesh.triangles.max(initial=0) >= 2 ** 31:
        raise InputError(f"a PLY face holds 32-bit vertex indices; the mesh has {k} vertices")
    flag = mesh.completed.astype(np.uint8)
    conf = mesh.confidence.astype(np.float32)
    cols = [("x", mesh.vertices[:, 0]), ("y", mesh.vertices[:, 1]), ("z", mesh.vertices[:, 2]),
            ("nx", mesh.vertex_normals[:, 0]), ("ny", mesh.vertex_normals[:, 1]),
            ("nz", mesh.vertex_normals[:, 2]),
            ("red", rgb[:, 0]), ("green", rgb[:, 1]), ("blue", rgb[:, 2]),
            ("completed", flag), ("confidence", conf),
            ("scalar_completed", flag), ("scalar_confidence", conf), ("quality", conf)]
    names = {"f8": "double", "f4": "float", "u1": "uchar"}
    vertex = np.empty(k, np.dtype([(name, "<" + a.dtype.str[1:]) for name, a in cols]))
    for name, a in cols:
        vertex[name] = a
    face = np.empty(nt, np.dtype([("n", "u1"), ("vertex_indices", "<i4", (3,)),
                                  ("completed", "u1")]))
    face["n"] = 3
    face["vertex_indices"] = mesh.triangles
    face["completed"] = mesh.triangle_completed
    head = ["ply", "format binary_little_endian 1.0", "comment written by o3d-cpun",
            f"element vertex {k}"]
    head += [f"property {names[a.dtype.str[1:]]} {name}" for name, a in cols]
    head += [f"element face {nt}", "property list uchar int vertex_indices",
             "property uchar completed", "end_header"]
    try:
        with atomic_path(path) as tmp:
            with open(tmp, "wb") as f:
                f.write(("\n".join(head) + "\n").encode("ascii"))
                f.write(vertex.tobytes())
                f.write(face.tobytes())
    except OSError as e:
        raise CloudFileError(f"{path}: the mesh could not be written: {e}") from e
    return path
