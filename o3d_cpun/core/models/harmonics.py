"""Spherical-harmonics least squares: the classical polynomial model of r(theta, phi).

The paper cites data-driven polynomial models as the classical alternative to a network;
on the sphere the natural polynomial basis is the real spherical harmonics. A fit is
linear least squares, so it takes a fraction of a second, and its only choice is the
degree, which is chosen on held-out observed points: the rim band nearest the edge of the
observed directions, so the degree that extrapolates best into the band, not the one that
interpolates best (on random points it picks degrees that extrapolate wildly;
docs/RESULTS.md, "What did not work").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import linalg, special

__all__ = ["real_sph_basis", "real_sph_basis_reference", "SHFit", "fit_degree", "n_coefficients"]

#: Ridge weight relative to the mean diagonal of the normal matrix: keeps the solve stable
#: where the observed directions leave some harmonics unconstrained (a hole), small enough
#: not to bias a well-posed fit.
RIDGE = 1e-6


def n_coefficients(degree: int) -> int:
    """Number of real spherical harmonics of degree 0..``degree``: (degree + 1)^2."""
    return (degree + 1) ** 2


def real_sph_basis(theta: np.ndarray, phi: np.ndarray, degree: int) -> np.ndarray:
    """Real orthonormal spherical harmonics, (k, (degree + 1)^2) float64.

    Columns are ordered by degree l, then order m = -l..l: ``sqrt(2) Im Y_l^|m|`` for
    m < 0, ``Y_l^0``, ``sqrt(2) Re Y_l^m`` for m > 0 (theta polar, phi azimuth, the
    Condon-Shortley phase included as in ``scipy.special.sph_harm_y``), so the first
    (L + 1)^2 columns are the basis of degree L.

    The normalised associated Legendre functions come from the standard three-term
    recurrence in l at fixed m, the sectoral ones (l = m) from the one in m, and the
    azimuthal factors from the angle-addition recurrence: a few element-wise passes per
    column instead of a special-function call each. The columns agree with
    :func:`real_sph_basis_reference` to about 1e-13 up to degree 60 (a test checks it).
    """
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    k = theta.shape[0]
    out = np.empty((k, n_coefficients(degree)))
    x, s = np.cos(theta), np.sin(theta)
    cos_m, sin_m = [np.ones(k)], [np.zeros(k)]               # cos(m phi), sin(m phi)
    c1, s1 = np.cos(phi), np.sin(phi)
    for _ in range(degree):
        c, si = cos_m[-1], sin_m[-1]
        cos_m.append(c * c1 - si * s1)
        sin_m.append(si * c1 + c * s1)
    root2 = np.sqrt(2.0)
    p_mm = np.full(k, 1.0 / np.sqrt(4.0 * np.pi))            # normalised P_m^m, m = 0
    for m in range(degree + 1):
        if m > 0:
            p_mm = -np.sqrt((2.0 * m + 1.0) / (2.0 * m)) * s * p_mm
        p_prev, p_cur = None, p_mm
        for lv in range(m, degree + 1):
            if lv == m + 1:
                p_prev, p_cur = p_cur, np.sqrt(2.0 * m + 3.0) * x * p_cur
            elif lv > m + 1:
                a = np.sqrt((4.0 * lv * lv - 1.0) / (lv * lv - m * m))
                b = np.sqrt(((lv - 1.0) ** 2 - m * m) / (4.0 * (lv - 1.0) ** 2 - 1.0))
                p_prev, p_cur = p_cur, a * (x * p_cur - b * p_prev)
            centre = lv * lv + lv                            # the column of m = 0
            if m == 0:
                out[:, centre] = p_cur
            else:
                out[:, centre + m] = root2 * p_cur * cos_m[m]
                out[:, centre - m] = root2 * p_cur * sin_m[m]
    return out


def real_sph_basis_reference(theta: np.ndarray, phi: np.ndarray, degree: int) -> np.ndarray:
    """:func:`real_sph_basis` from ``scipy.special.sph_harm_y``, one call per (l, m): the
    slow, obviously-correct version the recurrence is checked against."""
    theta = np.asarray(theta, dtype=np.float64)
    phi = np.asarray(phi, dtype=np.float64)
    out = np.empty((theta.shape[0], n_coefficients(degree)))
    col = 0
    for lv in range(degree + 1):
        ys = {m: special.sph_harm_y(lv, m, theta, phi) for m in range(lv + 1)}
        for m in range(-lv, lv + 1):
            if m < 0:
                out[:, col] = np.sqrt(2.0) * ys[-m].imag
            elif m == 0:
                out[:, col] = ys[0].real
            else:
                out[:, col] = np.sqrt(2.0) * ys[m].real
            col += 1
    return out


def _solve(B: np.ndarray, y: np.ndarray) -> np.ndarray:
    G = B.T @ B
    lam = RIDGE * float(np.mean(np.diag(G))) if G.size else 0.0
    G[np.diag_indices_from(G)] += lam
    return linalg.solve(G, B.T @ y, assume_a="pos")


@dataclass(frozen=True)
class SHFit:
    """A fitted expansion: ``degree``, ``coef`` ((degree + 1)^2,), the held-out MSE of each
    degree tried (``scores``, index = degree; inf where untried) and the training MSE."""

    degree: int
    coef: np.ndarray
    scores: np.ndarray
    train_mse: float

    def predict(self, theta: np.ndarray, phi: np.ndarray) -> np.ndarray:
        """(k,) float64 values of the expansion."""
        return real_sph_basis(theta, phi, self.degree) @ self.coef


def fit_degree(theta: np.ndarray, phi: np.ndarray, y: np.ndarray, held_out: np.ndarray,
               max_degree: int) -> SHFit:
    """Least squares of ``y`` on the harmonics up to each degree 0..``max_degree``.

    Parameters
    ----------
    theta, phi, y : (n,) float64
    held_out : (n,) bool
        Points scored, not fitted, when choosing the degree; all False: the degree is
        ``max_degree`` limited so that there are at least 3 points per coefficient.
    max_degree : int

    Returns
    -------
    SHFit
        Refitted on every point at the chosen degree.
    """
    n = y.shape[0]
    # at least 3 points per coefficient, or the fit interpolates noise
    max_degree = max(0, min(max_degree, int(np.sqrt(max(n - int(held_out.sum()), 1) / 3.0)) - 1))
    B = real_sph_basis(theta, phi, max_degree)
    scores = np.full(max_degree + 1, np.inf)
    best = max_degree
    if held_out.any() and (~held_out).sum() >= 1:
        tr, va = ~held_out, held_out
        for d in range(max_degree + 1):
            k = n_coefficients(d)
            if tr.sum() < 3 * k:
                break
            c = _solve(B[tr, :k], y[tr])
            scores[d] = float(np.mean((B[va, :k] @ c - y[va]) ** 2))
        best = int(np.argmin(scores))
    k = n_coefficients(best)
    coef = _solve(B[:, :k], y)
    train_mse = float(np.mean((B[:, :k] @ coef - y) ** 2))
    return SHFit(degree=best, coef=coef, scores=scores, train_mse=train_mse)
