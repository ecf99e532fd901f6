"""What the networks see of a direction: the restarts' fixed frames, the input encodings,
the hold-out band at the rim of the observed directions and the bending penalty's stencil."""

from __future__ import annotations

import math

import numpy as np

from ...config import CompletionConfig
from ..geometry.spherical import random_rotation, unit_directions

__all__ = ["restart_frames", "frame_inputs", "scale_inputs", "rim_holdout",
           "bending_stencil", "INPUT_DIMS"]

#: Seed of the fixed rotations of the restarts' frames (a constant: the frames are part of
#: the model's definition, the same for every cloud and every seed).
FRAME_SEED = 20261213


def restart_frames(restarts: int) -> np.ndarray:
    """The rotations (R, 3, 3) the restarts see the directions in: the identity for restart 0,
    then fixed rotations drawn uniformly on SO(3) (QR of a Gaussian matrix, signs fixed)
    with ``FRAME_SEED``; restart k's frame does not depend on how many restarts there are."""
    rng = np.random.default_rng(FRAME_SEED)
    return np.stack([np.eye(3)] + [random_rotation(rng) for _ in range(restarts - 1)])


def frame_inputs(theta: np.ndarray, phi: np.ndarray, frames: np.ndarray | None,
                 kind: str = "angles") -> np.ndarray:
    """Network inputs: (k, d) as :func:`scale_inputs` without frames, else (R, k, d), the
    directions (theta, phi) seen in each frame ``frames[j]`` (rows: the frame's axes); a
    first frame equal to the identity gives exactly :func:`scale_inputs`' inputs.
    ``kind`` is ``config.inputs``: ``"angles"`` (d = 2), ``"periodic"`` or ``"directions"``
    (d = 3)."""
    if frames is None:
        return scale_inputs(theta, phi, kind)
    u = unit_directions(theta, phi)
    out = np.empty((frames.shape[0], theta.shape[0], INPUT_DIMS[kind]))
    first = 0
    if np.array_equal(frames[0], np.eye(3)):
        out[0] = scale_inputs(theta, phi, kind)
        first = 1
    for j in range(first, frames.shape[0]):
        v = u @ frames[j].T
        if kind == "directions":
            out[j] = v
            continue
        ph = np.arctan2(v[:, 1], v[:, 0])
        ph = np.where(ph == -np.pi, np.pi, ph)
        out[j] = scale_inputs(np.arccos(np.clip(v[:, 2], -1.0, 1.0)), ph, kind)
    return out


#: The bending penalty is evaluated at this many random directions, each with four
#: neighbours ``BENDING_STEP_DEG`` away, among the directions farther than
#: ``BENDING_GAP_DEG`` from every observed one (the holes and what lies beyond the data).
BENDING_POINTS = 128
BENDING_STEP_DEG = 3.0
BENDING_GAP_DEG = 3.0
#: Seed offset of the bending penalty's random directions (its own stream, so the
#: fitting subsample and hold-out are those of a fit without it).
BENDING_SEED = 0xBE4D


def bending_stencil(theta: np.ndarray, phi: np.ndarray, cfg: CompletionConfig
                    ) -> tuple[np.ndarray, np.ndarray] | None:
    """The directions where ``config.bending`` is evaluated, as (theta, phi) of five blocks
    of M (:func:`.train.bending_penalty`): M random centres (uniform on the sphere, farther
    than ``BENDING_GAP_DEG`` from every observed direction), then each moved
    ``BENDING_STEP_DEG`` along +e1, -e1, +e2, -e2 of a random tangent frame. None when no
    direction is that far (nothing is empty)."""
    from scipy.spatial import cKDTree
    rng = np.random.default_rng([cfg.seed, BENDING_SEED])
    m = BENDING_POINTS
    tree = cKDTree(unit_directions(theta, phi))
    chord = 2.0 * math.sin(math.radians(BENDING_GAP_DEG) / 2.0)
    found, drawn = [], 0
    while sum(len(f) for f in found) < m and drawn < 64 * m:
        c = rng.standard_normal((4 * m, 3))
        c /= np.linalg.norm(c, axis=1, keepdims=True)
        drawn += c.shape[0]
        d, _ = tree.query(c, k=1)
        found.append(c[d > chord])
    u = np.concatenate(found)[:m]
    if u.shape[0] == 0:
        return None
    a = rng.standard_normal(u.shape)
    e1 = a - np.sum(a * u, axis=1, keepdims=True) * u
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(u, e1)
    h = math.radians(BENDING_STEP_DEG)
    blocks = [u, u + h * e1, u - h * e1, u + h * e2, u - h * e2]
    v = np.concatenate([b / np.linalg.norm(b, axis=1, keepdims=True) for b in blocks])
    return np.arccos(np.clip(v[:, 2], -1.0, 1.0)), np.arctan2(v[:, 1], v[:, 0])


#: Network input dimension per ``config.inputs``.
INPUT_DIMS = {"angles": 2, "periodic": 3, "directions": 3}


def scale_inputs(theta: np.ndarray, phi: np.ndarray, kind: str = "angles") -> np.ndarray:
    """Network inputs (k, 2): theta / pi in [0, 1] and phi / pi in (-1, 1]. With
    ``kind="directions"`` (k, 3): the unit direction (sin theta cos phi, sin theta sin phi,
    cos theta), which has no pole and no seam (phi = -pi and pi are the same input); with
    ``kind="periodic"`` (k, 3): (theta / pi, cos phi, sin phi), theta as with the angles
    and no seam in phi.

    (Shifting phi to (0, 1] to keep first-layer units off the logarithm's branch cut was
    tried and measured no better on the power-law and sphere cases.)
    """
    if kind == "directions":
        return unit_directions(theta, phi)
    if kind == "periodic":
        return np.stack([theta / math.pi, np.cos(phi), np.sin(phi)], axis=1)
    return np.stack([theta / math.pi, phi / math.pi], axis=1)


def rim_holdout(theta: np.ndarray, phi: np.ndarray, fraction: float) -> np.ndarray:
    """Mask of the points nearest the edge of the observed directions, about ``fraction``.

    Directions are binned on an equal-area grid (about 10 points per cell); cells are
    ranked by their distance (in cells, phi wrapping) to the nearest empty cell, and the
    nearest bands are held out until they hold at least ``fraction`` of the points.
    Selecting restarts on this band favours the ones that extrapolate, which is what a
    completion asks of them. Returns an all-False mask when the directions have no edge
    (a complete sphere) or the first band alone holds more than half the points.
    """
    from scipy import ndimage

    from ..geometry.grid import make_grid

    g = make_grid(theta.shape[0], 0, 10.0)
    i, j = g.cell_of(theta, phi)
    counts = np.zeros(g.shape, dtype=np.int64)
    np.add.at(counts, (i, j), 1)
    empty = counts == 0
    none = np.zeros(theta.shape[0], dtype=bool)
    if not empty.any():
        return none
    w = g.n_phi
    padded = np.pad(~empty, ((0, 0), (w, w)), mode="wrap")
    # chessboard distance of each occupied cell to the nearest empty cell; the grid's
    # top and bottom are poles, not edges, so pad theta with occupied rows
    padded = np.pad(padded, ((1, 1), (0, 0)), mode="edge")
    dist = ndimage.distance_transform_cdt(padded, metric="chessboard")[1:-1, w:-w]
    d_pt = dist[i, j]
    for band in range(1, int(dist.max()) + 1):
        mask = d_pt <= band
        share = mask.mean()
        if share >= fraction:
            return mask if share <= 0.5 else none
    return none
