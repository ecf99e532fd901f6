"""Pose normalisation before the spherical transform (``pose="auto"``).

The spherical representation depends on the object's orientation (paper section 4): a
hole across a pole or across the phi = +-pi seam is extrapolated from coordinates that
are singular or discontinuous there. ``pose="auto"`` turns the cloud into a canonical
frame before completing and turns the new points back afterwards:

1. principal axes of the cloud, made robust to the missing part by computing them on the
   observed points plus a quick spherical-harmonics fill of the detected hole (the
   pipeline does the fill, in the observed points' own principal frame so that the fill
   turns with the cloud); signs fixed by the third moment, so that a rotated copy of the
   same cloud gets the same frame;
2. the missing directions, detected three times with each principal axis on z in turn
   (each look trusted only away from its own poles, see :func:`probe_directions`);
3. among the 24 axis-aligned orientations of that frame (signed permutations with
   determinant +1), the one whose missing directions keep the largest mean angle from
   the poles and from the seam (capped at ``SAFE_DEG``); near-ties (within ``TIE_DEG``)
   go to the one with the longest principal axis along z, the axis the paper's shapes
   have.

The rotation is orthonormal and applied to the centred unit-frame coordinates only; the
original points are returned untouched, so they stay bit-identical.
"""

from __future__ import annotations

import itertools

import numpy as np

from .grid import Detection
from .spherical import unit_directions

__all__ = ["principal_frame", "orientations", "seam_clearance", "choose_orientation",
           "missing_directions", "probe_directions", "TIE_DEG", "PROBE_POLE_DEG"]

#: A probe keeps the missing directions more than this many degrees from its poles (any
#: direction is farther than 30 degrees from the poles of at least two of three axes).
PROBE_POLE_DEG = 30.0
#: Orientations whose clearance is within this many degrees of the best count as tied.
TIE_DEG = 5.0
#: A missing direction this far (degrees) from the poles and the seam is safe: the
#: clearance of a candidate is the mean over the missing cells (equal-area, so by solid
#: angle) of their clearance capped here. A mean, not a minimum, so that a stray noise
#: cell does not decide; capped, so that moving a safe hole further away earns nothing.
SAFE_DEG = 45.0


def principal_frame(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation (3, 3) whose rows are the principal axes (largest variance first) and the
    variances (3,). Each axis points where the third moment of the projections is
    positive; if that gives a reflection, the axis with the least skew is negated."""
    p = np.asarray(points, dtype=np.float64)
    d = p - p.mean(axis=0)
    w, v = np.linalg.eigh(d.T @ d / max(d.shape[0], 1))
    order = np.argsort(w)[::-1]
    w, axes = w[order], v[:, order].T.copy()
    skew = np.mean((d @ axes.T) ** 3, axis=0)
    axes[skew < 0] *= -1.0
    if np.linalg.det(axes) < 0:
        axes[int(np.argmin(np.abs(skew)))] *= -1.0
    return axes, w


def orientations() -> np.ndarray:
    """The 24 signed permutation matrices with determinant +1, (24, 3, 3); the first is
    the identity."""
    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            m[np.arange(3), perm] = signs
            if np.linalg.det(m) > 0:
                out.append(m)
    return np.stack(out)


def seam_clearance(u: np.ndarray) -> np.ndarray:
    """Angle (radians) of each unit direction (k, 3) from the nearer of the poles and the
    seam meridian phi = +-pi (the half-plane y = 0, x < 0)."""
    u = np.asarray(u, dtype=np.float64)
    theta = np.arccos(np.clip(u[:, 2], -1.0, 1.0))
    pole = np.minimum(theta, np.pi - theta)
    # distance to the meridian phi = pi: arcsin(sin(theta) |sin(phi)|) on its side of the
    # sphere (x < 0); on the other side the nearest point of the seam is a pole
    seam = np.arcsin(np.clip(np.abs(u[:, 1]), 0.0, 1.0))
    return np.where(u[:, 0] < 0, np.minimum(seam, pole), pole)


def missing_directions(det: Detection) -> np.ndarray:
    """Unit directions (k, 3) of the centres of the detected missing cells."""
    i, j = np.nonzero(det.missing)
    g = det.grid
    c = 0.5 * (g.cos_edges[i] + g.cos_edges[i + 1])
    ph = 0.5 * (g.phi_edges[j] + g.phi_edges[j + 1])
    return unit_directions(np.arccos(np.clip(c, -1.0, 1.0)), ph)


def missing_cell_samples(det: Detection, sub: int = 3) -> np.ndarray:
    """Unit directions (k * sub^2, 3) on a ``sub`` x ``sub`` grid over each detected
    missing cell, its corners and edges included (equal steps in cos theta and phi):
    every direction of a missing cell lies within a quarter of the cell's diagonal of
    one of them, so an angle measured from these is an angle from the cells, not from
    their centres (``network="spline"``'s band)."""
    i, j = np.nonzero(det.missing)
    return unit_directions(*det.grid.sample_cells(i, j, np.linspace(0.0, 1.0, sub)))


def probe_directions(detect) -> np.ndarray:
    """Missing directions (k, 3) in the principal frame, from three looks.

    ``detect(frame)`` returns the missing directions, in the principal frame, found with
    the points turned by ``frame`` (3, 3); it is called with each principal axis on z in
    turn, and each look keeps only what lies more than ``PROBE_POLE_DEG`` from its own
    poles, where the grid's cells are too elongated to see a small hole.
    """
    cands = orientations()
    out = []
    for axis in range(3):
        frame = next(m for m in cands if int(np.argmax(np.abs(m[2]))) == axis)
        d = np.asarray(detect(frame))
        if d.shape[0]:
            z = (d @ frame.T)[:, 2]
            out.append(d[np.abs(z) < np.cos(np.radians(PROBE_POLE_DEG))])
    return np.concatenate(out) if out else np.zeros((0, 3))


def choose_orientation(dirs: np.ndarray) -> tuple[int, np.ndarray]:
    """Index into :func:`orientations` of the chosen one and every candidate's clearance
    (degrees, see ``SAFE_DEG``). ``dirs`` are missing directions in the principal frame
    (first axis = most variance); with none, the orientation that puts the first
    principal axis on z."""
    cands = orientations()
    # row 2 of a candidate says which principal axis it puts on z: prefer 0 (the
    # longest), then 1
    z_axis = np.array([int(np.argmax(np.abs(m[2]))) for m in cands])
    if dirs.shape[0] == 0:
        clear = np.full(len(cands), SAFE_DEG)
    else:
        clear = np.array([np.mean(np.minimum(np.degrees(seam_clearance(dirs @ m.T)),
                                             SAFE_DEG)) for m in cands])
    tied = clear >= clear.max() - TIE_DEG
    # among the tied: longest axis on z first, then the larger clearance, then the index
    key = [(z_axis[c], -clear[c], c) for c in np.flatnonzero(tied)]
    return int(min(key)[2]), clear
