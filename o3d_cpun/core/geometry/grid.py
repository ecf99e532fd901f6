"""The equal-area (theta, phi) grid over the directions, and the missing cells marked on it.

The grid has equal-area cells: ``n_theta`` bands equal in cos(theta) (so every band covers
the same solid angle) times ``n_phi`` equal azimuth sectors (paper section 2.5). A
:class:`Detection` is what the detection stage (:mod:`o3d_cpun.core.detect`) marks on it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

__all__ = ["Grid", "make_grid", "grow_cells", "MissingRegion", "Detection"]


@dataclass(frozen=True)
class Grid:
    """An equal-area (theta, phi) grid.

    Attributes
    ----------
    n_theta, n_phi : int
    cos_edges : (n_theta + 1,) float64, from 1 (theta = 0) down to -1 (theta = pi).
    phi_edges : (n_phi + 1,) float64, from -pi to pi.
    """

    n_theta: int
    n_phi: int
    cos_edges: np.ndarray
    phi_edges: np.ndarray

    @property
    def cell_solid_angle(self) -> float:
        """Solid angle of one cell (steradians); every cell has the same."""
        return 4.0 * math.pi / (self.n_theta * self.n_phi)

    @property
    def shape(self) -> tuple[int, int]:
        return (self.n_theta, self.n_phi)

    def cell_of(self, theta: np.ndarray, phi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row and column (each (k,) int64) of the cell holding each direction."""
        u = (1.0 - np.cos(theta)) * 0.5 * self.n_theta
        i = np.clip(np.floor(u).astype(np.int64), 0, self.n_theta - 1)
        v = (np.asarray(phi) + math.pi) / (2 * math.pi) * self.n_phi
        j = np.clip(np.floor(v).astype(np.int64), 0, self.n_phi - 1)
        return i, j

    def theta_bounds(self, i: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Polar-angle bounds (radians) of rows ``i``."""
        return np.arccos(self.cos_edges[i]), np.arccos(self.cos_edges[np.asarray(i) + 1])

    def phi_bounds(self, j: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.phi_edges[j], self.phi_edges[np.asarray(j) + 1]

    def sample_cells(self, i: np.ndarray, j: np.ndarray,
                     f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Directions on a ``len(f)`` x ``len(f)`` grid over each cell ``(i[c], j[c])``:
        theta and phi, each (k * len(f)^2,), cell by cell, at the fractions ``f`` of the
        cell's range in cos theta (outer) and in phi (inner)."""
        c0, c1 = self.cos_edges[i], self.cos_edges[np.asarray(i) + 1]
        p0, p1 = self.phi_edges[j], self.phi_edges[np.asarray(j) + 1]
        cu = c0[:, None, None] + (c1 - c0)[:, None, None] * f[None, :, None]
        pu = p0[:, None, None] + (p1 - p0)[:, None, None] * f[None, None, :]
        cu, pu = np.broadcast_arrays(cu, pu)
        return np.arccos(np.clip(cu.ravel(), -1.0, 1.0)), pu.ravel()


def make_grid(n_points: int, n_theta: int = 0, points_per_cell: float = 30.0) -> Grid:
    """An equal-area grid; with ``n_theta = 0`` its size follows from the point count.

    Cells at the equator are roughly square: ``n_phi = round(pi * n_theta)``; the
    automatic ``n_theta`` gives about ``points_per_cell`` points per cell on average.
    """
    if n_theta <= 0:
        cells = max(n_points / points_per_cell, 1.0)
        n_theta = int(round(math.sqrt(cells / math.pi)))
        n_theta = min(max(n_theta, 4), 400)
    n_phi = max(int(round(math.pi * n_theta)), 4)
    return Grid(n_theta=n_theta, n_phi=n_phi,
                cos_edges=np.linspace(1.0, -1.0, n_theta + 1),
                phi_edges=np.linspace(-math.pi, math.pi, n_phi + 1))


@dataclass(frozen=True)
class MissingRegion:
    """One connected missing region of the grid.

    Attributes
    ----------
    label : int, 1-based.
    cells : (k, 2) int64, (row, column) of its cells.
    solid_angle : float, steradians.
    theta_range : (float, float), radians.
    phi_range : (float, float), radians; ``phi_range[0] > phi_range[1]`` when the region
        crosses the phi = +-pi seam.
    direction : (3,) float64, unit vector of its mean direction.
    """

    label: int
    cells: np.ndarray
    solid_angle: float
    theta_range: tuple[float, float]
    phi_range: tuple[float, float]
    direction: np.ndarray

    @property
    def n_cells(self) -> int:
        return int(self.cells.shape[0])

    def to_dict(self) -> dict:
        return {"label": self.label, "cells": self.n_cells,
                "solid_angle_sr": round(self.solid_angle, 6),
                "solid_angle_fraction": round(self.solid_angle / (4 * math.pi), 6),
                "theta_range_deg": [round(math.degrees(t), 3) for t in self.theta_range],
                "phi_range_deg": [round(math.degrees(t), 3) for t in self.phi_range],
                "direction": [round(float(v), 6) for v in self.direction]}

    def mask(self, grid: "Grid") -> np.ndarray:
        """(n_theta, n_phi) bool: this region's cells on ``grid``."""
        out = np.zeros(grid.shape, dtype=bool)
        out[self.cells[:, 0], self.cells[:, 1]] = True
        return out


@dataclass(frozen=True)
class Detection:
    """What :func:`detect_missing` found.

    Attributes
    ----------
    grid : Grid
    counts : (n_theta, n_phi) int64, observed points per cell.
    reference : (n_theta, n_phi) float64, the neighbourhood mean each cell was compared to.
    missing : (n_theta, n_phi) bool, cells in a reported region.
    regions : list of MissingRegion, largest first.
    iterations : int
    """

    grid: Grid
    counts: np.ndarray
    reference: np.ndarray
    missing: np.ndarray
    regions: list = field(default_factory=list)
    iterations: int = 0

    @property
    def n_missing_cells(self) -> int:
        return int(self.missing.sum())


def grow_cells(mask: np.ndarray, ring: int) -> np.ndarray:
    """``mask`` (n_theta, n_phi) bool grown by ``ring`` cells (chessboard steps), wrapping
    round in phi."""
    grown = mask.copy()
    for _ in range(ring):
        grown = ndimage.binary_dilation(np.pad(grown, ((0, 0), (1, 1)), mode="wrap"),
                                        structure=np.ones((3, 3)))[:, 1:-1]
    return grown
