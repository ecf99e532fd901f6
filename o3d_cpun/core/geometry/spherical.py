"""Spherical coordinates about a centre (paper section 2.3, eq. 3-5) and their inverse."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

__all__ = ["SphericalSamples", "to_spherical", "from_spherical", "unit_directions",
           "random_rotation", "nearest_angle", "nearest_angle_to", "chord_angle"]


@dataclass(frozen=True)
class SphericalSamples:
    """A cloud in spherical coordinates about ``centre``.

    Attributes
    ----------
    theta, phi, r : (k,) float64
        Polar angle in [0, pi], azimuth in (-pi, pi], radius > 0, for the points with a
        direction (``r > 0``).
    index : (k,) int64
        Row of each sample in the input array.
    at_centre : (j,) int64
        Rows of the input that coincide with the centre (r == 0): they have no direction,
        are excluded from fitting and are reported.
    centre : (3,) float64
    """

    theta: np.ndarray
    phi: np.ndarray
    r: np.ndarray
    index: np.ndarray
    at_centre: np.ndarray
    centre: np.ndarray

    def __len__(self) -> int:
        return int(self.r.shape[0])


def to_spherical(points: np.ndarray, centre: np.ndarray | None = None) -> SphericalSamples:
    """Spherical coordinates of ``points`` about ``centre`` (default: their mean, eq. 3-5).

    Parameters
    ----------
    points : (n, 3) float
        Finite coordinates (validated by the caller).
    centre : (3,) float, optional

    Returns
    -------
    SphericalSamples
        theta = arccos(z / r) in [0, pi], phi = atan2(y, x) in (-pi, pi], r = |p - centre|.
        Points at the centre are listed in ``at_centre`` and never turned into NaN.
    """
    p = np.asarray(points, dtype=np.float64)
    c = p.mean(axis=0) if centre is None else np.asarray(centre, dtype=np.float64).reshape(3)
    d = p - c
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    ok = r > 0.0
    idx = np.flatnonzero(ok)
    if idx.shape[0] < r.shape[0]:       # a copy only where points lie at the centre
        d, r = d[idx], r[idx]
    rr = r
    # clip guards arccos against |z/r| exceeding 1 by one ulp
    theta = np.arccos(np.clip(d[:, 2] / rr, -1.0, 1.0))
    phi = np.arctan2(d[:, 1], d[:, 0])
    # atan2 returns -pi for (x<0, y=-0.0); the convention is (-pi, pi]
    phi = np.where(phi == -np.pi, np.pi, phi)
    return SphericalSamples(theta=theta, phi=phi, r=rr, index=idx.astype(np.int64),
                            at_centre=np.flatnonzero(~ok).astype(np.int64), centre=c)


def unit_directions(theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Unit vectors of directions (theta, phi): (k, 3) float64."""
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    st = np.sin(theta)
    return np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], axis=-1)


def from_spherical(theta: np.ndarray, phi: np.ndarray, r: np.ndarray,
                   centre: np.ndarray | None = None) -> np.ndarray:
    """Cartesian points (k, 3) float64 from spherical coordinates about ``centre``."""
    out = unit_directions(theta, phi) * np.asarray(r, dtype=np.float64)[..., None]
    if centre is not None:
        out = out + np.asarray(centre, dtype=np.float64).reshape(3)
    return out


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A rotation (3, 3) drawn uniformly on SO(3): QR of a Gaussian matrix with the signs
    fixed so the distribution is uniform, negated if it is a reflection."""
    q, r = np.linalg.qr(rng.normal(size=(3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def nearest_angle(tree: "cKDTree", theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """Angle (radians, (m,)) from each direction ``(theta, phi)`` to the nearest of the unit
    directions in ``tree`` (a k-d tree of unit vectors: the chord turned into an arc)."""
    chord, _ = tree.query(unit_directions(theta, phi), k=1)
    return chord_angle(chord)


def chord_angle(chord: np.ndarray) -> np.ndarray:
    """The angle (radians) between unit vectors ``chord`` apart."""
    return 2.0 * np.arcsin(np.clip(np.asarray(chord) / 2.0, 0.0, 1.0))


def nearest_angle_to(ref_theta: np.ndarray, ref_phi: np.ndarray, theta: np.ndarray,
                     phi: np.ndarray) -> np.ndarray:
    """:func:`nearest_angle` to the directions ``(ref_theta, ref_phi)``, the tree built here
    (for a single query; build the tree once for several)."""
    from scipy.spatial import cKDTree
    return nearest_angle(cKDTree(unit_directions(ref_theta, ref_phi)), theta, phi)
