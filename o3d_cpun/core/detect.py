"""Find the missing part of a cloud by point density on a (theta, phi) grid (paper section 2.5).

The grid has equal-area cells: ``n_theta`` bands equal in cos(theta) (so every band covers
the same solid angle) times ``n_phi`` equal azimuth sectors. Counts are then densities per
unit solid angle up to one constant, and a pole is never called missing for being small.

A cell is missing when its count is below ``threshold`` times the mean count of its
neighbourhood (paper 2.5); next to a missing cell, below twice that (a hole's edge cuts
cells in part). Neighbours wrap around in phi and not in theta. A large hole
has no occupied neighbours in its middle, so the rule is iterated: cells found missing
leave the neighbourhood means, and a cell whose neighbourhood holds too few
non-missing cells looks further out (a window that grows until it reaches the rim). The
hole therefore grows inward from its rim until the whole of it is found.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import ndimage

from ..errors import InputError
from .geometry.grid import Detection, Grid, MissingRegion, grow_cells, make_grid

__all__ = ["detect_missing", "detect_holes", "missing_share", "restrict_regions", "keep_regions",
           # the grid's types, defined in .grid, as the detection returns them
           "Grid", "MissingRegion", "Detection", "make_grid", "grow_cells"]

#: Cells next to a missing cell are missing below RIM_FACTOR * threshold of their
#: neighbourhood mean (capped at 1): a cut through a cell leaves it partly observed.
RIM_FACTOR = 2.0


def _box_sum(a: np.ndarray, k: int) -> np.ndarray:
    """Sum over a (2k+1) x (2k+1) window: phi (axis 1) wraps, theta (axis 0) does not."""
    p = np.pad(a, ((k, k), (0, 0)), mode="constant")
    p = np.pad(p, ((0, 0), (k, k)), mode="wrap")
    c = p.cumsum(0).cumsum(1)
    c = np.pad(c, ((1, 0), (1, 0)))
    w = 2 * k + 1
    return c[w:, w:] - c[:-w, w:] - c[w:, :-w] + c[:-w, :-w]


def _reference_density(counts: np.ndarray, valid: np.ndarray, min_valid: int,
                       max_k: int) -> np.ndarray:
    """Mean count of the valid cells around each cell (itself excluded), from the smallest
    window holding at least ``min_valid`` of them."""
    c = np.where(valid, counts, 0).astype(np.float64)
    v = valid.astype(np.float64)
    ref = np.full(counts.shape, np.nan)
    for k in range(1, max_k + 1):
        s = _box_sum(c, k) - c
        m = _box_sum(v, k) - v
        take = np.isnan(ref) & (m >= min_valid)
        ref[take] = s[take] / m[take]
        if not np.isnan(ref).any():
            break
    # nothing valid anywhere near: compare against the global mean of valid cells
    if np.isnan(ref).any():
        glob = c[valid].mean() if valid.any() else 0.0
        ref[np.isnan(ref)] = glob
    return ref


def _label_regions(missing: np.ndarray) -> tuple[np.ndarray, int]:
    """8-connected labels with phi wrap-around and the cells around each pole joined."""
    lab, n = ndimage.label(missing, structure=np.ones((3, 3), dtype=int))
    if n == 0:
        return lab, 0
    parent = np.arange(n + 1)

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    def union(a: int, b: int) -> None:
        if a and b:
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[max(ra, rb)] = min(ra, rb)

    nt = missing.shape[0]
    left, right = lab[:, 0], lab[:, -1]
    for i in range(nt):
        for di in (-1, 0, 1):
            if 0 <= i + di < nt:
                union(int(left[i]), int(right[i + di]))
    for row in (0, nt - 1):          # all cells of a polar band meet at the pole
        ids = [int(t) for t in np.unique(lab[row]) if t]
        for t in ids[1:]:
            union(ids[0], t)
    roots = np.array([find(a) for a in range(n + 1)])
    uniq = np.unique(roots[1:])
    remap = np.zeros(n + 1, dtype=np.int64)
    for new, old in enumerate(uniq, start=1):
        remap[roots == old] = new
    remap[0] = 0
    return remap[lab], int(uniq.shape[0])


def _phi_range(cols: np.ndarray, grid: Grid) -> tuple[float, float]:
    """The shortest azimuth arc covering the columns (may cross the seam)."""
    occ = np.zeros(grid.n_phi, dtype=bool)
    occ[np.unique(cols)] = True
    if occ.all():
        return (-math.pi, math.pi)
    # start right after the longest run of empty columns (circularly)
    empty = ~occ
    best_len, best_end, run = 0, 0, 0
    for t in range(2 * grid.n_phi):
        if empty[t % grid.n_phi]:
            run += 1
            if run > best_len:
                best_len, best_end = run, t % grid.n_phi
        else:
            run = 0
    start = (best_end + 1) % grid.n_phi
    stop = (start - best_len - 1) % grid.n_phi
    return float(grid.phi_edges[start]), float(grid.phi_edges[stop + 1])


def detect_missing(theta: np.ndarray, phi: np.ndarray, grid: Grid, threshold: float,
                   min_region_cells: int = 1, max_iterations: int = 100,
                   unobserved: np.ndarray | None = None) -> Detection:
    """Missing cells and regions of the directions (theta, phi) on ``grid``.

    Parameters
    ----------
    theta, phi : (n,) float64, directions of the observed points.
    grid : Grid
    threshold : float in (0, 1], the fraction of the neighbourhood mean below which a cell
        is missing (``CompletionConfig.density_threshold / 100``).
    min_region_cells : int, smaller connected regions are dropped as noise.
    unobserved : (n_theta, n_phi) bool, optional: cells nothing could have been observed
        in (a camera's far side, :func:`.view.unseen_cells`). They never serve as
        reference, and are missing from the start when below ``threshold`` of the
        observed cells around them; the density rule still decides every other cell.
    """
    i, j = grid.cell_of(theta, phi)
    counts = np.zeros(grid.shape, dtype=np.int64)
    np.add.at(counts, (i, j), 1)
    max_k = max(grid.n_theta, grid.n_phi // 2)
    missing = np.zeros(grid.shape, dtype=bool)
    if unobserved is not None:
        if unobserved.shape != grid.shape:
            raise InputError(f"unobserved has shape {unobserved.shape}, the grid "
                             f"{grid.shape}")
        ref0 = _reference_density(counts, ~unobserved & (counts > 0), min_valid=3,
                                  max_k=max_k)
        missing = unobserved & (counts < threshold * ref0)
    ref = np.zeros(grid.shape)
    it = 0
    for it in range(1, max_iterations + 1):
        # empty cells never serve as reference: in the middle of a large hole the window
        # grows until it reaches occupied cells at the rim
        ref = _reference_density(counts, ~missing & (counts > 0), min_valid=3, max_k=max_k)
        new = missing | (counts < threshold * ref)
        if np.array_equal(new, missing):
            break
        missing = new
    lab, n = _label_regions(missing)
    for lbl in range(1, n + 1):       # noise: too small to be a hole
        if (lab == lbl).sum() < min_region_cells and not (
                unobserved is not None and (unobserved & (lab == lbl)).any()):
            missing[lab == lbl] = False
    if missing.any():
        # partly observed cells on the rim of a hole: next to a missing cell a smaller
        # deficit is significant (generation fills only their empty part)
        rim_thr = min(1.0, RIM_FACTOR * threshold)
        near = ndimage.binary_dilation(np.pad(missing, ((0, 0), (1, 1)), mode="wrap"),
                                       structure=np.ones((3, 3)))[:, 1:-1]
        missing = missing | (near & (counts < rim_thr * ref))
    lab, n = _label_regions(missing)
    regions = []
    kept = np.zeros(grid.shape, dtype=bool)
    for lbl in range(1, n + 1):
        cells = np.argwhere(lab == lbl)
        kept[lab == lbl] = True
        t_lo, _ = grid.theta_bounds(cells[:, 0].min())
        _, t_hi = grid.theta_bounds(cells[:, 0].max())
        tc = np.arccos(0.5 * (grid.cos_edges[cells[:, 0]] + grid.cos_edges[cells[:, 0] + 1]))
        pc = 0.5 * (grid.phi_edges[cells[:, 1]] + grid.phi_edges[cells[:, 1] + 1])
        d = np.stack([np.sin(tc) * np.cos(pc), np.sin(tc) * np.sin(pc), np.cos(tc)], 1).sum(0)
        nd = np.linalg.norm(d)
        regions.append(MissingRegion(
            label=0, cells=cells.astype(np.int64),
            solid_angle=cells.shape[0] * grid.cell_solid_angle,
            theta_range=(float(t_lo), float(t_hi)), phi_range=_phi_range(cells[:, 1], grid),
            direction=d / nd if nd > 0 else np.array([0.0, 0.0, 1.0])))
    regions.sort(key=lambda r: -r.n_cells)
    regions = [MissingRegion(label=k + 1, cells=r.cells, solid_angle=r.solid_angle,
                             theta_range=r.theta_range, phi_range=r.phi_range,
                             direction=r.direction) for k, r in enumerate(regions)]
    return Detection(grid=grid, counts=counts, reference=ref, missing=kept, regions=regions,
                     iterations=it)


def detect_holes(sph, cfg, unobserved=None) -> Detection:
    """The detection stage: the missing cells and regions of the observed samples ``sph``
    on the grid ``cfg`` asks for (``grid_theta``, ``points_per_cell``), with
    ``cfg.density_threshold`` and ``cfg.min_region_cells``. ``unobserved``: None, or a
    callable ``grid -> (n_theta, n_phi) bool`` of the cells nothing could have been
    observed in (see :func:`detect_missing`)."""
    grid = make_grid(len(sph), cfg.grid_theta, cfg.points_per_cell)
    return detect_missing(sph.theta, sph.phi, grid, cfg.density_threshold / 100.0,
                          cfg.min_region_cells,
                          unobserved=None if unobserved is None else unobserved(grid))


def missing_share(det: Detection) -> float:
    """Share of all directions (solid angle / 4 pi) that the detected regions cover."""
    return float(sum(r.solid_angle for r in det.regions) / (4.0 * math.pi))


#: A hole touches the points selected by ``region=`` when one of them lies within this
#: many grid cells of it (its rim; the same ring the generation takes its density from).
REGION_RING = 2


def restrict_regions(det: Detection, theta: np.ndarray, phi: np.ndarray,
                     selected: np.ndarray, extra_dirs: np.ndarray | None = None
                     ) -> tuple[Detection, list[int]]:
    """``det`` with only the regions that the selected observed directions touch.

    ``theta, phi`` (n,): the observed directions, ``selected`` (n,) bool the ones the user
    pointed at; a region is kept when a selected direction lies in its cells or within
    ``REGION_RING`` cells of them, or when one of ``extra_dirs`` ((k, 2) theta, phi: the
    directions of a box, say) falls in its cells. Returns the restricted detection (the
    kept regions, their labels unchanged) and the kept labels."""
    g = det.grid
    i, j = g.cell_of(theta[selected], phi[selected])
    hit = np.zeros(g.shape, dtype=bool)
    hit[i, j] = True
    inside = np.zeros(g.shape, dtype=bool)
    if extra_dirs is not None and extra_dirs.shape[0]:
        ei, ej = g.cell_of(extra_dirs[:, 0], extra_dirs[:, 1])
        inside[ei, ej] = True
    kept = []
    for reg in det.regions:
        mask = reg.mask(g)
        if (grow_cells(mask, REGION_RING) & hit).any() or (mask & inside).any():
            kept.append(reg.label)
    return keep_regions(det, kept), kept


def keep_regions(det: Detection, labels) -> Detection:
    """``det`` with only the regions of ``labels`` (their labels unchanged) and their
    cells missing."""
    wanted = set(labels)
    kept = [reg for reg in det.regions if reg.label in wanted]
    missing = np.zeros(det.grid.shape, dtype=bool)
    for reg in kept:
        missing |= reg.mask(det.grid)
    return Detection(grid=det.grid, counts=det.counts, reference=det.reference,
                     missing=missing, regions=kept, iterations=det.iterations)
