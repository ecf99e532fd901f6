"""Local centres: holes that the global centre cannot complete, completed about a centre
of their own.

The global pass sees a hole only as empty directions from its centre. Where other parts
of the object lie along those directions (an ear's cut tip behind the head, seen from
the body's centre), the hole casts no shadow on the grid and is never completed. Holes
are therefore also found without any centre, as *rims*: observed points whose neighbours
in their tangent plane leave a wide angular gap (the edge of the surface). A rim that the
global pass did not close gets a local centre inside the surface just behind it, the
observed points this centre sees without a second surface along the same direction, and
the ordinary stages (detect, fit, generate, confidence) on them, restricted to the holes
that the rim touches. The hole there is the cells that the rim's directions enclose
(:func:`rim_detection`), not the patch's own edge. A rim the global centre sees
(:func:`.rims.rim_occluded_share`), or that the global pass closed
(:func:`.rims.rim_closed_share`),
stays with the global completion.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .geometry.rims import (CENTRE_DEPTH, RIM_CLOSED_SHARE, RIM_OCCLUDED_SHARE, facing,
                            find_rims, local_patch, rim_closed_share, rim_occluded_share)

__all__ = ["complete_rims", "rim_detection"]


def _check_in_hole(ps) -> None:
    """Strict mode: a local pass's new points (still in its own frame) lie in its hole
    (or the one-cell border a float round trip can cross)."""
    from ..errors import CompletionError
    from .detect import grow_cells
    from .geometry.spherical import to_spherical

    if not ps.new_q.shape[0]:
        return
    s = to_spherical(ps.new_q, centre=np.zeros(3))
    i, j = ps.det.grid.cell_of(s.theta, s.phi)
    if s.at_centre.size or not grow_cells(ps.det.missing, 1)[i, j].all():
        raise CompletionError("strict check failed: a local centre's completed points lie "
                              "outside the hole its rim encloses")


def complete_rims(q: np.ndarray, centre: np.ndarray, new_global: np.ndarray, cfg,
                  about: Callable, progress=None, selected: np.ndarray | None = None
                  ) -> tuple[list[dict], list]:
    """Complete about a local centre every rim of ``q`` (n, 3) (the working frame) that
    is hidden from the global ``centre`` (:func:`rim_occluded_share`) and that the global
    pass's points ``new_global`` (m, 3) did not close.

    ``about(points, centre, cfg, progress, check_star, region=...)`` is one completion
    about one centre (:func:`o3d_cpun.core.complete._complete_about`). Returns one entry
    per rim (``centre``: "global" or "local", ``why``, counts; centres in the working
    frame) and the local passes, their new points turned back into the working frame.
    ``selected`` (n,) bool: only the rims with a selected point are completed (``region=``).
    """
    from .validate import Region

    rims, spacing = find_rims(q)
    entries, passes = [], []
    for k, rim in enumerate(rims):
        hidden = rim_occluded_share(q, rim, centre)
        closed = rim_closed_share(q, rim, new_global, spacing)
        entry = {"rim": k, "rim_points": int(rim.index.size),
                 "rim_centroid": rim.centroid.tolist(), "rim_radius": rim.radius,
                 "hidden_share": hidden, "closed_by_global": closed, "centre": "global",
                 "points_added": 0}
        if selected is not None and not selected[rim.index].any():
            entry["why"] = "the given region selects no point of this rim"
            entries.append(entry)
            continue
        if hidden < RIM_OCCLUDED_SHARE:
            entry["why"] = (f"the hole is in view of the global centre ({100 * hidden:.0f} % "
                            "of the points along its directions lie at another depth, "
                            f"under {100 * RIM_OCCLUDED_SHARE:.0f} %)")
            entries.append(entry)
            continue
        if closed >= RIM_CLOSED_SHARE:
            entry["why"] = (f"the global pass closed {100 * closed:.0f} % of the rim "
                            f"(at least {100 * RIM_CLOSED_SHARE:.0f} % needed)")
            entries.append(entry)
            continue
        c, rows = local_patch(q, rim)
        entry["local_centre"] = c.tolist()
        entry["patch_points"] = int(rows.size)
        if rows.size < cfg.min_points:
            entry["why"] = (f"the global pass closed {100 * closed:.0f} % of the rim; the "
                            f"local centre sees only {rows.size} point(s), fewer than "
                            f"min_points={cfg.min_points}: left open")
            entries.append(entry)
            continue
        rot = facing(rim.normal)
        local = (q[rows] - c) @ rot.T
        on_rim = np.isin(rows, rim.index)
        ps = about(local, np.zeros(3), cfg, progress, False,
                   region=Region(on_rim, None, "rim"),
                   detect=lambda sph: rim_detection(sph, on_rim, cfg))
        if cfg.strict:
            _check_in_hole(ps)
        ps.new_q = ps.new_q @ rot + c
        if ps.new_n.shape[0]:
            ps.new_n = ps.new_n @ rot
        entry.update(centre="local", points_added=int(ps.new_q.shape[0]),
                     regions=len(ps.det.regions), non_star_share=ps.star,
                     why=(f"{100 * hidden:.0f} % of the points along the hole's directions "
                          "from the global centre lie at another depth (the hole is hidden "
                          f"there) and the global pass closed {100 * closed:.0f} % of its "
                          f"rim: completed about a centre {CENTRE_DEPTH:g} rim radius behind "
                          f"it, from the {rows.size} observed points it sees"))
        entries.append(entry)
        passes.append(ps)
    return entries, passes


#: The local grid: rows of the equal-area grid about a local centre (the rim, about 45
#: degrees off its axis, spans some twenty cells across).
LOCAL_GRID_THETA = 18


def rim_detection(sph, on_rim: np.ndarray, cfg):
    """The hole about a local centre: the cells the rim's directions enclose, where the
    density rule finds them missing. ``sph``: the patch about the centre (the rim's side
    facing +x, so that its loop crosses neither pole nor seam); ``on_rim`` (k,) bool over
    the patch's rows. Returns a Detection of at most one region."""
    from .detect import Detection, MissingRegion, detect_missing, make_grid

    from scipy.spatial import Delaunay, QhullError

    grid = make_grid(len(sph), LOCAL_GRID_THETA)
    sel = on_rim[sph.index]
    # the rim's angular hull (near the equator and off the seam (theta, phi) is nearly a
    # plane): a loop with gaps, where the rim is hidden or sparse, still encloses its hole
    tc = np.arccos(0.5 * (grid.cos_edges[:-1] + grid.cos_edges[1:]))
    pc = 0.5 * (grid.phi_edges[:-1] + grid.phi_edges[1:])
    cells = np.stack(np.meshgrid(tc, pc, indexing="ij"), axis=-1).reshape(-1, 2)
    try:
        hull = Delaunay(np.stack([sph.theta[sel], sph.phi[sel]], axis=1))
        inside = (hull.find_simplex(cells) >= 0).reshape(grid.shape)
    except (QhullError, ValueError):
        inside = np.zeros(grid.shape, dtype=bool)
    det = detect_missing(sph.theta, sph.phi, grid, cfg.density_threshold / 100.0,
                         cfg.min_region_cells)
    missing = det.missing & inside
    if missing.sum() < cfg.min_region_cells:
        return Detection(grid=grid, counts=det.counts, reference=det.reference,
                         missing=np.zeros(grid.shape, dtype=bool), regions=[],
                         iterations=det.iterations)
    cells = np.argwhere(missing)
    t_lo, _ = grid.theta_bounds(cells[:, 0].min())
    _, t_hi = grid.theta_bounds(cells[:, 0].max())
    p_lo = float(grid.phi_edges[cells[:, 1].min()])
    p_hi = float(grid.phi_edges[cells[:, 1].max() + 1])
    tc = np.arccos(0.5 * (grid.cos_edges[cells[:, 0]] + grid.cos_edges[cells[:, 0] + 1]))
    pc = 0.5 * (grid.phi_edges[cells[:, 1]] + grid.phi_edges[cells[:, 1] + 1])
    d = np.stack([np.sin(tc) * np.cos(pc), np.sin(tc) * np.sin(pc), np.cos(tc)], 1).sum(0)
    region = MissingRegion(label=1, cells=cells.astype(np.int64),
                           solid_angle=cells.shape[0] * grid.cell_solid_angle,
                           theta_range=(float(t_lo), float(t_hi)), phi_range=(p_lo, p_hi),
                           direction=d / np.linalg.norm(d))
    return Detection(grid=grid, counts=det.counts, reference=det.reference, missing=missing,
                     regions=[region], iterations=det.iterations)
