"""Stray points: points far from the rest of the cloud (a scanner's flyers, a stray return).

A point is stray when its distance to its :data:`STRAY_NEIGHBOURS`-th nearest neighbour
is more than :data:`STRAY_FACTOR` times the cloud's median such distance: the statistic
of Open3D's ``remove_statistical_outlier`` and PDAL's ``filters.outlier``, with a factor
far above the density changes of one scan, so that a real scan has none. A group of
fewer than ``STRAY_NEIGHBOURS + 1`` points far from everything is stray as a whole. The
completion keeps stray points as observed points but leaves them out of its centre, its
fit and its detection (one point at 1e5 would otherwise move the centre and the scale,
and the holes it seems to open would be filled with a shell of invented points).
"""

from __future__ import annotations

import numpy as np

__all__ = ["stray_points", "STRAY_NEIGHBOURS", "STRAY_FACTOR", "STRAY_SAMPLE"]

#: The neighbour whose distance measures how far a point is from the rest.
STRAY_NEIGHBOURS = 8
#: Stray above this multiple of the median distance to that neighbour: a scanner's flyer
#: lies thousands of times farther out; an isolated point of a real scan's mesh sample
#: reaches about 30 (the shared bunny's and bottle's), and 20 flagged one.
STRAY_FACTOR = 100.0
#: Distances are measured to a seeded sample of at most this many points (a 10-million-
#: point cloud costs a query against a small tree, not a tree of its own).
STRAY_SAMPLE = 20_000
#: Points queried at a time (the neighbours' distances of 10 million points at once would
#: take 0.7 GB).
_CHUNK = 262_144


def stray_points(points: np.ndarray, seed: int = 0) -> np.ndarray:
    """(n,) bool: the points of ``points`` (n, 3) far from the rest of the cloud.

    All False for clouds of at most ``STRAY_NEIGHBOURS + 1`` points and where the median
    distance is 0 (more than half the points duplicated): nothing to measure against."""
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64)
    n = p.shape[0]
    out = np.zeros(n, dtype=bool)
    k = STRAY_NEIGHBOURS
    if n <= k + 1:
        return out
    if n > STRAY_SAMPLE:
        rng = np.random.default_rng(seed)
        rows = np.sort(rng.choice(n, STRAY_SAMPLE, replace=False))
    else:
        rows = np.arange(n)
    member = np.zeros(n, dtype=bool)
    member[rows] = True
    tree = cKDTree(p[rows])
    dist = np.empty(n)
    for s in range(0, n, _CHUNK):
        d, _ = tree.query(p[s:s + _CHUNK], k=k + 1)
        # a sample point finds itself at distance 0 first: its k-th neighbour is one on
        dist[s:s + _CHUNK] = np.where(member[s:s + _CHUNK], d[:, k], d[:, k - 1])
    ref = float(np.median(dist[rows]))
    if not ref > 0:
        return out
    return dist > STRAY_FACTOR * ref
