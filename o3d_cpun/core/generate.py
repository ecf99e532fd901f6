"""New points inside the missing cells, at the observed surface density (paper 3.2).

For a surface r(theta, phi) the area element is (with u the unit direction)

    dA = |P_theta x P_phi| dtheta dphi = r * sqrt(r^2 + r_theta^2 + r_phi^2 / sin^2 theta) dOmega,

so the surface area of a cell follows from the fitted radius and its derivatives. The
observed density is points per unit surface area in the occupied cells around each hole;
a missing cell receives ``density * area`` points, minus the part of the cell that is
already observed (candidates closer to an observed direction than the local point spacing
are dropped, so partly observed rim cells are filled only where they are empty).
"""

from __future__ import annotations

import dataclasses

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from .geometry.grid import Detection, grow_cells
from .detect import missing_share
from .geometry.spherical import chord_angle, unit_directions

__all__ = ["surface_frame", "cell_areas", "generate_directions", "Generated",
           "generate_points", "GeneratedPoints"]

Predict = Callable[[np.ndarray, np.ndarray], np.ndarray]

#: Finite-difference step (radians) for the surface derivatives.
FD_STEP = 1e-3


#: Directions per chunk of :func:`surface_frame` (its stencil predicts five times as many
#: points; the chunks bound the memory of a 10-million-point cloud's generation).
FRAME_CHUNK = 65536


def surface_frame(predict: Predict, theta: np.ndarray, phi: np.ndarray):
    """Radius, area factor dA/dOmega and outward unit normal of the fitted surface.

    Returns
    -------
    r : (k,) float64
    area_factor : (k,) float64, dA / dOmega = r * sqrt(r^2 + r_t^2 + r_p^2 / sin^2 theta).
    normals : (k, 3) float64, unit, P_theta x P_phi oriented away from the centre.

    More than ``FRAME_CHUNK`` directions are done in chunks of that many.
    """
    k = theta.shape[0]
    if k > FRAME_CHUNK:
        parts = [_surface_frame(predict, theta[s:s + FRAME_CHUNK], phi[s:s + FRAME_CHUNK])
                 for s in range(0, k, FRAME_CHUNK)]
        return tuple(np.concatenate(a) for a in zip(*parts))
    return _surface_frame(predict, theta, phi)


def _surface_frame(predict: Predict, theta: np.ndarray, phi: np.ndarray):
    """:func:`surface_frame` in one piece."""
    h = FD_STEP
    k = theta.shape[0]
    th = np.clip(theta, h, math.pi - h)          # central differences stay inside [0, pi]
    allt = np.stack([th, th + h, th - h, th, th])
    allp = np.stack([phi, phi, phi, phi + h, phi - h])
    stencil = getattr(predict, "stencil", None)
    if stencil is not None:      # the completed surface: its spline once per direction
        rr = stencil(th, phi, allt, allp).reshape(-1)
    else:
        rr = predict(allt.reshape(-1), allp.reshape(-1))
    r, rtp, rtm, rpp, rpm = (rr[m * k:(m + 1) * k] for m in range(5))
    r_t = (rtp - rtm) / (2 * h)
    r_p = (rpp - rpm) / (2 * h)
    st = np.maximum(np.sin(th), 1e-9)
    area_factor = r * np.sqrt(r * r + r_t * r_t + (r_p / st) ** 2)
    u = unit_directions(th, phi)
    u_t = np.stack([np.cos(th) * np.cos(phi), np.cos(th) * np.sin(phi), -np.sin(th)], 1)
    u_p = np.stack([-np.sin(phi), np.cos(phi), np.zeros_like(phi)], 1)   # = du/dphi / sin
    p_t = r_t[:, None] * u + r[:, None] * u_t
    p_p = (r_p / st)[:, None] * u + r[:, None] * u_p            # dP/dphi divided by sin
    nrm = np.cross(p_t, p_p)
    nn = np.linalg.norm(nrm, axis=1, keepdims=True)
    nrm = np.where(nn > 0, nrm / np.maximum(nn, 1e-300), u)
    flip = np.einsum("ij,ij->i", nrm, u) < 0
    nrm[flip] *= -1
    return r, area_factor, nrm


def cell_areas(predict: Predict, det: Detection, cells: np.ndarray, sub: int = 3) -> np.ndarray:
    """Fitted-surface area of each cell in ``cells`` ((k, 2) rows, columns), (k,) float64.

    The area factor is averaged over a ``sub`` x ``sub`` equal-area sub-grid of the cell.
    """
    g = det.grid
    if cells.shape[0] == 0:
        return np.zeros(0)
    th, ph = g.sample_cells(cells[:, 0], cells[:, 1], (np.arange(sub) + 0.5) / sub)
    _, af, _ = surface_frame(predict, th, ph)
    return af.reshape(cells.shape[0], sub * sub).mean(1) * g.cell_solid_angle


def _density_map(predict: Predict, det: Detection, occupied: np.ndarray,
                 where: np.ndarray) -> np.ndarray:
    """Observed points per unit fitted-surface area of the occupied cells in ``where``
    (a grid-shaped bool mask), NaN elsewhere; grid-shaped float64. A cell's area depends
    on that cell alone, so any subset gives the same numbers as the whole grid."""
    cells = where & occupied
    out = np.full(det.grid.shape, np.nan)
    with np.errstate(divide="ignore", invalid="ignore"):
        out[cells] = det.counts[cells] / cell_areas(predict, det, np.argwhere(cells))
    return out


@dataclass(frozen=True)
class Generated:
    """Directions of the new points and what they were derived from.

    Attributes
    ----------
    theta, phi : (m,) float64
    region : (m,) int64, label of the missing region each point completes.
    density : dict, region label -> observed points per unit area used for it.
    nearest_observed : (m,) float64, angle (radians) to the nearest observed direction.
    expected : float, the count the densities and areas asked for (before any limit and
        before the candidates next to observed directions were dropped).
    limited : bool, the expected count was scaled down to ``max_expected``.
    below_scale : tuple of int, labels of the regions whose empty part holds less surface
        than one of their grid cells: a dip in the density below the grid's resolution,
        not a hole; they get no points.
    left_open : tuple of int, labels of the regions whose surface asked for more than
        ``SHARE_LIMIT`` times their share of points (their rim's points per cell times
        their cells): no surface predicts them; they get no points.
    open_side : tuple of int, labels of the regions that asked for more points than
        ``OPEN_SIDE_LIMIT`` times the observed cloud holds: the unseen side of an open
        surface, not a hole; they get no points.
    """

    theta: np.ndarray
    phi: np.ndarray
    region: np.ndarray
    density: dict
    nearest_observed: np.ndarray
    expected: float = 0.0
    limited: bool = False
    below_scale: tuple = ()
    left_open: tuple = ()
    open_side: tuple = ()


def generate_directions(predict: Predict, det: Detection, obs_theta: np.ndarray,
                        obs_phi: np.ndarray, rng: np.random.Generator, density_scale: float = 1.0,
                        max_points: int = 2_000_000, ring: int = 2,
                        fill_predict: Predict | None = None,
                        max_expected: float | None = None,
                        tree: cKDTree | None = None,
                        max_region: float | None = None) -> Generated:
    """Directions for new points in the missing regions of ``det``.

    The density of each region is the median of count / area over the occupied, not
    missing cells within ``ring`` cells of it (the whole observed surface if none are),
    the areas from ``predict``. The missing cells' areas, and the radius that sets the
    spacing kept from observed directions, come from ``fill_predict`` (the surface the
    new points will lie on; None: ``predict``). Where the expected count of all regions
    exceeds ``max_expected``, every region's is scaled down to it (``limited``).
    ``tree``: a k-d tree of the observed unit directions, when the caller has one.
    A region whose expected count exceeds ``max_region`` gets no points (``open_side``).
    """
    fill = predict if fill_predict is None else fill_predict
    g = det.grid
    empty = Generated(np.zeros(0), np.zeros(0), np.zeros(0, np.int64), {}, np.zeros(0))
    if not det.regions:
        return empty
    occupied = (~det.missing) & (det.counts > 0)
    # the densities are needed in the ring around each hole only; the whole observed
    # surface's (the fallback of a region without an occupied ring cell) on demand
    rings = [grow_cells(reg.mask(g), ring) & occupied for reg in det.regions]
    dens_map = _density_map(predict, det, occupied, np.logical_or.reduce(rings))
    global_density = None
    if tree is None:
        tree = cKDTree(unit_directions(obs_theta, obs_phi))

    # first the expected count of every region, then the sampling: a count out of all
    # proportion (a surface that is no radial function) is scaled down before any
    # candidate is drawn, so generation stays bounded
    planned, dens, left_open, open_side = [], {}, [], []
    for reg, near_cells in zip(det.regions, rings):
        near = dens_map[near_cells]
        near = near[np.isfinite(near)]
        if not near.size and global_density is None:
            everywhere = _density_map(predict, det, occupied, occupied)
            global_density = float(np.nanmedian(everywhere)) if occupied.any() else 0.0
        rho = float(np.median(near)) if near.size else global_density
        dens[reg.label] = rho
        if rho <= 0:
            continue
        expect = rho * density_scale * cell_areas(fill, det, reg.cells)
        per_cell = det.counts[near_cells].mean() if near_cells.any() else \
            det.counts[occupied].mean() if occupied.any() else 0.0
        if expect.sum() > SHARE_LIMIT * density_scale * per_cell * reg.n_cells:
            left_open.append(reg.label)
            continue
        if max_region is not None and expect.sum() > max_region:
            open_side.append(reg.label)
            continue
        planned.append((reg, rho, expect))
    expected = float(sum(np.sum(e) for _, _, e in planned))
    limited = max_expected is not None and expected > max_expected
    if limited:
        planned = [(reg, rho, e * (max_expected / expected)) for reg, rho, e in planned]
    thetas, phis, labels, chords, below = [], [], [], [], []
    budget = max_points
    for reg, rho, expect in planned:
        if budget <= 0:
            continue
        # stochastic rounding keeps the expected count exact
        k = np.floor(expect).astype(np.int64) + (rng.random(expect.shape[0]) < expect % 1)
        k = np.minimum(k, 10 * int(np.ceil(expect.max())) + 10)
        total = int(k.sum())
        if total == 0:
            continue
        ci = np.repeat(reg.cells[:, 0], k)
        cj = np.repeat(reg.cells[:, 1], k)
        cz = g.cos_edges[ci] + (g.cos_edges[ci + 1] - g.cos_edges[ci]) * rng.random(total)
        ph = g.phi_edges[cj] + (g.phi_edges[cj + 1] - g.phi_edges[cj]) * rng.random(total)
        th = np.arccos(np.clip(cz, -1.0, 1.0))
        r_c = fill(th, ph)
        # angular spacing of the observed points at this distance: 1 / (r sqrt(rho))
        spacing = 1.0 / (np.maximum(r_c, 1e-12) * math.sqrt(rho * density_scale))
        dist, _ = tree.query(unit_directions(th, ph), k=1)
        keep = dist >= spacing
        if keep.sum() < expect.mean():
            # the candidates away from observed directions cover less than one cell's
            # share of surface: nothing the grid resolves is missing there
            below.append(reg.label)
            continue
        th, ph, dist = th[keep], ph[keep], dist[keep]
        if th.shape[0] > budget:
            sel = np.sort(rng.choice(th.shape[0], size=budget, replace=False))
            th, ph, dist = th[sel], ph[sel], dist[sel]
        budget -= th.shape[0]
        thetas.append(th)
        phis.append(ph)
        chords.append(dist)
        labels.append(np.full(th.shape[0], reg.label, dtype=np.int64))
    if not thetas:
        return Generated(empty.theta, empty.phi, empty.region, dens, empty.nearest_observed,
                         expected, limited, tuple(below), tuple(left_open), tuple(open_side))
    th = np.concatenate(thetas)
    ph = np.concatenate(phis)
    # the chord to the nearest observed direction, queried once above, as an angle
    near = chord_angle(np.concatenate(chords))
    return Generated(theta=th, phi=ph, region=np.concatenate(labels), density=dens,
                     nearest_observed=near, expected=expected, limited=limited,
                     below_scale=tuple(below), left_open=tuple(left_open),
                     open_side=tuple(open_side))


#: The most points one hole takes, as a multiple of its share: the observed points per
#: cell of its rim times its cells (a hole that looked from the centre like its
#: surroundings). Beyond it the surface bulges or runs along the rays (a shape no radial
#: function fits); the hole is left open and reported.
SHARE_LIMIT = 4.0

#: The most points one region takes, as a multiple of the observed points: a region with
#: more surface than twice the observed cloud is the unseen side of an open surface (a
#: range map, one side of an object), not a hole; it is left open (``viewpoint=`` asks
#: for a single view's unseen side).
OPEN_SIDE_LIMIT = 2.0

#: The most points a completion adds, as a multiple of what a sphere with the same holes
#: would get (``n_observed * share / (1 - share)``, share: the holes' solid angle): the
#: surface's slope and distance make a real object's count differ from a sphere's by a
#: few times at most; far beyond that the surface is no radial function about the centre.
PROPORTION_LIMIT = 10.0


def proportional_limit(n_observed: int, det: Detection, cfg) -> float:
    """The expected count :func:`generate_points` allows (see ``PROPORTION_LIMIT``): at
    least 1000 points times ``density_scale``."""
    share = min(missing_share(det), 0.99)
    sphere = n_observed * share / (1.0 - share)
    return PROPORTION_LIMIT * max(sphere, 1000.0) * cfg.density_scale


@dataclass(frozen=True)
class GeneratedPoints:
    """What :func:`generate_points` adds, in the frame it was given (about ``centre``).

    Attributes
    ----------
    directions : Generated, the directions and their regions.
    points : (m, 3) float64, the new points.
    normals : (m, 3) float64, the completed surface's unit normals there.
    r_model : (m,) float64, the model's combined radius (before the rim correction).
    r : (m,) float64, the completed radius (after it).
    spread : (m,) float64, the restarts' spread (inf where a prediction was capped).
    capped, implausible : int, predictions capped / with a restart left out.
    neighbours : (resid, angle) of :func:`.rim.rim_neighbours`, or (None, None).
    rim_report : dict or None, the rim correction's size and which model carried it.
    beyond_plausible : int, directions left without a point because the completed radius
        there was above ``plausible_radius`` times the largest observed radius.
    """

    directions: Generated
    points: np.ndarray
    normals: np.ndarray
    r_model: np.ndarray
    r: np.ndarray
    spread: np.ndarray
    capped: int
    implausible: int
    neighbours: tuple
    rim_report: dict | None
    beyond_plausible: int = 0


def generate_points(model, sph, det: Detection, cfg, rng: np.random.Generator,
                    centre: np.ndarray, rim: bool = True,
                    surfaces: list | None = None, open_side: bool = True) -> GeneratedPoints:
    """The generation stage: new points in the missing regions of ``det`` on the completed
    surface (the fitted ``model`` plus the rim correction, :class:`.rim.CompletedSurface`),
    at the observed density (``cfg.density_scale``, ``cfg.max_new_points``), with normals.
    ``sph``: the observed samples about ``centre`` (3,); ``rim=False``: the model's own
    surface (the pose's quick fill). ``surfaces``: the :class:`.surfaces.HoleSurface` of
    each region; a hole given a local surface gets its points where the rays meet that
    surface (the completed radial surface where a ray misses it). ``open_side``: a region
    asking for more than ``OPEN_SIDE_LIMIT`` times the observed points is left open."""
    from .geometry.pose import missing_cell_samples
    from .models.surface import CompletedSurface, corrected_radius, rim_neighbours

    surface = CompletedSurface(model, sph, missing_cell_samples(det)) if rim else None
    gen = generate_directions(model.predict, det, sph.theta, sph.phi, rng,
                              density_scale=cfg.density_scale, max_points=cfg.max_new_points,
                              fill_predict=surface,
                              max_expected=proportional_limit(len(sph), det, cfg),
                              tree=None if surface is None else surface.tree,
                              max_region=OPEN_SIDE_LIMIT * len(sph) if open_side else None)
    zero = np.zeros((0, 3))
    if not gen.theta.size:
        return GeneratedPoints(gen, zero, zero, np.zeros(0), np.zeros(0), np.zeros(0), 0, 0,
                               (None, None), None)
    pred = model.predict_details(gen.theta, gen.phi)
    r_model, spread = pred.r, pred.spread
    _, _, normals = surface_frame(model.predict if surface is None else surface,
                                  gen.theta, gen.phi)
    neighbours = (None, None)
    r_new, rim_report = r_model, None
    if surface is not None:
        neighbours = rim_neighbours(model, sph, gen.theta, gen.phi, tree=surface.tree)
        corr = surface.correction(gen.theta, gen.phi, neighbours=neighbours)
        r_new = corrected_radius(r_model, corr, spread, surface.cap)
        s = max(model.r_scale_, 1e-300)
        rim_report = {"mean_abs": float(np.mean(np.abs(r_new - r_model)) / s),
                      "max_abs": float(np.max(np.abs(r_new - r_model)) / s),
                      "model": surface.used, "spline_error": surface.failed,
                      "units": "relative to the median observed radius"}
    capped, implausible = pred.capped, pred.implausible
    if surfaces:
        r_new, normals = _on_local_surfaces(surfaces, gen, r_new, normals)
    # nothing is added farther out than the observed surface allows: the rule that
    # outvotes a restart (plausible_radius) applies to the points themselves
    far = (r_new > cfg.plausible_radius * float(sph.r.max()) if cfg.plausible_radius > 0
           else np.zeros(r_new.shape, dtype=bool))
    if far.any():
        keep = ~far
        gen = dataclasses.replace(gen, theta=gen.theta[keep], phi=gen.phi[keep],
                                  region=gen.region[keep],
                                  nearest_observed=gen.nearest_observed[keep])
        r_model, r_new, spread, normals = r_model[keep], r_new[keep], spread[keep], normals[keep]
        capped, implausible = capped[keep], implausible[keep]
        if neighbours[0] is not None:
            neighbours = tuple(a[keep] for a in neighbours)
    points = centre + unit_directions(gen.theta, gen.phi) * r_new[:, None]
    return GeneratedPoints(gen, points, normals, r_model, r_new, spread,
                           int(capped.sum()), int(implausible.sum()), neighbours,
                           rim_report, beyond_plausible=int(far.sum()))


def _on_local_surfaces(surfaces: list, gen: Generated, r: np.ndarray, normals: np.ndarray
                       ) -> tuple[np.ndarray, np.ndarray]:
    """The radii and normals of the directions ``gen`` where their hole chose a local
    surface: where the ray meets it, within a factor of 2 of the completed radial
    surface's radius ``r``; elsewhere ``r`` and ``normals`` as they are."""
    r, normals = r.copy(), normals.copy()
    u = None
    for hs in surfaces:
        if hs.surface is None:
            continue
        sel = np.flatnonzero(gen.region == hs.label)
        if not sel.size:
            continue
        if u is None:
            u = unit_directions(gen.theta, gen.phi)
        r_p, n_p = hs.surface.radius(u[sel], r_ref=r[sel])
        ok = np.isfinite(r_p) & (r_p > 0.5 * r[sel]) & (r_p < 2.0 * r[sel])
        r[sel[ok]] = r_p[ok]
        normals[sel[ok]] = n_p[ok]
    return r, normals
