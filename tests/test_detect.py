import numpy as np

from o3d_cpun.core import shapes
from o3d_cpun.core.detect import detect_missing, make_grid
from o3d_cpun.core.spherical import to_spherical


def _dirs(points):
    s = to_spherical(points, centre=np.zeros(3))
    return s.theta, s.phi


def test_equal_area_cells_all_have_the_same_solid_angle():
    g = make_grid(30000, 0, 30.0)
    band = 2 * np.pi * -np.diff(g.cos_edges) / g.n_phi     # solid angle per cell per band
    assert np.allclose(band, g.cell_solid_angle)
    assert abs(g.n_theta * g.n_phi - 1000) < 150            # ~30 points per cell


def test_complete_sphere_has_no_missing_cells_poles_included():
    p, _ = shapes.sphere(20000, seed=0)
    th, ph = _dirs(p)
    det = detect_missing(th, ph, make_grid(len(th)), 0.35, 2)
    assert det.regions == [] and det.n_missing_cells == 0


def test_large_hole_is_found_whole_not_only_its_rim():
    p, _ = shapes.sphere(20000, seed=1)
    cut = shapes.cut_cap(p, [1, 0, 0.2], np.radians(50))
    th, ph = _dirs(p[~cut])
    det = detect_missing(th, ph, make_grid(len(th)), 0.35, 2)
    tr, pr = _dirs(p[cut])
    i, j = det.grid.cell_of(tr, pr)
    assert det.missing[i, j].mean() > 0.9       # the middle of the hole is found too
    assert len(det.regions) == 1
    assert det.regions[0].solid_angle > 0.8 * 2 * np.pi * (1 - np.cos(np.radians(50)))


def test_hole_across_the_phi_seam_is_one_region():
    p, _ = shapes.sphere(20000, seed=2)
    cut = shapes.cut_cap(p, [-1, 0, 0], np.radians(30))       # centred on phi = pi
    th, ph = _dirs(p[~cut])
    det = detect_missing(th, ph, make_grid(len(th)), 0.35, 2)
    assert len(det.regions) == 1
    lo, hi = det.regions[0].phi_range
    assert lo > hi          # the arc crosses the seam


def test_hole_at_a_pole_is_one_region():
    p, _ = shapes.sphere(20000, seed=4)
    cut = shapes.cut_cap(p, [0, 0, 1], np.radians(25))
    th, ph = _dirs(p[~cut])
    det = detect_missing(th, ph, make_grid(len(th)), 0.35, 2)
    assert len(det.regions) == 1
    assert det.regions[0].theta_range[0] == 0.0


def test_small_noise_regions_are_dropped():
    p, _ = shapes.sphere(20000, seed=5)
    th, ph = _dirs(p)
    grid = make_grid(len(th))
    i, j = grid.cell_of(th, ph)
    # empty a single cell: below min_region_cells=2 it is noise, with 1 it is reported
    keep = ~((i == 10) & (j == 20))
    assert detect_missing(th[keep], ph[keep], grid, 0.35, 2).regions == []
    assert len(detect_missing(th[keep], ph[keep], grid, 0.35, 1).regions) == 1
