"""Validation of input clouds, done once at each entry point."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import DegenerateCloudError, InputError, InvalidPointsError, TooFewPointsError

__all__ = ["CheckedPoints", "check_points", "check_degenerate"]

#: A cloud whose second or third principal extent is below this fraction of its first is
#: collinear or coplanar (float64 noise on exactly flat data is ~1e-16).
FLAT_RATIO = 1e-6


@dataclass(frozen=True)
class CheckedPoints:
    """Points that passed validation.

    Attributes
    ----------
    points : (k, 3) array of the input's dtype, the valid input rows in order (a view of
        the input when nothing was dropped, never modified).
    source_index : (k,) int64, the input row of each valid point.
    dropped : (j,) int64, input rows dropped for NaN or inf coordinates.
    """

    points: np.ndarray
    source_index: np.ndarray
    dropped: np.ndarray


def check_points(points: object, *, min_points: int, on_invalid: str = "raise") -> CheckedPoints:
    """Validate an (n, 3) array of coordinates.

    Raises
    ------
    InputError : not an (n, 3) real array.
    InvalidPointsError : NaN or inf coordinates with ``on_invalid="raise"`` (the count).
    TooFewPointsError : fewer than ``min_points`` valid points (the count).
    DegenerateCloudError : identical, collinear or coplanar points.
    """
    a = np.asarray(points)
    if a.ndim != 2 or a.shape[1] != 3:
        raise InputError(f"points must be an (n, 3) array, got shape {a.shape}")
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise InputError(f"points must be real numbers, got dtype {a.dtype}")
    n = a.shape[0]
    if n == 0:
        raise TooFewPointsError(f"the cloud is empty (0 points; min_points={min_points})")
    finite = np.isfinite(a).all(axis=1)
    bad = np.flatnonzero(~finite)
    if bad.size and on_invalid == "raise":
        raise InvalidPointsError(
            f"{bad.size} of {n} point(s) have NaN or infinite coordinates (first at row "
            f"{int(bad[0])}); pass on_invalid='drop' to drop them")
    idx = np.flatnonzero(finite) if bad.size else np.arange(n)
    pts = a[idx] if bad.size else a
    if pts.shape[0] < min_points:
        raise TooFewPointsError(
            f"{pts.shape[0]} valid point(s), fewer than min_points={min_points}"
            + (f" ({bad.size} dropped as NaN/inf)" if bad.size else ""))
    check_degenerate(pts)
    return CheckedPoints(points=pts, source_index=idx.astype(np.int64),
                         dropped=bad.astype(np.int64))


def check_degenerate(points: np.ndarray) -> np.ndarray:
    """Principal extents (3,) of the cloud; raises for identical, collinear or coplanar points."""
    p = np.asarray(points, dtype=np.float64)
    d = p - p.mean(axis=0)
    s = np.linalg.svd(d, compute_uv=False) / np.sqrt(max(p.shape[0], 1))
    scale = np.abs(p).max() if p.size else 0.0
    if s[0] <= 1e-12 * max(scale, 1e-300) or s[0] == 0.0:
        raise DegenerateCloudError(f"all {p.shape[0]} points are identical: no surface to fit")
    if s[1] < FLAT_RATIO * s[0]:
        raise DegenerateCloudError(
            f"the points are collinear (principal extents {s[0]:.3g}, {s[1]:.3g}, {s[2]:.3g}):"
            " a line cannot be described as r(theta, phi)")
    if s[2] < FLAT_RATIO * s[0]:
        raise DegenerateCloudError(
            f"the points are coplanar (principal extents {s[0]:.3g}, {s[1]:.3g}, {s[2]:.3g}):"
            " a flat sheet cannot be described as r(theta, phi) about its own centre")
    return s
