"""Validation of input clouds, done once at each entry point."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import DegenerateCloudError, InputError, InvalidPointsError, TooFewPointsError

__all__ = ["CheckedPoints", "check_points", "check_degenerate", "Region", "check_region",
           "region_of_rows"]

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
    if p.shape[0] == 0 or not np.ptp(p, axis=0).any():
        raise DegenerateCloudError(f"all {p.shape[0]} points are identical: no surface to fit")
    # in units of the largest deviation from the first point, so that clouds at 1e-200 or
    # 1e200 neither underflow nor overflow, and copies of one point that the mean's
    # rounding spreads by 1e-16 of their size are still one point
    d = p - p[0]
    span = float(np.abs(d).max())
    d = d / span
    d -= d.mean(axis=0)
    s = np.linalg.svd(d, compute_uv=False) / np.sqrt(max(p.shape[0], 1)) * span
    scale = float(np.abs(p).max())
    if s[0] <= 1e-12 * scale:
        raise DegenerateCloudError(f"all {p.shape[0]} points are identical up to rounding "
                                   f"(spread {s[0]:.3g} at coordinates of {scale:.3g}): "
                                   "no surface to fit")
    if s[1] < FLAT_RATIO * s[0]:
        raise DegenerateCloudError(
            f"the points are collinear (principal extents {s[0]:.3g}, {s[1]:.3g}, {s[2]:.3g}):"
            " a line cannot be described as r(theta, phi)")
    if s[2] < FLAT_RATIO * s[0]:
        raise DegenerateCloudError(
            f"the points are coplanar (principal extents {s[0]:.3g}, {s[1]:.3g}, {s[2]:.3g}):"
            " a flat sheet cannot be described as r(theta, phi) about its own centre")
    return s


@dataclass(frozen=True)
class Region:
    """A ``region=`` restriction, resolved: ``selected`` (n,) bool over the valid points,
    ``box`` (2, 3) float64 [min, max] corners or None, ``kind`` "box", "mask" or
    "indices"."""

    selected: np.ndarray
    box: np.ndarray | None
    kind: str


def check_region(region: object, points: np.ndarray, n_input: int,
                 source_index: np.ndarray) -> Region | None:
    """Resolve ``complete(..., region=...)`` for the valid ``points`` (n, 3) taken from
    ``n_input`` input rows (``source_index``). ``region``: None; an axis-aligned box as
    ``(min, max)`` (two 3-vectors, a (2, 3) array, or an object with ``get_min_bound`` and
    ``get_max_bound`` such as Open3D's AxisAlignedBoundingBox); a boolean mask over the
    input rows; or a 1-D array of input row indices. Raises InputError otherwise."""
    if region is None:
        return None
    if hasattr(region, "get_min_bound") and hasattr(region, "get_max_bound"):
        region = (np.asarray(region.get_min_bound()), np.asarray(region.get_max_bound()))
    try:
        a = np.asarray(region)
    except (ValueError, TypeError) as exc:
        raise InputError(f"region must be a box (min, max), a boolean mask or row indices: "
                         f"{exc}") from exc
    if a.dtype == bool:
        if a.shape != (n_input,):
            raise InputError(f"a region mask must have one entry per input point "
                             f"({n_input}), got shape {a.shape}")
        return Region(a[source_index], None, "mask")
    if a.ndim == 2 and a.shape == (2, 3) and np.issubdtype(a.dtype, np.number):
        box = a.astype(np.float64)
        if not np.isfinite(box).all() or (box[0] > box[1]).any():
            raise InputError(f"a region box must be finite with min <= max, got {box.tolist()}")
        p = np.asarray(points, dtype=np.float64)
        inside = ((p >= box[0]) & (p <= box[1])).all(axis=1)
        return Region(inside, box, "box")
    if a.ndim == 1 and (np.issubdtype(a.dtype, np.integer) or a.size == 0):
        if a.size and (int(a.min()) < 0 or int(a.max()) >= n_input):
            raise InputError(f"region indices must lie in [0, {n_input}), got "
                             f"{int(a.min())}..{int(a.max())}")
        if a.size == n_input > 2 and set(np.unique(a).tolist()) <= {0, 1}:
            raise InputError(f"region is {n_input} integers, all 0 or 1: a mask or row "
                             "indices? Pass a boolean mask (region.astype(bool)) or the rows "
                             "(np.flatnonzero(region))")
        idx = a.astype(np.int64)
        mask = np.zeros(n_input, dtype=bool)
        mask[idx] = True
        return Region(mask[source_index], None, "indices")
    raise InputError(f"region must be a box (min, max) of two 3-vectors, a boolean mask over "
                     f"the {n_input} input points or a 1-D array of row indices; got an "
                     f"array of shape {a.shape} and dtype {a.dtype}")


def region_of_rows(region: Region | None, rows: np.ndarray) -> Any:
    """The ``region=`` argument for a completion of the points ``rows`` (k,) of the ones
    ``region`` was resolved for: the same box, or the mask of the selected points among
    them (a piece of the cloud, the cloud without its stray points)."""
    if region is None:
        return None
    if region.box is not None:
        return region.box
    return region.selected[rows]
