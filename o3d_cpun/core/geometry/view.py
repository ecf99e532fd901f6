"""A camera's view: where the camera was, where the object's centre lies, and which
directions the camera could not see.

One depth view shows one side of an object, so the centroid of what it shows lies near
the visible surface, far from the object's centre; and half the directions about that
centre are unobserved rather than empty. ``complete(cloud, viewpoint=...)`` uses both:
the spherical transform is taken about :func:`estimate_centre` (by default the middle of
the visible extent across the view, half the smaller lateral extent behind the nearest
visible point; benchmarks/single_view.py ``--centre`` compares the others), and
detection is told which cells lie beyond the silhouette (:func:`unseen_cells`), so that
they are missing without waiting for the density rule to grow into them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...errors import ConfigError, InputError
from .grid import Grid

__all__ = ["camera_centre", "CameraView", "estimate_centre", "CENTRE_METHODS",
           "unseen_cells", "UnseenCells", "view_frame", "check_camera", "MAX_CAMERA_DISTANCE"]

#: Centre estimates :func:`estimate_centre` knows.
CENTRE_METHODS = ("centroid", "extent", "sphere", "normals")
#: The estimate ``complete(..., viewpoint=...)`` uses (benchmarks/single_view.py
#: ``--centre`` compares the others).
CENTRE_METHOD = "extent"
#: Neighbours of each point for its normal (principal axes of the neighbourhood).
NORMAL_NEIGHBOURS = 16
#: Normals are estimated on a seeded subsample of at most this many points.
CENTRE_MAX_POINTS = 20_000
#: Weight of the extent estimate in the normals' least squares, relative to one normal
#: line: it decides only the directions the normal lines leave open (a flat face, or the
#: axis of a cylinder).
EXTENT_WEIGHT = 0.02
#: Azimuth sectors about the viewing axis in which the silhouette is found.
SILHOUETTE_SECTORS = 36
#: The silhouette of a sector is at this quantile of its observed directions' cosine to
#: the camera (a few stray points do not move it).
SILHOUETTE_QUANTILE = 0.005


#: A camera farther than this many RMS radii from the cloud's centre sees no depth (and
#: its squares overflow): refused, as a viewpoint in other units most likely is.
MAX_CAMERA_DISTANCE = 1e6


def check_camera(camera_unit: np.ndarray, points_unit: np.ndarray) -> None:
    """Refuse a camera centre ``camera_unit`` (3,) (in the unit frame, RMS radius 1) that is
    farther than :data:`MAX_CAMERA_DISTANCE` from the cloud or on one of its points
    ``points_unit`` (n, 3): ConfigError saying which."""
    with np.errstate(over="ignore", invalid="ignore"):
        d = float(np.linalg.norm(camera_unit))
    if not d <= MAX_CAMERA_DISTANCE:
        raise ConfigError(f"viewpoint is {d:.3g} times the cloud's RMS radius from its centre "
                          f"(at most {MAX_CAMERA_DISTANCE:.0e}): a camera that far sees no "
                          "depth; give the camera centre in the cloud's units")
    nearest = float(np.sqrt(np.min(np.sum((points_unit - camera_unit) ** 2, axis=1))))
    if nearest <= 1e-9:
        raise ConfigError("viewpoint lies on an observed point: a camera sees its points "
                          "from a distance; give the camera centre it was taken from")


def camera_centre(viewpoint: Any) -> np.ndarray:
    """The camera centre (3,) float64 in the input's units.

    ``viewpoint`` : a 3-vector (the camera centre) or a 4 x 4 Open3D camera extrinsic
    (world -> camera, ``[[R, t], [0, 0, 0, 1]]``; the centre is ``-R^T t``).

    Raises
    ------
    ConfigError : not numbers, another shape, NaN or inf, or an extrinsic whose rotation
        is not a rotation or whose last row is not (0, 0, 0, 1).
    """
    try:
        a = np.asarray(viewpoint, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"viewpoint must be a camera centre (3 numbers) or a 4 x 4 camera "
                          f"extrinsic, got {type(viewpoint).__name__}") from None
    if a.shape == (3,):
        if not np.isfinite(a).all():
            raise ConfigError(f"viewpoint has non-finite coordinates: {a.tolist()}")
        return a
    if a.shape != (4, 4):
        raise ConfigError(f"viewpoint must be a camera centre of shape (3,) or a 4 x 4 camera "
                          f"extrinsic, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ConfigError("the viewpoint extrinsic has non-finite entries")
    if not np.allclose(a[3], [0.0, 0.0, 0.0, 1.0], atol=1e-9):
        raise ConfigError(f"the viewpoint extrinsic's last row must be (0, 0, 0, 1), got "
                          f"{a[3].tolist()}")
    rot, t = a[:3, :3], a[:3, 3]
    err = float(np.abs(rot @ rot.T - np.eye(3)).max())
    if err > 1e-6 or np.linalg.det(rot) <= 0:
        raise ConfigError(f"the viewpoint extrinsic's 3 x 3 block is not a rotation "
                          f"(|R R^T - I| = {err:.2g}, det {np.linalg.det(rot):.3g}); expected "
                          "Open3D's world -> camera extrinsic")
    return -rot.T @ t


@dataclass(frozen=True)
class CameraView:
    """The camera of a one-view cloud in the unit frame, and how the centre was chosen.

    Attributes
    ----------
    camera : (3,) float64, the camera centre (unit frame before the pose).
    centre : (3,) float64, the estimated object centre (unit frame before the pose).
    method : str, the estimate (one of :data:`CENTRE_METHODS`).
    info : dict, what decided it (JSON-ready).
    """

    camera: np.ndarray
    centre: np.ndarray
    method: str
    info: dict


def _axes(points: np.ndarray, camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The viewing direction ``w`` (camera -> centroid, unit) and two lateral unit axes
    (2, 3), the principal axes of the points projected on the plane across ``w``."""
    c = points.mean(axis=0)
    w = c - camera
    w = w / np.linalg.norm(w)
    lat = (points - c) - np.outer((points - c) @ w, w)
    _, _, vt = np.linalg.svd(lat[:: max(1, lat.shape[0] // 5000)], full_matrices=False)
    a = vt[0] - (vt[0] @ w) * w
    a /= np.linalg.norm(a)
    return w, np.stack([a, np.cross(w, a)])


def _extent_centre(points: np.ndarray, camera: np.ndarray) -> tuple[np.ndarray, dict]:
    """The middle of the visible extent across the view, at the depth of the nearest
    visible point plus half the smaller lateral extent (exact for a sphere or a cylinder
    seen from the side: their silhouette lies in the plane of the centre)."""
    w, lat = _axes(points, camera)
    depth = (points - camera) @ w
    side = (points - camera) @ lat.T
    lo, hi = np.quantile(side, [0.005, 0.995], axis=0)
    half = 0.5 * (hi - lo)
    d0 = float(np.quantile(depth, 0.005))
    centre = camera + w * (d0 + float(half.min())) + lat.T @ (0.5 * (lo + hi))
    return centre, {"half_extents": half.tolist(), "nearest_depth": d0}


def _sphere_centre(points: np.ndarray) -> np.ndarray:
    """Centre of the least-squares sphere |p - c|^2 = rho^2 (algebraic fit)."""
    a = np.concatenate([2.0 * points, np.ones((points.shape[0], 1))], axis=1)
    b = np.sum(points * points, axis=1)
    sol, *_ = np.linalg.lstsq(a, b, rcond=None)
    return sol[:3]


def _normals(points: np.ndarray, camera: np.ndarray) -> np.ndarray:
    """Unit normals (n, 3) from the principal axes of each point's neighbourhood, turned
    toward the camera."""
    from scipy.spatial import cKDTree
    k = min(NORMAL_NEIGHBOURS, points.shape[0])
    _, idx = cKDTree(points).query(points, k=k)
    nb = points[idx] - points[idx].mean(axis=1, keepdims=True)
    cov = np.einsum("nki,nkj->nij", nb, nb)
    _, vec = np.linalg.eigh(cov)
    nrm = vec[:, :, 0]
    flip = np.einsum("ij,ij->i", nrm, camera - points) < 0
    nrm[flip] *= -1
    return nrm


def _normals_centre(points: np.ndarray, camera: np.ndarray, prior: np.ndarray
                    ) -> tuple[np.ndarray, dict]:
    """The point nearest, in least squares, to every normal line of the visible surface,
    with ``EXTENT_WEIGHT`` per line pulling it toward ``prior``: where the lines meet (a
    sphere's centre, a cylinder's axis) they decide, where they leave a direction open
    (along the axis, across a flat face) the prior does."""
    nrm = _normals(points, camera)
    proj = np.eye(3)[None] - nrm[:, :, None] * nrm[:, None, :]
    a = proj.sum(axis=0)
    b = np.einsum("nij,nj->i", proj, points)
    lam = EXTENT_WEIGHT * points.shape[0]
    centre = np.linalg.solve(a + lam * np.eye(3), b + lam * prior)
    ev = np.linalg.eigvalsh(a) / points.shape[0]
    return centre, {"normal_lines_rank": [round(float(e), 4) for e in ev]}


def estimate_centre(points: np.ndarray, camera: np.ndarray, method: str = "normals",
                    seed: int = 0) -> tuple[np.ndarray, dict]:
    """The object centre (3,) behind the visible points ``points`` (n, 3) seen from
    ``camera`` (3,), both in one frame.

    ``method``: ``"centroid"`` (the visible points' mean), ``"extent"`` (the middle of the
    visible extent, half the smaller lateral extent behind the nearest point),
    ``"sphere"`` (the least-squares sphere's centre), ``"normals"`` (where the normal
    lines meet, the extent estimate deciding what they leave open). Every estimate but
    the centroid is kept behind the nearest visible point, seen from the camera, and
    within the visible extent across the view. Returns the centre and a dict of what
    decided it.
    """
    if method not in CENTRE_METHODS:
        raise ConfigError(f"centre method must be one of {CENTRE_METHODS}, not {method!r}")
    p = np.asarray(points, dtype=np.float64)
    if p.shape[0] > CENTRE_MAX_POINTS:
        rng = np.random.default_rng(seed)
        p = p[np.sort(rng.choice(p.shape[0], CENTRE_MAX_POINTS, replace=False))]
    centroid = p.mean(axis=0)
    if method == "centroid":
        return centroid, {}
    prior, info = _extent_centre(p, camera)
    if method == "extent":
        c = prior
    elif method == "sphere":
        c = _sphere_centre(p)
    else:
        c, more = _normals_centre(p, camera, prior)
        info.update(more)
    # behind the nearest visible point and inside the visible extent across the view
    w, lat = _axes(p, camera)
    depth = (p - camera) @ w
    side = (p - camera) @ lat.T
    d_lo = float(np.quantile(depth, 0.005))
    half = np.asarray(info["half_extents"])
    d = float(np.clip((c - camera) @ w, d_lo, d_lo + 2.0 * float(half.max())))
    s = np.clip((c - camera) @ lat.T, side.min(axis=0), side.max(axis=0))
    clamped = camera + w * d + lat.T @ s
    info["clamped"] = bool(np.linalg.norm(clamped - c) > 1e-9 * (1 + np.linalg.norm(c)))
    info["shift_from_centroid"] = float(np.linalg.norm(clamped - centroid))
    return clamped, info


def view_frame(points_unit: np.ndarray, camera_unit: np.ndarray, method: str | None = None,
               seed: int = 0) -> CameraView:
    """The :class:`CameraView` of the unit-frame points seen from ``camera_unit``.

    Raises
    ------
    InputError : the camera lies inside the cloud (closer to the estimated centre than
        the visible points, or in front of none of them): no depth camera sees a surface
        from inside it.
    """
    cam = np.asarray(camera_unit, dtype=np.float64)
    p = np.asarray(points_unit, dtype=np.float64)
    centroid = p.mean(axis=0)
    dist = np.linalg.norm(p - cam, axis=1)
    reach = np.linalg.norm(p - centroid, axis=1)
    if np.linalg.norm(cam - centroid) <= np.quantile(reach, 0.5):
        raise InputError(
            f"the viewpoint lies inside the cloud ({np.linalg.norm(cam - centroid):.3g} "
            f"RMS radii from its centroid, nearer than half of its points, which lie up to "
            f"{reach.max():.3g} away): give the camera centre the cloud was seen from")
    method = CENTRE_METHOD if method is None else method
    centre, info = estimate_centre(p, cam, method, seed)
    info["camera_distance"] = float(dist.min())
    return CameraView(camera=cam, centre=centre, method=method, info=info)


def unseen_cells(grid: Grid, theta: np.ndarray, phi: np.ndarray, centre: np.ndarray,
                 camera: np.ndarray) -> np.ndarray:
    """(n_theta, n_phi) bool: the cells the camera could not see, about ``centre``.

    ``theta, phi`` (n,): the observed directions about ``centre``; ``camera`` (3,) in the
    same frame. About the viewing axis (``centre -> camera``) each azimuth sector has a
    silhouette, the smallest cosine to the camera among its observed directions; a cell
    whose every corner lies beyond its sector's silhouette faces away from the camera:
    nothing there could have been observed.
    """
    v = np.asarray(camera, dtype=np.float64) - np.asarray(centre, dtype=np.float64)
    dist = float(np.linalg.norm(v))
    if dist == 0.0 or theta.shape[0] == 0:
        return np.zeros(grid.shape, dtype=bool)
    v /= dist
    helper = np.eye(3)[int(np.argmin(np.abs(v)))]
    a = np.cross(v, helper)
    a /= np.linalg.norm(a)
    b = np.cross(v, a)

    def sector_cos(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        s = u @ v
        psi = np.arctan2(u @ b, u @ a)
        k = np.clip(((psi + math.pi) / (2 * math.pi) * SILHOUETTE_SECTORS).astype(np.int64),
                    0, SILHOUETTE_SECTORS - 1)
        return s, k

    st = np.sin(theta)
    u_obs = np.stack([st * np.cos(phi), st * np.sin(phi), np.cos(theta)], axis=1)
    s_obs, k_obs = sector_cos(u_obs)
    rim = np.full(SILHOUETTE_SECTORS, np.nan)
    for k in range(SILHOUETTE_SECTORS):
        sel = s_obs[k_obs == k]
        if sel.size:
            rim[k] = np.quantile(sel, SILHOUETTE_QUANTILE)
    # a sector the camera saw nothing in takes its neighbours' silhouette
    if np.isnan(rim).all():
        return np.zeros(grid.shape, dtype=bool)
    good = np.flatnonzero(~np.isnan(rim))
    for k in np.flatnonzero(np.isnan(rim)):
        gap = np.minimum(np.abs(good - k), SILHOUETTE_SECTORS - np.abs(good - k))
        rim[k] = rim[good[np.argmin(gap)]]
    # a cell is unseen when all four corners and its middle are beyond the silhouette
    ct = np.arccos(grid.cos_edges)
    out = np.ones(grid.shape, dtype=bool)
    for dt, dp in ((0, 0), (0, 1), (1, 0), (1, 1), (0.5, 0.5)):
        t = np.interp(np.arange(grid.n_theta) + dt, np.arange(grid.n_theta + 1), ct)
        p_ = np.interp(np.arange(grid.n_phi) + dp, np.arange(grid.n_phi + 1), grid.phi_edges)
        tt, pp = np.meshgrid(t, p_, indexing="ij")
        u = np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], axis=-1)
        s, k = sector_cos(u.reshape(-1, 3))
        out &= (s < rim[k]).reshape(grid.shape)
    return out


class UnseenCells:
    """``grid -> unseen_cells(grid, ...)`` for :func:`.detect.detect_holes`, keeping the
    mask it gave (``mask``, None before the call) for the report."""

    def __init__(self, theta: np.ndarray, phi: np.ndarray, centre: np.ndarray,
                 camera: np.ndarray) -> None:
        self.theta, self.phi, self.centre, self.camera = theta, phi, centre, camera
        self.mask: np.ndarray | None = None

    def __call__(self, grid: Grid) -> np.ndarray:
        self.mask = unseen_cells(grid, self.theta, self.phi, self.centre, self.camera)
        return self.mask

    @property
    def share(self) -> float:
        """Share of all directions (the grid's cells are equal in area) found unseen."""
        return 0.0 if self.mask is None else float(self.mask.mean())


#: A completion from one view is flagged low-confidence when the median confidence of its
#: completed points is below this: where the completion's own error estimate
#: (:mod:`.confidence`) exceeds 1 % of the diagonal, the benchmarks' F-score tolerance,
#: for most of the unseen side (docs/RESULTS.md, "One camera's view").
LOW_CONFIDENCE = 0.5


def view_report(view: CameraView, camera: np.ndarray, origin: np.ndarray, mean: np.ndarray,
                scale: float, unseen_share: float, confidence: np.ndarray) -> dict:
    """The report's ``view`` entry (JSON-ready; points in the input's units):
    ``camera``, the estimated centre (``centre_estimate``, by ``centre_method``), its
    distance from the visible points' mean (``centre_shift``), the share of directions
    the camera could not see about it (``unseen_share``), the completed points' mean and
    median confidence and ``low_confidence`` (median below :data:`LOW_CONFIDENCE`, or
    nothing added) with the reason in words."""
    mean_conf = float(np.mean(confidence)) if confidence.size else 0.0
    median_conf = float(np.median(confidence)) if confidence.size else 0.0
    low = median_conf < LOW_CONFIDENCE
    reason = None
    if not confidence.size:
        reason = "no point was completed"
    elif low:
        reason = (f"the completed points' median confidence {median_conf:.3f} is below "
                  f"{LOW_CONFIDENCE:.3f}: the completion's own error estimate exceeds 1 % "
                  "of the diagonal for most of the unseen side")
    return {"camera": np.asarray(camera, dtype=np.float64).tolist(),
            "centre_method": view.method, "centre_estimate": np.asarray(origin).tolist(),
            "centre_shift": float(np.linalg.norm(np.asarray(origin) - mean)),
            "unseen_share": float(unseen_share), "mean_confidence": mean_conf,
            "median_confidence": median_conf,
            "low_confidence": bool(low), "low_confidence_reason": reason,
            "estimate": {k: v for k, v in view.info.items()},
            "units": "input units; estimate: unit frame (RMS radii)"}

