"""The frame stage: the working frame a completion detects and fits in.

The cloud is centred on its mean and divided by its RMS radius (so offsets of 1e6 or
scales of 1e-6 do not matter), then, with ``pose="auto"``, turned into its principal
axes so that the holes keep away from the poles and the phi = +-pi seam (:mod:`.pose`);
the spherical transform (:mod:`.spherical`) is taken about the centre in that frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from ..config import CompletionConfig
from .geometry import pose as pose_mod
from .detect import detect_missing
from .geometry.grid import make_grid
from .geometry.spherical import SphericalSamples, to_spherical

__all__ = ["Frame", "unit_frame", "auto_pose", "POSE_MAX_POINTS"]

#: ``pose="auto"`` estimates the pose from at most this many points (a seeded subsample).
POSE_MAX_POINTS = 100_000


@dataclass(frozen=True)
class Frame:
    """The working frame: ``q = ((p - centre) / scale) @ rotation.T``.

    Attributes
    ----------
    centre : (3,) float64, the centre of the spherical coordinates, in input units.
    scale : float, the RMS radius of the cloud about its mean, in input units.
    rotation : (3, 3) float64, the pose rotation (identity with ``pose="none"``).
    """

    centre: np.ndarray
    scale: float
    rotation: np.ndarray

    def to_frame(self, points: np.ndarray) -> np.ndarray:
        """``points`` (k, 3) in input units -> (k, 3) float64 in the working frame."""
        q = (np.asarray(points, dtype=np.float64) - self.centre) / self.scale
        return q @ self.rotation.T

    def angles(self, points: np.ndarray) -> SphericalSamples:
        """Spherical coordinates of ``points`` (k, 3) in the working frame, the frame of a
        result's ``detection`` and of its regions' angle ranges."""
        return to_spherical(self.to_frame(points), centre=np.zeros(3))


def unit_frame(points: np.ndarray) -> tuple[np.ndarray, float, np.ndarray]:
    """The frame before the pose: the mean ``centre`` (3,), the RMS radius ``scale`` about
    it and the points ``q`` (n, 3) centred and divided by it, in float64 (C order, so that
    the mean's rounding does not depend on the caller's layout)."""
    p64 = np.ascontiguousarray(points, dtype=np.float64)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        centre = p64.mean(axis=0)
        scale = float(np.sqrt(np.mean(np.sum((p64 - centre) ** 2, axis=1))))
    if np.isfinite(centre).all() and 1e-150 < scale < 1e150:
        return centre, scale, (p64 - centre) / scale
    # far from 1 (1e-200 or 1e200) the squares underflow or overflow: work in units of the
    # largest coordinate, then scale back
    m = float(np.abs(p64).max())
    pn = p64 / m
    cn = pn.mean(axis=0)
    sn = float(np.sqrt(np.mean(np.sum((pn - cn) ** 2, axis=1))))
    return cn * m, sn * m, (pn - cn) / sn


def auto_pose(q: np.ndarray, cfg: CompletionConfig,
              quick_fill: Callable[[np.ndarray, CompletionConfig], np.ndarray]
              ) -> tuple[np.ndarray, dict]:
    """``pose="auto"``: the rotation (3, 3) for the unit-frame points ``q`` and what
    decided it. ``quick_fill(points, cfg)`` completes ``points`` roughly (the completion
    with spherical harmonics, no rim correction, no confidence) and returns the new points,
    so that the principal axes are those of the whole object."""
    # a seeded subsample is enough to find axes and holes, and keeps 1M-point clouds cheap
    if q.shape[0] > POSE_MAX_POINTS:
        rng = np.random.default_rng(cfg.seed)
        q = q[np.sort(rng.choice(q.shape[0], POSE_MAX_POINTS, replace=False))]
    quick = cfg.replace(network="sh", sh_max_degree=min(cfg.sh_max_degree, 8),
                        recenter_rounds=0)
    # fitted in the observed points' own principal frame, so that the fill (and so the
    # frame chosen) turns with the cloud: a rotated copy gets the same frame
    axes0, _ = pose_mod.principal_frame(q)
    fill = quick_fill(q @ axes0.T, quick) @ axes0
    axes, variances = pose_mod.principal_frame(np.concatenate([q, fill]))
    qa = q @ axes.T
    grid = make_grid(qa.shape[0], cfg.grid_theta, cfg.points_per_cell)

    def detect(frame: np.ndarray) -> np.ndarray:
        """Missing directions (principal frame) found with the points turned by ``frame``."""
        sph = to_spherical(qa @ frame.T, centre=np.zeros(3))
        det = detect_missing(sph.theta, sph.phi, grid, cfg.density_threshold / 100.0,
                             cfg.min_region_cells)
        return pose_mod.missing_directions(det)

    # polar cells are long slivers that a small polar hole only partly empties: look with
    # each principal axis on z in turn and keep what each look finds away from its poles
    dirs = pose_mod.probe_directions(detect)
    k, clear = pose_mod.choose_orientation(dirs)
    rot = pose_mod.orientations()[k] @ axes
    return rot, {"principal_variances": variances.tolist(), "fill_points": int(fill.shape[0]),
                 "missing_directions": int(dirs.shape[0]), "orientation": k,
                 "clearance_deg": float(clear[k]), "clearance_identity_deg": float(clear[0])}

