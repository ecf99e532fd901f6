"""A thin-plate spline on the sphere of directions: the classical hole filler.

Filling a hole in a scanned surface with a polyharmonic radial basis function, the
surface of least bending that passes through the points around the hole, is the
classical method of scan repair (Carr et al., "Reconstruction and representation of 3D
objects with radial basis functions", SIGGRAPH 2001). Here it is a model of r(theta, phi)
like the others: the radius is interpolated over the unit directions (points of R^3 on
the sphere) with the kernel ``d^2 log d`` of the chord ``d`` and a linear polynomial
(:class:`ThinPlateSpline`, the interpolant of scipy's ``RBFInterpolator`` with that
kernel, solved and evaluated here for directions). Where a missing region bulges, a
surface of least bending continues the curvature of its rim, where a global model of the
whole surface tends to cut the chord (docs/RESULTS.md).

Only the observed points near the holes support it (``spline_band``): far from a hole
they say nothing about it, and they would cost a dense solve. The support is thinned on
a grid of directions to at most ``spline_points`` points, one per cell (the one of
median radius, so that two surfaces seen along nearly the same direction do not force
the interpolant through both). Far outside its support the spline's value is
meaningless; the regressor clips it like any prediction.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..geometry.spherical import unit_directions

__all__ = ["SplineFit", "ThinPlateSpline", "fit_spline", "support_mask", "thin_directions",
           "MIN_SUPPORT"]

#: A spline needs at least this many support points; a thinner band is widened.
MIN_SUPPORT = 32
#: Widenings of the band (doubling each time) before all points are used.
MAX_WIDENINGS = 6


#: Query directions per block of :meth:`ThinPlateSpline.__call__` (a block holds one
#: kernel value per support point, twice: 512 x 4,000 float64 is 16 MB).
EVAL_CHUNK = 512


class ThinPlateSpline:
    """The thin-plate spline through values ``y`` (n,) at unit directions ``centres`` (n, 3):
    ``f(u) = sum_i a_i k(|u - c_i|) + b_0 + b . u`` with ``k(d) = d^2 log d``, the ``a``
    orthogonal to the linear polynomials, and ``smoothing`` added to the kernel matrix's
    diagonal (scipy's ``RBFInterpolator(kernel="thin_plate_spline", degree=1)``, the same
    function to rounding: a test checks it).

    On the sphere the squared chord is ``2 - 2 u . c``, so evaluating at m directions is one
    (m, 3) x (3, n) product and one logarithm per pair, and the symmetric system is solved
    by an LDL^T factorisation (half the work of LU). Raises ValueError when the centres
    lie on one plane (the linear part is then undetermined) and LinAlgError when the
    system is singular.
    """

    def __init__(self, centres: np.ndarray, y: np.ndarray, smoothing: float = 0.0) -> None:
        from scipy.linalg import LinAlgWarning, solve
        c = np.ascontiguousarray(centres, dtype=np.float64)
        n = c.shape[0]
        poly = np.hstack([np.ones((n, 1)), c])
        if n < 4 or np.linalg.matrix_rank(poly) < 4:
            raise ValueError(f"the {n} support directions lie on one plane: the spline's "
                             "linear part is undetermined")
        a = np.zeros((n + 4, n + 4))
        a[:n, :n] = 0.5 * self._kernel2(c @ c.T)
        a[np.arange(n), np.arange(n)] += smoothing
        a[:n, n:] = poly
        a[n:, :n] = poly.T
        rhs = np.concatenate([np.asarray(y, dtype=np.float64), np.zeros(4)])
        with warnings.catch_warnings():
            # scipy warns of a poor condition estimate; the smoothing and the check above
            # keep the system solvable, and a failed solve shows as non-finite numbers
            warnings.simplefilter("ignore", LinAlgWarning)
            sol = solve(a, rhs, assume_a="sym", check_finite=False)
        if not np.isfinite(sol).all():
            raise np.linalg.LinAlgError("the spline's system is singular")
        self.centres, self.weights, self.linear = c, sol[:n], sol[n:]

    @staticmethod
    def _kernel2(dot: np.ndarray) -> np.ndarray:
        """``2 d^2 log d = d^2 log(d^2)`` (0 at d = 0) from the dot products of unit vectors,
        in place of ``dot``."""
        dot *= -2.0
        dot += 2.0
        d2 = np.maximum(dot, 0.0, out=dot)
        lg = np.maximum(d2, 1e-300)
        return np.multiply(d2, np.log(lg, out=lg), out=d2)

    def value_and_gradient(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Values (m,) and gradients (m, 3) in R^3 at unit directions ``u`` (m, 3), from one
        kernel evaluation: with ``t = |u - c|^2 = 2 - 2 u . c`` the kernel term is
        ``t log t / 2`` and its gradient ``-(log t + 1) c`` (0 where ``u`` is a centre)."""
        u = np.asarray(u, dtype=np.float64)
        val = u @ self.linear[1:] + self.linear[0]
        grad = np.tile(self.linear[1:], (u.shape[0], 1))
        half = 0.5 * self.weights
        for s in range(0, u.shape[0], EVAL_CHUNK):
            t = np.maximum(2.0 - 2.0 * (u[s:s + EVAL_CHUNK] @ self.centres.T), 0.0)
            pos = t > 0
            lg = np.log(np.where(pos, t, 1.0))
            val[s:s + EVAL_CHUNK] += (t * lg) @ half
            d = np.where(pos, lg + 1.0, 0.0)
            d *= self.weights
            grad[s:s + EVAL_CHUNK] -= d @ self.centres
        return val, grad

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """Values (m,) at unit directions ``u`` (m, 3)."""
        u = np.asarray(u, dtype=np.float64)
        out = u @ self.linear[1:] + self.linear[0]
        half = 0.5 * self.weights
        for s in range(0, u.shape[0], EVAL_CHUNK):
            out[s:s + EVAL_CHUNK] += self._kernel2(u[s:s + EVAL_CHUNK] @ self.centres.T) @ half
        return out


@dataclass(frozen=True)
class SplineFit:
    """A fitted spline: ``predict(theta, phi)``; ``n_support`` points carry it, thinned
    from the samples ``band_index`` (indices into the fitted arrays), those within
    ``band_deg`` degrees of the directions it was asked to fill (None: every sample)."""

    interpolant: object
    n_support: int
    band_deg: float | None
    band_index: np.ndarray

    def predict(self, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """(k,) float64 radii (in the units of the fitted values)."""
        if theta.shape[0] == 0:
            return np.zeros(0)
        return np.asarray(self.interpolant(unit_directions(theta, phi)), dtype=np.float64)

    def predict_around(self, theta: np.ndarray, phi: np.ndarray, near_theta: np.ndarray,
                       near_phi: np.ndarray) -> np.ndarray:
        """(B, k) radii at the directions ``(near_theta, near_phi)`` (B, k), each a small
        angle from the direction ``(theta[j], phi[j])`` of its column (a finite-difference
        stencil): the value there plus its gradient times the offset, one kernel
        evaluation per column instead of one per direction; the error is second order in
        the offset (about 1e-6 relative at 1e-3 rad)."""
        if theta.shape[0] == 0:
            return np.zeros(near_theta.shape)
        u0 = unit_directions(theta, phi)
        val, grad = self.interpolant.value_and_gradient(u0)
        off = unit_directions(near_theta.reshape(-1), near_phi.reshape(-1)).reshape(
            near_theta.shape + (3,)) - u0[None]
        return val[None] + np.einsum("bkj,kj->bk", off, grad)


def support_mask(u: np.ndarray, targets: np.ndarray, band_deg: float) -> np.ndarray:
    """(n,) bool: the unit directions ``u`` (n, 3) within ``band_deg`` degrees of the
    nearest of ``targets`` (k, 3)."""
    from scipy.spatial import cKDTree
    if targets.shape[0] == 0 or u.shape[0] == 0:
        return np.zeros(u.shape[0], dtype=bool)
    chord, _ = cKDTree(targets).query(u, distance_upper_bound=2.0 * math.sin(
        math.radians(min(band_deg, 180.0)) / 2.0) + 1e-12)
    return np.isfinite(chord)


def thin_directions(u: np.ndarray, y: np.ndarray, max_points: int) -> np.ndarray:
    """Indices (sorted) of at most ``max_points`` (>= 8) of the directions ``u`` (n, 3):
    one per cell of a cubic grid on R^3, a cell size found by bisection (to 1 %) with few
    enough occupied, keeping the point whose ``y`` is the median of its cell (the lower
    middle for an even count). Deterministic; all of them when ``n <= max_points`` and
    no two coincide."""
    n = u.shape[0]
    if n == 0:
        return np.zeros(0, dtype=np.int64)

    def cells(h: float) -> tuple[np.ndarray, int]:
        # one integer per cell (the three cell indices in mixed radix): a 1-D unique is
        # many times faster than np.unique over rows, and groups the points the same way
        ijk = np.floor(u / h).astype(np.int64)
        ijk -= ijk.min(axis=0)
        span = ijk.max(axis=0) + 1
        if float(np.prod(span.astype(np.float64))) < 2.0 ** 62:
            key = (ijk[:, 0] * span[1] + ijk[:, 1]) * span[2] + ijk[:, 2]
            _, c = np.unique(key, return_inverse=True)
        else:                                   # cells too fine for one integer each
            _, c = np.unique(ijk, axis=0, return_inverse=True)
        c = c.reshape(-1)
        return c, int(c.max()) + 1

    cell, count = cells(1e-9)                     # only exact duplicates share a cell
    if count > max_points:
        lo, hi = 1e-9, 4.0                        # a cell of 4 holds the sphere in <= 8
        for _ in range(40):
            mid = math.sqrt(lo * hi)
            if cells(mid)[1] > max_points:
                lo = mid
            else:
                hi = mid
            if hi / lo < 1.01:
                break
        cell, count = cells(hi)
    order = np.lexsort((y, cell))                 # by cell, then by value
    c_sorted = cell[order]
    starts = np.flatnonzero(np.r_[True, c_sorted[1:] != c_sorted[:-1]])
    counts = np.diff(np.r_[starts, c_sorted.shape[0]])
    return np.sort(order[starts + (counts - 1) // 2])


#: The spline's smoothing (scipy RBFInterpolator's, on radii divided by their median):
#: enough to keep nearly coincident support points from making it oscillate, too little to
#: cost the real scans anything measurable.
SMOOTHING = 1e-4


def fit_spline(theta: np.ndarray, phi: np.ndarray, y: np.ndarray,
               targets: np.ndarray | None, band_deg: float, max_points: int,
               smoothing: float = SMOOTHING) -> SplineFit:
    """Fit the spline on the samples ``(theta, phi) -> y``.

    Parameters
    ----------
    theta, phi, y : (n,) float64
    targets : (k, 3) unit directions or None
        The directions to be filled (the missing cells' centres): only samples within
        ``band_deg`` degrees of one of them support the spline; the band is doubled (up
        to ``MAX_WIDENINGS`` times, at most to 180 degrees) until it holds
        ``MIN_SUPPORT`` samples, else every sample is used. None or empty: every sample.
    band_deg : float
    max_points : int
        The support is thinned to at most this many (:func:`thin_directions`); the solve
        is dense, O(max_points^3).
    smoothing : float
        0 interpolates, which two surfaces seen along nearly one direction make oscillate;
        larger values trade closeness for smoothness (added to the diagonal of the kernel
        matrix; the values are radii divided by their median).
    """
    u = unit_directions(theta, phi)
    band: float | None = None
    idx = np.arange(u.shape[0])
    if targets is not None and targets.shape[0] > 0:
        band = float(band_deg)
        for _ in range(MAX_WIDENINGS):
            mask = support_mask(u, targets, band)
            if mask.sum() >= MIN_SUPPORT or band >= 180.0:
                break
            band = min(2.0 * band, 180.0)
        if mask.sum() >= MIN_SUPPORT and band < 180.0:
            idx = np.flatnonzero(mask)
        else:
            band = None                             # the whole sphere: every sample
    keep = idx[thin_directions(u[idx], y[idx], max_points)]
    interp = ThinPlateSpline(u[keep], y[keep], float(smoothing))
    return SplineFit(interpolant=interp, n_support=int(keep.shape[0]), band_deg=band,
                     band_index=idx)
