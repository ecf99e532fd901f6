"""The hole-surface stage: which surface fills each hole, chosen by how well it predicts
the hole's own rim.

Between fit and generation. For each missing region the observed points nearest it (the
*band*, one to three grid cells wide, wider for a larger hole) are held out; the points
beyond the band (the *ring*) support the local candidates (:mod:`.models.patches`: the
faces around the hole extended across it, a quadric height field), and the radial model
is fitted once more without any hole's band. Each candidate predicts the band, the same
extrapolation towards the hole that the hole asks for (the radial candidate as
generation completes it: the network plus the rim correction, both without the bands,
the holes grown by them), and its error is the median distance of the band's points to
it (along the ray, times the incidence). A local candidate replaces the radial surface
only where its error is below ``MARGIN`` times the radial one's; the one chosen is
refitted on band and ring together. Generation then puts the hole's points where the
rays meet that surface (:func:`.generate.generate_points`).
The chosen surface's band error, at the band's distance from the points it was fitted
on, is what the confidence stage grows into the hole (:mod:`.confidence`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..config import CompletionConfig
from ..errors import CompletionError
from .generate import surface_frame
from .geometry.grid import Detection, grow_cells
from .geometry.pose import missing_cell_samples
from .geometry.spherical import unit_directions
from .models.patches import fit_planes, fit_quadric
from .models.regressor import RadialRegressor
from .models.surface import CompletedSurface

__all__ = ["HoleSurface", "choose_surfaces", "MARGIN", "RADIAL"]

RADIAL = "radial"
#: A local candidate must predict the band within this share of the radial model's error.
MARGIN = 0.7
#: Fewest band / ring points a hole needs for a local candidate to be tried.
MIN_BAND = 20
MIN_RING = 40
#: Ring points used per hole (a seeded subsample beyond this).
MAX_RING = 3000
#: Band points a candidate is scored on (a seeded subsample beyond this: a median).
MAX_BAND = 1500
#: Restarts and steps of the radial model fitted without the bands (a validation copy,
#: as the fast preset trains).
VALIDATION_RESTARTS = 2
VALIDATION_EPOCHS = 30
#: ... and its residual spline's points (the solve grows as their cube).
VALIDATION_SPLINE_POINTS = 1000


@dataclass(frozen=True)
class HoleSurface:
    """The surface chosen for one hole and what the choice was made on.

    ``errors``: candidate -> median band error in the unit frame (None: not fitted);
    ``band_distance``: the median distance of the scored band points to the nearest point
    the candidates were fitted on (unit frame; None where the band was not scored), the
    extrapolation the band errors were measured at; ``surface``: the refitted local
    surface (None for the radial one)."""

    label: int
    choice: str
    band_points: int
    ring_points: int
    errors: dict = field(default_factory=dict)
    band_distance: float | None = None
    surface: Any = None

    @property
    def error(self) -> float | None:
        """The chosen surface's band error (unit frame), None where it was not measured."""
        v = self.errors.get(self.choice)
        return None if v is None or not np.isfinite(v) else float(v)

    def to_dict(self, scale: float) -> dict:
        return {"region": self.label, "surface": self.choice,
                "band_points": self.band_points, "ring_points": self.ring_points,
                "band_error": {k: None if v is None else float(v) * scale
                               for k, v in self.errors.items()},
                "band_distance": (None if self.band_distance is None
                                  else float(self.band_distance) * scale)}


def _levels(mask: np.ndarray, depth: int) -> np.ndarray:
    """(n_theta, n_phi) int: chessboard cell steps from ``mask`` (0 inside), up to
    ``depth``; ``depth + 1`` beyond."""
    out = np.full(mask.shape, depth + 1, dtype=np.int64)
    out[mask] = 0
    grown = mask
    for s in range(1, depth + 1):
        nxt = grow_cells(grown, 1)
        out[nxt & ~grown] = s
        grown = nxt
    return out


def band_width(n_cells: int) -> int:
    """Cells of rim band held out for a hole of ``n_cells`` cells: half its radius in
    cells, 1 to 3."""
    return int(np.clip(round(0.5 * np.sqrt(n_cells / np.pi)), 1, 3))


def _band_error(r_pred: np.ndarray, nrm: np.ndarray, u: np.ndarray, r_obs: np.ndarray
                ) -> float:
    """Median distance of the observed band points to a surface, from the radii along
    their rays and the surface's normals there; a ray that misses counts as its whole
    radius."""
    inc = np.abs(np.einsum("ij,ij->i", np.nan_to_num(nrm), u))
    err = np.abs(r_pred - r_obs) * inc
    err = np.where(np.isfinite(err), err, r_obs)
    return float(np.median(err))


def _spacing(p: np.ndarray) -> float:
    d, _ = cKDTree(p).query(p, k=2)
    return float(np.median(d[:, 1]))


def choose_surfaces(model: RadialRegressor, sph, det: Detection, cfg: CompletionConfig,
                    rng: np.random.Generator, local: bool = True) -> list[HoleSurface]:
    """One :class:`HoleSurface` per region of ``det`` (same order): the radial model's
    surface, or a local candidate that predicts the hole's rim band clearly better.
    ``local=False``: only the radial surface's band error is measured (the confidence
    stage's calibration where the holes keep the radial surface)."""
    g = det.grid
    ci, cj = g.cell_of(sph.theta, sph.phi)
    u_obs = unit_directions(sph.theta, sph.phi)
    p_obs = u_obs * sph.r[:, None]
    plans, held = [], np.zeros(len(sph), dtype=bool)
    held_cells = det.missing.copy()
    for reg in det.regions:
        w = band_width(reg.n_cells)
        levels = _levels(reg.mask(g), 2 * w + 2)
        lv = levels[ci, cj]
        band = (lv >= 1) & (lv <= w)
        ring = (lv > w) & (lv <= 2 * w + 2)
        tried = band.sum() >= MIN_BAND and ring.sum() >= MIN_RING
        plans.append((reg, band, ring, tried))
        if tried:
            held |= band
            held_cells |= levels <= w
    out = [HoleSurface(reg.label, RADIAL, int(b.sum()), int(r.sum()))
           for reg, b, r, _ in plans]
    if not held.any():
        return out
    # the radial model once more, without any hole's band: its extrapolation into them
    # the separable solver for the CPUN whatever the completion's (Adam's 30 steps would
    # be no fit at all): the copy measures how the radial surface extrapolates
    solver = {"solver": "varpro", "engine": "fast"} if model.config.network == "cpun" else {}
    vcfg = cfg.replace(network=model.config.network, **solver,
                       restarts=min(cfg.restarts, VALIDATION_RESTARTS),
                       epochs=min(cfg.epochs, VALIDATION_EPOCHS),
                       spline_points=min(cfg.spline_points, VALIDATION_SPLINE_POINTS))
    keep = ~held
    # the holes as the copy sees them: each grown by its band, so that its rim correction
    # is fitted on the ring beyond the band, as the completion's is on the rim beyond
    # the hole
    wider = missing_cell_samples(dataclasses.replace(det, missing=held_cells))
    support = wider if vcfg.network == "spline" else None
    rest = dataclasses.replace(sph, theta=sph.theta[keep], phi=sph.phi[keep],
                               r=sph.r[keep], index=sph.index[keep])
    try:
        model_v = RadialRegressor(vcfg).fit(rest.theta, rest.phi, rest.r, support=support)
    except (CompletionError, ValueError, np.linalg.LinAlgError):
        # too few points beyond the bands, or a fit that fails there: nothing to score
        # the candidates against, every hole keeps the radial surface
        return out
    # the completed radial surface as generation builds it (network plus rim correction),
    # from the points beyond the bands
    check = CompletedSurface(model_v, rest, wider)
    fitted = cKDTree(p_obs[keep])
    for k, (reg, band, ring, tried) in enumerate(plans):
        if not tried:
            continue
        scored = np.flatnonzero(band)
        if scored.size > MAX_BAND:
            scored = np.sort(rng.choice(scored, MAX_BAND, replace=False))
        ub, rb = u_obs[scored], sph.r[scored]
        r_rad = check(sph.theta[scored], sph.phi[scored])
        _, _, n_rad = surface_frame(check, sph.theta[scored], sph.phi[scored])
        errors: dict = {RADIAL: _band_error(r_rad, n_rad, ub, rb)}
        reach = float(np.median(fitted.query(p_obs[scored])[0]))
        if not local:
            out[k] = dataclasses.replace(out[k], errors=errors, band_distance=reach)
            continue
        ring_idx = np.flatnonzero(ring)
        if ring_idx.size > MAX_RING:
            ring_idx = np.sort(rng.choice(ring_idx, MAX_RING, replace=False))
        pr = p_obs[ring_idx]
        tol = 0.5 * _spacing(pr)
        fits = {"plane": lambda p: fit_planes(p, tol, rng), "quadric": fit_quadric}
        for kind, fit in fits.items():
            surf = fit(pr)
            if surf is None:
                errors[kind] = None
                continue
            r_p, n_p = surf.radius(ub, r_ref=r_rad)
            errors[kind] = _band_error(r_p, n_p, ub, rb)
        out[k] = dataclasses.replace(out[k], errors=errors, band_distance=reach)
        scores = {k_: v for k_, v in errors.items() if k_ != RADIAL and v is not None}
        best = min(scores, key=scores.get) if scores else None
        if best is None or not scores[best] < MARGIN * errors[RADIAL]:
            continue
        both = np.flatnonzero(band | ring)
        if both.size > MAX_RING:
            both = np.sort(rng.choice(both, MAX_RING, replace=False))
        surf = fits[best](p_obs[both])
        if surf is not None:
            out[k] = dataclasses.replace(out[k], choice=best, surface=surf)
    return out
