"""Rims: the edges of a cloud's holes, found without a centre, and the local centre behind each.

An observed point lies on a rim when its neighbours, seen in its tangent plane, leave a
wide angular gap (:func:`boundary_points`); rim points close together make one
:class:`Rim` (:func:`find_rims`). :func:`rim_occluded_share` says whether the global centre
sees the rim's hole, :func:`rim_closed_share` whether the global pass closed it, and
:func:`local_patch` places a local centre just behind the rim with the points it sees.
:mod:`o3d_cpun.core.centres` completes the hidden holes about these centres.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Rim", "boundary_points", "find_rims", "rim_occluded_share", "rim_closed_share",
           "local_patch", "facing"]

#: Neighbours of each point that decide whether it lies on the surface's edge.
RIM_NEIGHBOURS = 30
#: A point is on a rim when its neighbours, seen in its tangent plane, leave an angular
#: gap wider than this (an interior point's widest gap stays well under it).
RIM_GAP_DEG = 120.0
#: Rims of fewer points are noise (a few points of a sparse patch).
RIM_MIN_POINTS = 20
#: A rim counts as closed by the global pass when at least this share of its points has a
#: completed point within RIM_REACH spacings.
RIM_CLOSED_SHARE = 0.3
#: A rim needs a local centre when at least this share (a quarter) of the points along its
#: hole's directions from the global centre lie at another depth than the rim (the hole
#: is hidden behind, or in front of, another part of the surface).
RIM_OCCLUDED_SHARE = 0.25
#: Depths differing by more than this share of the rim's distance are another surface.
RIM_DEPTH_GAP = 0.2
#: How near (in observed spacings) a completed point must come to a rim point to close it.
RIM_REACH = 4.0
#: Rim points closer than this many spacings belong to one rim.
RIM_LINK = 8.0


@dataclass(frozen=True)
class Rim:
    """One hole's edge, found without a centre.

    Attributes
    ----------
    index : (k,) int64, rows (of the points given to :func:`find_rims`) on this rim.
    centroid : (3,) float64.
    normal : (3,) float64, unit: the side of the rim the hole lies on (away from the
        observed surface next to it).
    radius : float, RMS distance of the rim's points from its centroid.
    """

    index: np.ndarray
    centroid: np.ndarray
    normal: np.ndarray
    radius: float


#: :func:`boundary_points` looks at this many points at a time (their neighbours' offsets
#: take about 1.5 kB a point: a 10-million-point cloud at once would take 15 GB).
BOUNDARY_CHUNK = 65_536


def boundary_points(p: np.ndarray, k: int = RIM_NEIGHBOURS, gap_deg: float = RIM_GAP_DEG,
                    tree=None) -> tuple[np.ndarray, float]:
    """Which points lie on the surface's edge, and the median spacing.

    ``p`` (n, 3) float64. Each point's ``k`` nearest neighbours are projected onto its
    tangent plane (their principal plane); the point is on the edge when the widest angle
    between consecutive neighbours exceeds ``gap_deg``. Returns ``(edge (n,) bool,
    spacing)``. Runs in chunks of ``BOUNDARY_CHUNK`` points (the same answer). ``tree``: a
    ``cKDTree`` of ``p``, when the caller has one."""
    from scipy.spatial import cKDTree

    n = p.shape[0]
    edge = np.zeros(n, dtype=bool)
    k = min(k, n - 1)                    # a cloud of fewer points: all its other points
    if k < 3:
        return edge, 0.0                 # no tangent plane to see a gap in
    if tree is None:
        tree = cKDTree(p)
    nearest = np.empty(n)
    for s in range(0, n, BOUNDARY_CHUNK):
        q = p[s:s + BOUNDARY_CHUNK]
        d, nb = tree.query(q, k=k + 1)
        d, nb = d[:, 1:], nb[:, 1:]
        nearest[s:s + BOUNDARY_CHUNK] = d[:, 0]
        rel = p[nb] - q[:, None, :]                      # (chunk, k, 3)
        cov = np.einsum("nki,nkj->nij", rel, rel)
        _, vec = np.linalg.eigh(cov)                     # ascending: vec[..., 0] the normal
        u, v = vec[:, :, 2], vec[:, :, 1]
        a = np.arctan2(np.einsum("nki,ni->nk", rel, v), np.einsum("nki,ni->nk", rel, u))
        a = np.sort(a, axis=1)
        gaps = np.diff(np.concatenate([a, a[:, :1] + 2 * np.pi], axis=1), axis=1)
        edge[s:s + BOUNDARY_CHUNK] = gaps.max(axis=1) > np.radians(gap_deg)
    return edge, float(np.median(nearest))


def find_rims(p: np.ndarray, min_points: int = RIM_MIN_POINTS) -> tuple[list[Rim], float]:
    """The rims of the holes in ``p`` (n, 3) float64, largest first, and the spacing:
    edge points (:func:`boundary_points`) linked within ``RIM_LINK`` spacings, groups of at
    least ``min_points``. A rim's normal points away from the observed surface within
    two rim radii of its centroid."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    tree = cKDTree(p)
    edge, spacing = boundary_points(p, tree=tree)
    idx = np.flatnonzero(edge)
    if idx.size < min_points or not spacing > 0:
        return [], spacing
    e = p[idx]
    pairs = cKDTree(e).query_pairs(RIM_LINK * spacing, output_type="ndarray")
    g = coo_matrix((np.ones(pairs.shape[0], dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
                   shape=(idx.size, idx.size))
    _, labels = connected_components(g, directed=False)
    rims = []
    for lab in np.argsort(-np.bincount(labels)):
        members = idx[labels == lab]
        if members.size < min_points:
            break
        rp = p[members]
        c = rp.mean(axis=0)
        radius = float(np.sqrt(((rp - c) ** 2).sum(axis=1).mean()))
        # the rim's plane: its least principal axis; the hole lies on the side the nearby
        # surface does not
        _, _, vt = np.linalg.svd(rp - c, full_matrices=False)
        nrm = vt[2]
        near = p[tree.query_ball_point(c, 2.0 * radius)]
        side = float(np.mean((near - c) @ nrm)) if near.shape[0] else 0.0
        if side > 0:
            nrm = -nrm
        rims.append(Rim(index=members.astype(np.int64), centroid=c, normal=nrm,
                        radius=radius))
    return rims, spacing


def rim_occluded_share(p: np.ndarray, rim: Rim, centre: np.ndarray) -> float:
    """Share (0..1) of the observed points of ``p`` whose direction from ``centre`` lies
    within the rim's angular hull (its hole's directions) and whose distance differs
    from the rim's by more than ``RIM_DEPTH_GAP``: the hole is hidden behind another part
    of the surface from there (0 when no point lies along the hole)."""
    from scipy.spatial import Delaunay, QhullError, cKDTree

    d = p - centre
    r = np.linalg.norm(d, axis=1)
    ok = r > 0
    u = np.zeros_like(d)
    u[ok] = d[ok] / r[ok, None]
    m = u[rim.index].mean(axis=0)
    if not np.linalg.norm(m) > 0:
        return 0.0
    m /= np.linalg.norm(m)
    a = np.cross(m, [0.0, 0.0, 1.0] if abs(m[2]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(m, a)
    front = ok & (u @ m > 0.1)
    if not front[rim.index].all():
        return 0.0
    # gnomonic projection about the rim's mean direction: the hull of the rim's directions
    plane = lambda v: np.stack([v @ a, v @ b], axis=1) / (v @ m)[:, None]  # noqa: E731
    try:
        hull = Delaunay(plane(u[rim.index]))
    except (QhullError, ValueError):
        return 0.0
    along = np.flatnonzero(front)
    along = np.setdiff1d(along[hull.find_simplex(plane(u[along])) >= 0], rim.index)
    if along.size == 0:
        return 0.0
    # each compared with the rim point nearest in direction (the rim's depth varies
    # round an elongated object)
    _, k = cKDTree(plane(u[rim.index])).query(plane(u[along]))
    depth = r[rim.index][k]
    return float(np.mean(np.abs(r[along] - depth) > RIM_DEPTH_GAP * depth))


def rim_closed_share(p: np.ndarray, rim: Rim, new: np.ndarray, spacing: float) -> float:
    """Share (0..1) of the rim's points with a completed point of ``new`` (m, 3) within
    ``RIM_REACH`` spacings."""
    if new.shape[0] == 0:
        return 0.0
    from scipy.spatial import cKDTree
    d, _ = cKDTree(new).query(p[rim.index], distance_upper_bound=RIM_REACH * spacing)
    return float(np.isfinite(d).mean())


#: The local centre lies this many rim radii behind the rim's centroid.
CENTRE_DEPTH = 0.5
#: The local patch: observed points within this many rim radii of the rim's centroid.
PATCH_RADIUS = 3.0
#: Along one direction from the local centre only the nearest surface is kept: points
#: beyond the nearest radius by more than this share of it are hidden.
VISIBLE_GAP = 0.2


def local_patch(p: np.ndarray, rim: Rim, depth: float = CENTRE_DEPTH,
                radius: float = PATCH_RADIUS) -> tuple[np.ndarray, np.ndarray]:
    """The local centre of ``rim`` and the rows of ``p`` (n, 3) it sees: the centre is
    ``depth`` rim radii behind the rim's centroid (against its normal); the patch is the
    points within ``radius`` rim radii of the rim's centroid that are the nearest surface
    along their direction (on a grid of about 12 points per cell). Returns
    ``(centre (3,), rows (k,) int64)``."""
    from .grid import make_grid
    from .spherical import to_spherical

    c = rim.centroid - depth * rim.radius * rim.normal
    d = np.linalg.norm(p - rim.centroid, axis=1)
    rows = np.flatnonzero((d < radius * rim.radius) & (np.linalg.norm(p - c, axis=1) > 0))
    if rows.size == 0:
        return c, rows
    s = to_spherical(p[rows], centre=c)
    g = make_grid(len(s), 0, 12.0)
    i, j = g.cell_of(s.theta, s.phi)
    cell = i * g.n_phi + j
    nearest = np.full(g.n_theta * g.n_phi, np.inf)
    np.minimum.at(nearest, cell, s.r)
    seen = s.r <= (1.0 + VISIBLE_GAP) * nearest[cell]
    return c, rows[s.index[seen]]


def facing(normal: np.ndarray) -> np.ndarray:
    """(3, 3) orthonormal rotation taking ``normal`` to +x (the hole at theta = 90 deg,
    phi = 0: off the poles and the seam)."""
    n = normal / np.linalg.norm(normal)
    a = np.array([0.0, 0.0, 1.0]) if abs(n[2]) < 0.9 else np.array([0.0, 1.0, 0.0])
    b = np.cross(n, a)
    b /= np.linalg.norm(b)
    return np.stack([n, b, np.cross(n, b)])
