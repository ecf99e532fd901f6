import numpy as np
import pytest

from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.detect import detect_missing
from o3d_cpun.core.geometry.grid import make_grid
from o3d_cpun.core.geometry.spherical import to_spherical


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


def test_cell_of_inverts_the_grid_edges():
    g = make_grid(0, n_theta=8)
    i, j = np.meshgrid(np.arange(g.n_theta), np.arange(g.n_phi), indexing="ij")
    th, ph = g.sample_cells(i.ravel(), j.ravel(), np.array([0.5]))     # the cells' middles
    ci, cj = g.cell_of(th, ph)
    np.testing.assert_array_equal(ci, i.ravel())
    np.testing.assert_array_equal(cj, j.ravel())
    assert g.n_phi == round(np.pi * 8) and g.shape == (8, 25)
    lo, hi = g.theta_bounds(np.array([0, 7]))
    np.testing.assert_allclose([lo[0], hi[1]], [0.0, np.pi])
    ci, cj = g.cell_of(np.array([0.0, np.pi]), np.array([-np.pi, np.pi]))
    assert ci.tolist() == [0, 7] and cj.tolist() == [0, 24]      # the edges stay inside


def test_a_region_reports_its_size_direction_and_ranges():
    p, _ = shapes.sphere(20000, seed=6)
    cut = shapes.cut_cap(p, [0, 1, 0], np.radians(30))
    th, ph = _dirs(p[~cut])
    det = detect_missing(th, ph, make_grid(len(th)), 0.35, 2)
    (reg,) = det.regions
    assert reg.label == 1 and reg.n_cells == det.n_missing_cells
    assert np.degrees(np.arccos(reg.direction @ [0, 1, 0])) < 5
    lo, hi = reg.phi_range
    assert lo < np.pi / 2 < hi and reg.theta_range[0] < np.pi / 2 < reg.theta_range[1]
    d = reg.to_dict()
    assert d["cells"] == reg.n_cells and d["solid_angle_fraction"] == pytest.approx(
        reg.solid_angle / (4 * np.pi), abs=1e-6)


def test_detect_holes_takes_the_grid_and_threshold_from_the_config():
    from o3d_cpun import CompletionConfig
    from o3d_cpun.core.detect import detect_holes, missing_share
    p, _ = shapes.sphere(20000, seed=7)
    cut = shapes.cut_cap(p, [1, 0, 0], np.radians(40))
    s = to_spherical(p[~cut], centre=np.zeros(3))
    cfg = CompletionConfig(grid_theta=20)
    det = detect_holes(s, cfg)
    assert det.grid.shape == (20, 63)
    same = detect_missing(s.theta, s.phi, make_grid(len(s), 20), 0.35, 2)
    np.testing.assert_array_equal(det.missing, same.missing)
    cap = (1 - np.cos(np.radians(40))) / 2                  # the cap's share of the sphere
    assert missing_share(det) == pytest.approx(cap, rel=0.25)
    assert detect_holes(s, cfg.replace(density_threshold=1.0)).n_missing_cells < \
        det.n_missing_cells


def test_restrict_regions_keeps_the_holes_the_selection_touches():
    from o3d_cpun.core.detect import restrict_regions
    p, _ = shapes.sphere(20000, seed=8)
    cut = (shapes.cut_cap(p, [1, 0, 0], np.radians(25))
           | shapes.cut_cap(p, [-1, 0, 0], np.radians(25)))
    obs = p[~cut]
    th, ph = _dirs(obs)
    det = detect_missing(th, ph, make_grid(len(th)), 0.35, 2)
    assert len(det.regions) == 2
    near_plus_x = obs[:, 0] > np.cos(np.radians(30))        # the rim of the +x hole
    out, kept = restrict_regions(det, th, ph, near_plus_x)
    assert len(kept) == 1 and [r.label for r in out.regions] == kept
    assert np.degrees(np.arccos(out.regions[0].direction @ [1, 0, 0])) < 5
    assert out.n_missing_cells == out.regions[0].n_cells < det.n_missing_cells
    none, kept = restrict_regions(det, th, ph, np.abs(obs[:, 2]) > 0.95)   # at the poles
    assert kept == [] and none.regions == [] and not none.missing.any()
    # a direction inside a hole (a box's corner, say) keeps it without any selected point
    inside, kept = restrict_regions(det, th, ph, np.zeros(len(th), bool),
                                    np.array([[np.pi / 2, np.pi]]))
    assert len(kept) == 1 and inside.regions[0].direction[0] < -0.9
