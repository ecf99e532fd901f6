"""Local surfaces fitted to the observed points around one hole, for the holes a radial
function about the centre does not suit (flat faces, edges, elongated objects).

Each surface answers the question generation asks of the radial model: where does the
ray from the centre along a direction meet the surface (:meth:`radius`), and what is the
surface's normal there. Both work in the frame of the observed samples, the centre at
the origin.

- :class:`PiecewisePlanes`: the planes of the faces around the hole (found by RANSAC,
  refined by least squares), extended across it; a ray meets the nearest plane it points
  to, so two faces meet in the edge a box has (the convex hull of the planes seen from
  the centre).
- :class:`QuadricPatch`: a height field ``z = f(x, y)`` of second degree in the tangent
  frame of the points around the hole: a smooth surface that is no radial function.

NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["PiecewisePlanes", "QuadricPatch", "fit_planes", "fit_quadric"]

#: A plane takes at least this share of the points around the hole (and at least
#: ``MIN_PLANE_POINTS``) to count as a face.
MIN_PLANE_SHARE = 0.05
MIN_PLANE_POINTS = 24
#: At most this many faces around one hole.
MAX_PLANES = 6
#: The faces must explain at least this share of the points around the hole: planes
#: extend a piecewise-planar surrounding only (a faceted blob's facets, extended,
#: cut across the hole).
PLANE_COVER = 0.9
#: RANSAC hypotheses per face.
RANSAC_TRIALS = 200


@dataclass(frozen=True)
class PiecewisePlanes:
    """Planes ``normals[k] . x = offsets[k]`` (unit normals pointing away from the
    centre, offsets > 0) and the share of the points each explains."""

    normals: np.ndarray
    offsets: np.ndarray
    support: np.ndarray

    def radius(self, u: np.ndarray, r_ref: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """(r (m,), normals (m, 3)) where the rays along the unit directions ``u`` (m, 3)
        first meet a plane they point towards; NaN where they meet none."""
        cos = u @ self.normals.T                                  # (m, k)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(cos > 1e-6, self.offsets[None, :] / cos, np.inf)
        k = np.argmin(t, axis=1)
        r = t[np.arange(u.shape[0]), k]
        nrm = self.normals[k]
        bad = ~np.isfinite(r)
        r = np.where(bad, np.nan, r)
        nrm = np.where(bad[:, None], np.nan, nrm)
        return r, nrm


@dataclass(frozen=True)
class QuadricPatch:
    """``z = a x^2 + b xy + c y^2 + d x + e y + f`` in the frame ``origin`` + ``axes``
    (rows: x, y, z; z the normal, pointing away from the centre)."""

    origin: np.ndarray
    axes: np.ndarray
    coef: np.ndarray

    def radius(self, u: np.ndarray, r_ref: np.ndarray | None = None
               ) -> tuple[np.ndarray, np.ndarray]:
        """(r (m,), normals (m, 3)) where the rays along ``u`` (m, 3) meet the patch: of
        two meeting points the one nearest ``r_ref`` (m,) (the radial model's radius), or
        the nearer to the centre; NaN where a ray misses it."""
        a, b, c, d, e, f = self.coef
        ux, uy, uz = (u @ self.axes.T).T
        x0, y0, z0 = -(self.axes @ self.origin)
        # z(t) - f(x(t), y(t)) = A t^2 + B t + C along x = ux t + x0, ...
        qa = -(a * ux * ux + b * ux * uy + c * uy * uy)
        qb = uz - (2 * a * ux * x0 + b * (ux * y0 + uy * x0) + 2 * c * uy * y0 + d * ux
                   + e * uy)
        qc = z0 - (a * x0 * x0 + b * x0 * y0 + c * y0 * y0 + d * x0 + e * y0 + f)
        m = u.shape[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            disc = qb * qb - 4 * qa * qc
            sq = np.sqrt(np.where(disc >= 0, disc, np.nan))
            lin = np.abs(qa) < 1e-12 * np.maximum(np.abs(qb), 1e-300)
            # the numerically stable pair of roots; a linear equation where A vanishes
            q = -0.5 * (qb + np.copysign(sq, qb))
            t1 = np.where(lin, -qc / qb, q / qa)
            t2 = np.where(lin, np.nan, qc / q)
        roots = np.stack([t1, t2], 1)
        roots = np.where(np.isfinite(roots) & (roots > 0), roots, np.nan)
        ref = np.zeros(m) if r_ref is None else np.asarray(r_ref, dtype=np.float64)
        dist = np.abs(roots - ref[:, None])
        dist = np.where(np.isnan(dist), np.inf, dist)
        pick = np.argmin(dist, axis=1)
        r = roots[np.arange(m), pick]
        # the normal: the gradient of z - f(x, y) in the patch frame, turned to the world
        x, y = ux * r + x0, uy * r + y0
        g = np.stack([-(2 * a * x + b * y + d), -(b * x + 2 * c * y + e), np.ones(m)], 1)
        nrm = g @ self.axes
        nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
        bad = ~np.isfinite(r)
        return r, np.where(bad[:, None], np.nan, nrm)


def _plane_of(p: np.ndarray) -> tuple[np.ndarray, float]:
    """The least-squares plane (unit normal, offset) of the points ``p`` (k, 3)."""
    m = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - m, full_matrices=False)
    n = vt[-1]
    return n, float(n @ m)


def fit_planes(p: np.ndarray, tol: float, rng: np.random.Generator
               ) -> PiecewisePlanes | None:
    """The faces among the points ``p`` (k, 3) around a hole: RANSAC planes within ``tol``
    of at least ``MIN_PLANE_SHARE`` of the points each, at most ``MAX_PLANES``, each refined
    on its inliers; None where the faces explain less than ``PLANE_COVER`` of the points
    or a face's plane passes through the centre."""
    k = p.shape[0]
    need = max(MIN_PLANE_POINTS, int(MIN_PLANE_SHARE * k))
    left = np.arange(k)
    normals, offsets, support = [], [], []
    while len(normals) < MAX_PLANES and left.size >= need:
        q = p[left]
        trio = rng.integers(0, left.size, size=(RANSAC_TRIALS, 3))
        a, b, c = q[trio[:, 0]], q[trio[:, 1]], q[trio[:, 2]]
        n = np.cross(b - a, c - a)
        ln = np.linalg.norm(n, axis=1)
        ok = ln > 1e-12
        if not ok.any():
            break
        n = n[ok] / ln[ok, None]
        off = np.einsum("ij,ij->i", n, a[ok])
        counts = (np.abs(q @ n.T - off[None, :]) <= tol).sum(axis=0)
        best = int(np.argmax(counts))
        if counts[best] < need:
            break
        inl = np.abs(q @ n[best] - off[best]) <= tol
        nrm, d = _plane_of(q[inl])
        inl = np.abs(q @ nrm - d) <= tol           # re-taken about the refined plane
        if inl.sum() < need:
            break
        nrm, d = _plane_of(q[inl])
        if d < 0:
            nrm, d = -nrm, -d
        if d <= 1e-9 * max(1.0, float(np.abs(q).max())):
            return None                            # a plane through the centre
        normals.append(nrm)
        offsets.append(d)
        support.append(float(inl.sum()) / k)
        left = left[~inl]
    if not normals or sum(support) < PLANE_COVER:
        return None
    return PiecewisePlanes(np.array(normals), np.array(offsets), np.array(support))


def fit_quadric(p: np.ndarray) -> QuadricPatch | None:
    """The second-degree height field of the points ``p`` (k, 3) in their tangent frame
    (principal axes; the normal the axis of least spread, turned away from the centre);
    None for fewer than 12 points."""
    if p.shape[0] < 12:
        return None
    m = p.mean(axis=0)
    _, _, vt = np.linalg.svd(p - m, full_matrices=False)
    axes = vt.copy()
    if axes[2] @ m < 0:
        axes[2] = -axes[2]
    if np.linalg.det(axes) < 0:
        axes[1] = -axes[1]
    x, y, z = ((p - m) @ axes.T).T
    design = np.stack([x * x, x * y, y * y, x, y, np.ones_like(x)], 1)
    scale = np.abs(design).max(axis=0)
    scale[scale == 0] = 1.0
    coef, *_ = np.linalg.lstsq(design / scale, z, rcond=None)
    return QuadricPatch(origin=m, axes=axes, coef=coef / scale)
