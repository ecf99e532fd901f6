"""Seeded synthetic surfaces with exact ground truth (paper section 2.2 and tests).

Every generator samples points uniformly by area and returns ``(points, normals)``, both
(n, 3) float64, outward unit normals. Axes follow the benchmark protocol: symmetry axis
along z.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["cone", "cylinder", "ellipsoid", "cuboid", "sphere", "SHAPES", "sample_shape",
           "cut_box", "cut_cap", "double_wall", "sample_mesh"]


def _rng(seed: int | np.random.Generator) -> np.random.Generator:
    return seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)


def _split(n: int, areas: list[float], rng: np.random.Generator) -> np.ndarray:
    return rng.multinomial(n, np.asarray(areas) / np.sum(areas))


def _disk(k: int, radius: float, z: float, up: bool, rng: np.random.Generator):
    rad = radius * np.sqrt(rng.random(k))
    a = rng.uniform(-np.pi, np.pi, k)
    p = np.stack([rad * np.cos(a), rad * np.sin(a), np.full(k, z)], axis=1)
    nrm = np.zeros((k, 3))
    nrm[:, 2] = 1.0 if up else -1.0
    return p, nrm


def cone(n: int = 30000, seed: int | np.random.Generator = 0, radius: float = 0.5,
         height: float = 1.0, base: bool = True):
    """Cone with apex at z = height, base disk at z = 0 (included when ``base``)."""
    rng = _rng(seed)
    slant = np.hypot(radius, height)
    k_side, k_base = _split(n, [np.pi * radius * slant, np.pi * radius ** 2 if base else 0.0], rng)
    # lateral area grows linearly with distance from the apex: s = sqrt(u)
    s = np.sqrt(rng.random(k_side))
    a = rng.uniform(-np.pi, np.pi, k_side)
    rho = radius * s
    side = np.stack([rho * np.cos(a), rho * np.sin(a), height * (1 - s)], axis=1)
    ns = np.stack([height * np.cos(a), height * np.sin(a), np.full(k_side, radius)], axis=1)
    ns /= np.linalg.norm(ns, axis=1, keepdims=True)
    bp, bn = _disk(k_base, radius, 0.0, False, rng)
    return np.vstack([side, bp]), np.vstack([ns, bn])


def cylinder(n: int = 30000, seed: int | np.random.Generator = 0, radius: float = 0.5,
             height: float = 1.0):
    """Closed cylinder, axis z, from z = 0 to z = height, both caps."""
    rng = _rng(seed)
    k_side, k_bot, k_top = _split(n, [2 * np.pi * radius * height, np.pi * radius ** 2,
                                      np.pi * radius ** 2], rng)
    a = rng.uniform(-np.pi, np.pi, k_side)
    side = np.stack([radius * np.cos(a), radius * np.sin(a), rng.uniform(0, height, k_side)], 1)
    ns = np.stack([np.cos(a), np.sin(a), np.zeros(k_side)], 1)
    bp, bn = _disk(k_bot, radius, 0.0, False, rng)
    tp, tn = _disk(k_top, radius, height, True, rng)
    return np.vstack([side, bp, tp]), np.vstack([ns, bn, tn])


def ellipsoid(n: int = 30000, seed: int | np.random.Generator = 0,
              axes: tuple[float, float, float] = (0.6, 0.4, 0.3)):
    """Ellipsoid with semi-axes ``axes``, uniform by area (rejection sampling)."""
    rng = _rng(seed)
    a, b, c = axes
    out = []
    got = 0
    gmax = max(b * c, a * c, a * b)
    while got < n:
        u = rng.normal(size=(2 * n, 3))
        u /= np.linalg.norm(u, axis=1, keepdims=True)
        g = np.sqrt((b * c * u[:, 0]) ** 2 + (a * c * u[:, 1]) ** 2 + (a * b * u[:, 2]) ** 2)
        keep = u[rng.random(2 * n) < g / gmax]
        out.append(keep)
        got += keep.shape[0]
    u = np.vstack(out)[:n]
    p = u * np.array([a, b, c])
    nrm = p / np.array([a * a, b * b, c * c])
    return p, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


def cuboid(n: int = 30000, seed: int | np.random.Generator = 0,
           size: tuple[float, float, float] = (1.0, 0.7, 0.5)):
    """Box surface with edge lengths ``size``, centred at the origin."""
    rng = _rng(seed)
    sx, sy, sz = size
    areas = [sy * sz, sy * sz, sx * sz, sx * sz, sx * sy, sx * sy]
    ks = _split(n, areas, rng)
    pts, nrms = [], []
    h = np.array(size) / 2
    for face, k in enumerate(ks):
        axis, sign = face // 2, (1.0 if face % 2 == 0 else -1.0)
        p = rng.uniform(-h, h, size=(k, 3))
        p[:, axis] = sign * h[axis]
        nr = np.zeros((k, 3))
        nr[:, axis] = sign
        pts.append(p)
        nrms.append(nr)
    return np.vstack(pts), np.vstack(nrms)


def sphere(n: int = 5000, seed: int | np.random.Generator = 0, radius: float = 1.0):
    """Sphere of ``radius`` about the origin."""
    rng = _rng(seed)
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    return radius * u, u.copy()


SHAPES: dict[str, Callable] = {"cone": cone, "cylinder": cylinder, "ellipsoid": ellipsoid,
                               "cuboid": cuboid, "sphere": sphere}


def sample_shape(name: str, n: int, seed: int = 0):
    """``(points, normals)`` of the named shape; ``name`` in :data:`SHAPES`."""
    try:
        return SHAPES[name](n=n, seed=seed)
    except KeyError:
        raise ValueError(f"unknown shape {name!r}; known: {sorted(SHAPES)}") from None


def cut_box(points: np.ndarray, lo, hi) -> np.ndarray:
    """Boolean mask (n,) of the points inside the axis-aligned box [lo, hi] (the removed part)."""
    lo = np.asarray(lo, dtype=np.float64)
    hi = np.asarray(hi, dtype=np.float64)
    return np.all((points >= lo) & (points <= hi), axis=1)


def cut_cap(points: np.ndarray, direction, angle: float) -> np.ndarray:
    """Boolean mask of points whose direction from the centroid lies within ``angle``
    (radians) of ``direction``: a spherical cap to remove."""
    d = points - points.mean(axis=0)
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    u = np.asarray(direction, dtype=np.float64)
    u = u / np.linalg.norm(u)
    return d @ u >= np.cos(angle)


def double_wall(points: np.ndarray, cut: np.ndarray, n: int = 40, seed: int = 0,
                rim_deg: float = 40.0) -> np.ndarray:
    """The points outside ``cut``, followed by ``n`` more beside observed ones whose
    direction from the observed centroid lies within ``rim_deg`` degrees of +z (the rim
    of a cap cut around +z), each 1e-4 rad off and at 5 % more radius: a scanner's badly
    registered second view, two surfaces seen along nearly one direction."""
    obs = points[~cut]
    c = obs.mean(0)
    u = obs - c
    rad = np.linalg.norm(u, axis=1)
    u /= rad[:, None]
    rng = np.random.default_rng(seed)
    pick = rng.choice(np.flatnonzero(u[:, 2] > np.cos(np.radians(rim_deg))), n,
                      replace=False)
    extra = c + (u[pick] + rng.normal(scale=1e-4, size=(n, 3))) * (1.05 * rad[pick])[:, None]
    return np.vstack([obs, extra])


def sample_mesh(vertices: np.ndarray, triangles: np.ndarray, n: int,
                seed: int | np.random.Generator = 0) -> np.ndarray:
    """``n`` points (n, 3) float64 uniformly by area on a triangle mesh (seeded)."""
    rng = _rng(seed)
    v = np.asarray(vertices, dtype=np.float64)
    t = np.asarray(triangles, dtype=np.int64)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    if t.shape[0] == 0 or area.sum() <= 0:
        raise ValueError("the mesh has no triangle with a positive area")
    k = rng.choice(t.shape[0], size=n, p=area / area.sum())
    u, w = rng.random(n), rng.random(n)
    flip = u + w > 1
    u[flip], w[flip] = 1 - u[flip], 1 - w[flip]
    return a[k] + u[:, None] * (b[k] - a[k]) + w[:, None] * (c[k] - a[k])
