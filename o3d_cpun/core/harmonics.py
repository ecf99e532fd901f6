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

__all__ = ["real_sph_basis", "SHFit", "fit_degree", "n_coefficients"]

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
    m < 0, ``Y_l^0``, ``sqrt(2) Re Y_l^m`` for m > 0 (theta polar, phi azimuth), so the
    first (L + 1)^2 columns are the basis of degree L.
    """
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
