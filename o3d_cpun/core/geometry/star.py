"""How far a cloud is from star-shaped about its centre."""

from __future__ import annotations

import numpy as np

from .grid import make_grid

__all__ = ["non_star_share", "separate_pieces", "piece_labels"]


def non_star_share(theta: np.ndarray, phi: np.ndarray, r: np.ndarray,
                   points_per_cell: float = 12.0, gap: float = 0.2,
                   min_count: int = 4) -> float:
    """Share (0..1) of occupied directions whose observed radii disagree.

    Directions are binned on a fine equal-area grid; a cell holding at least ``min_count``
    points disagrees when its sorted radii have a gap larger than ``gap`` times their
    median, that is two separate surfaces along the same directions (a mug handle, the
    far side of an ear). A smooth surface seen at a grazing angle spreads its radii
    without such a gap, so it is not counted.
    """
    if r.shape[0] == 0:
        return 0.0
    g = make_grid(r.shape[0], 0, points_per_cell)
    i, j = g.cell_of(theta, phi)
    cell = i * g.n_phi + j
    order = np.lexsort((r, cell))
    c, rs = cell[order], r[order]
    start = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    counts = np.diff(np.r_[start, c.shape[0]])
    big = counts >= min_count
    if not big.any():
        return 0.0
    steps = np.diff(rs)
    same = c[1:] == c[:-1]
    steps = np.where(same, steps, 0.0)
    # largest gap within each cell, relative to the cell's median radius
    cell_id = np.repeat(np.arange(start.shape[0]), counts)
    max_gap = np.zeros(start.shape[0])
    np.maximum.at(max_gap, cell_id[1:], steps)
    med = rs[start + counts // 2]
    disagree = (max_gap > gap * med) & big
    return float(disagree.sum() / big.sum())


#: :func:`separate_pieces` looks at a seeded subsample of at most this many points.
PIECES_SAMPLE = 20_000
#: Points closer than this many times the subsample's median spacing are connected.
PIECES_GAP = 6.0
#: A piece counts when it holds at least this share of the points (specks of outliers
#: do not make a cloud two objects).
PIECES_MIN_SHARE = 0.05
#: Seed offset of the subsample (its own stream: the completion's draws are unchanged).
PIECES_SEED = 0x91EC


def separate_pieces(points: np.ndarray, seed: int = 0) -> list[int]:
    """The sizes (in points of the subsample, largest first) of the cloud's separate pieces:
    the connected components of the points at a few times their spacing that hold at
    least ``PIECES_MIN_SHARE`` of them. One entry for a single object; two or more for a
    cloud of separate objects, which no single radial function describes."""
    return _components(points, seed)[0]


def piece_labels(points: np.ndarray, seed: int = 0) -> np.ndarray:
    """(n,) int64: the separate piece of each point of ``points`` (n, 3), 0 for the
    largest piece of :func:`separate_pieces`, 1 for the next and so on, -1 for the
    specks below ``PIECES_MIN_SHARE`` (each point takes the piece of its nearest point
    in the subsample)."""
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64)
    sizes, sample, labels = _components(p, seed)
    if sample is None:
        return np.zeros(p.shape[0], dtype=np.int64)
    _, near = cKDTree(sample).query(p)
    return labels[near]


def _components(points: np.ndarray, seed: int
                ) -> tuple[list[int], np.ndarray | None, np.ndarray | None]:
    """The piece sizes (largest first), the subsample (k, 3) and its labels (k,) (the
    piece's rank, -1 for specks); None for both when the cloud is too small or too
    degenerate to split."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    p = np.asarray(points, dtype=np.float64)
    if p.shape[0] > PIECES_SAMPLE:
        rng = np.random.default_rng([seed, PIECES_SEED])
        p = p[np.sort(rng.choice(p.shape[0], PIECES_SAMPLE, replace=False))]
    if p.shape[0] < 3:
        return [int(p.shape[0])], None, None
    tree = cKDTree(p)
    d, _ = tree.query(p, k=2)
    spacing = float(np.median(d[:, 1]))
    if not spacing > 0:
        return [int(p.shape[0])], None, None
    pairs = tree.query_pairs(PIECES_GAP * spacing, output_type="ndarray")
    n = p.shape[0]
    graph = coo_matrix((np.ones(pairs.shape[0], dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
                       shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    counts = np.bincount(labels)
    order = np.argsort(-counts, kind="stable")
    big = order[counts[order] >= PIECES_MIN_SHARE * n]
    if big.size == 0:
        big = order[:1]
    rank = np.full(counts.shape[0], -1, dtype=np.int64)
    rank[big] = np.arange(big.size)
    return [int(counts[b]) for b in big], p, rank[labels]
