"""New points inside the missing cells at the observed density (core/generate.py)."""

import math

import numpy as np
import pytest

from o3d_cpun import CompletionConfig
from o3d_cpun.core.detect import detect_missing
from o3d_cpun.core.geometry.grid import make_grid
from o3d_cpun.core.generate import (cell_areas, generate_directions, generate_points,
                                    surface_frame)
from o3d_cpun.core.geometry.spherical import unit_directions

from .conftest import QUICK, capped, fitted_stages


def _radius(value):
    def predict(theta, phi):
        return np.full(np.shape(theta), float(value))
    return predict


@pytest.fixture(scope="module")
def holed_directions():
    """20,000 uniform directions with a 30-degree cap around +x removed, and their
    detection: the hole in a sphere sampled at 20,000 / (4 pi r^2) points per unit area."""
    v = np.random.default_rng(0).normal(size=(20000, 3))
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    th, ph = np.arccos(u[:, 2]), np.arctan2(u[:, 1], u[:, 0])
    keep = u[:, 0] < math.cos(math.radians(30))
    th, ph = th[keep], ph[keep]
    det = detect_missing(th, ph, make_grid(th.shape[0]), 0.35, 2)
    assert len(det.regions) == 1
    return th, ph, det


def test_area_factor_and_normals_of_a_sphere_and_of_a_surface_of_revolution():
    rng = np.random.default_rng(1)
    th, ph = np.arccos(rng.uniform(-0.95, 0.95, 200)), rng.uniform(-np.pi, np.pi, 200)
    r, af, nrm = surface_frame(_radius(2.0), th, ph)
    np.testing.assert_allclose(r, 2.0)
    np.testing.assert_allclose(af, 4.0, rtol=1e-9)              # dA / dOmega = r^2
    np.testing.assert_allclose(nrm, unit_directions(th, ph), atol=1e-9)

    def bulge(theta, phi):                                      # r = 1 + 0.3 cos(theta)
        return 1.0 + 0.3 * np.cos(theta)

    r, af, nrm = surface_frame(bulge, th, ph)
    r_t = -0.3 * np.sin(th)
    np.testing.assert_allclose(af, r * np.sqrt(r ** 2 + r_t ** 2), rtol=1e-5)
    # the normal is perpendicular to the surface's theta tangent, and points outwards
    u = unit_directions(th, ph)
    e_t = np.stack([np.cos(th) * np.cos(ph), np.cos(th) * np.sin(ph), -np.sin(th)], 1)
    tangent = r_t[:, None] * u + r[:, None] * e_t
    np.testing.assert_allclose(np.einsum("ij,ij->i", nrm, tangent), 0.0, atol=1e-5)
    assert np.all(np.einsum("ij,ij->i", nrm, u) > 0)


def test_cell_areas_of_a_sphere_add_up_to_its_surface(holed_directions):
    _, _, det = holed_directions
    g = det.grid
    cells = np.argwhere(np.ones(g.shape, dtype=bool))
    np.testing.assert_allclose(cell_areas(_radius(3.0), det, cells).sum(),
                               4 * math.pi * 9.0, rtol=1e-9)
    assert cell_areas(_radius(3.0), det, cells[:0]).shape == (0,)


def test_generated_counts_follow_density_times_area(holed_directions):
    """On a unit sphere the observed density is n / (4 pi) per unit area; the hole gets
    that density times its cells' area, less the rim's part that is observed already. A
    sphere of radius 2 has a quarter of the density on four times the area: the same
    count."""
    th, ph, det = holed_directions
    rho = 20000 / (4 * math.pi)
    area = det.n_missing_cells * det.grid.cell_solid_angle
    gen = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(0))
    assert gen.density[1] == pytest.approx(rho, rel=0.1)
    assert 0.7 * rho * area < gen.theta.shape[0] <= 1.05 * rho * area
    big = generate_directions(_radius(2.0), det, th, ph, np.random.default_rng(0))
    assert big.density[1] == pytest.approx(gen.density[1] / 4, rel=1e-9)
    assert big.theta.shape[0] == pytest.approx(gen.theta.shape[0], rel=0.05)
    double = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(0),
                                 density_scale=2.0)
    assert double.theta.shape[0] == pytest.approx(2 * gen.theta.shape[0], rel=0.15)
    few = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(0),
                              max_points=10)
    assert few.theta.shape[0] == 10


def test_generated_directions_lie_in_the_missing_cells_away_from_observed_ones(
        holed_directions):
    th, ph, det = holed_directions
    gen = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(1))
    i, j = det.grid.cell_of(gen.theta, gen.phi)
    assert det.missing[i, j].all()
    assert np.all(gen.region == 1)
    # no closer to an observed direction than the observed spacing 1 / (r sqrt(rho))
    spacing = 1.0 / math.sqrt(gen.density[1])
    assert gen.nearest_observed.min() >= 0.99 * spacing
    u = unit_directions(gen.theta, gen.phi)
    assert np.degrees(np.arccos(u[:, 0])).max() < 40      # in the cap, give or take a cell


def test_the_same_rng_draws_the_same_directions(holed_directions):
    th, ph, det = holed_directions
    a = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(5))
    b = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(5))
    np.testing.assert_array_equal(a.theta, b.theta)
    np.testing.assert_array_equal(a.phi, b.phi)


def test_nothing_missing_generates_nothing():
    v = np.random.default_rng(2).normal(size=(5000, 3))
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    th, ph = np.arccos(u[:, 2]), np.arctan2(u[:, 1], u[:, 0])
    det = detect_missing(th, ph, make_grid(5000), 0.35, 2)
    gen = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(0))
    assert det.regions == [] and gen.theta.shape == (0,) and gen.density == {}


@pytest.fixture(scope="module")
def ellipsoid_stages():
    obs, _, _ = capped("ellipsoid", 2000, seed=1, direction=(0.7, -0.5, 0.5), angle_deg=40)
    cfg = CompletionConfig(**{**QUICK, "epochs": 20, "pose": "none"})
    return (*fitted_stages(obs, cfg), cfg)


def test_generated_points_lie_on_the_completed_surface_and_take_its_normals(ellipsoid_stages):
    from o3d_cpun.core.geometry.pose import missing_cell_samples
    from o3d_cpun.core.models.surface import CompletedSurface
    sph, det, model, cfg = ellipsoid_stages
    centre = np.array([0.5, -1.0, 2.0])
    new = generate_points(model, sph, det, cfg, np.random.default_rng(0), centre)
    d = new.directions
    m = d.theta.shape[0]
    assert m > 20 and new.points.shape == new.normals.shape == (m, 3)
    surface = CompletedSurface(model, sph, missing_cell_samples(det))
    np.testing.assert_allclose(new.r, surface(d.theta, d.phi), rtol=1e-9)
    np.testing.assert_allclose(new.points, centre + unit_directions(d.theta, d.phi)
                               * new.r[:, None], rtol=0, atol=1e-12)
    np.testing.assert_allclose(new.normals, surface_frame(surface, d.theta, d.phi)[2],
                               atol=1e-9)
    pred = model.predict_details(d.theta, d.phi)
    np.testing.assert_array_equal(new.r_model, pred.r)
    np.testing.assert_array_equal(new.spread, pred.spread)
    assert new.capped == int(pred.capped.sum()) and new.rim_report["model"] == "spline"


def test_the_surface_frame_of_the_completed_surface_equals_the_five_point_one(
        ellipsoid_stages):
    # the frame takes the residual spline (and the fade's nearest observed point) to
    # first order about each direction; the plain finite differences (step 1e-3) evaluate
    # both at all five points. Where the nearest observed point is the same at all five
    # they agree to 1e-4 (1e-6 at the median); where it changes within the step the
    # fade's angle has a kink that the plain differences straddle
    from o3d_cpun.core.generate import FD_STEP
    from o3d_cpun.core.geometry.pose import missing_cell_samples
    from o3d_cpun.core.models.surface import CompletedSurface
    sph, det, model, cfg = ellipsoid_stages
    surface = CompletedSurface(model, sph, missing_cell_samples(det))
    assert surface.fit is not None
    rng = np.random.default_rng(3)
    th, ph = rng.uniform(0.2, 2.9, 4000), rng.uniform(-np.pi, np.pi, 4000)
    fast = surface_frame(surface, th, ph)
    plain = surface_frame(lambda t, p: surface(t, p), th, ph)
    np.testing.assert_array_equal(fast[0], plain[0])           # the radius itself: exact
    h = FD_STEP
    st = [(th, ph), (th + h, ph), (th - h, ph), (th, ph + h), (th, ph - h)]
    nearest = np.stack([surface.tree.query(unit_directions(t, p))[1] for t, p in st])
    same = (nearest == nearest[0]).all(axis=0)
    assert same.mean() > 0.9
    area = np.abs(fast[1] / plain[1] - 1)
    normal = np.linalg.norm(fast[2] - plain[2], axis=1)
    for d in (area, normal):
        assert np.median(d) < 1e-6 and d[same].max() < 1e-4


def test_without_the_rim_the_points_lie_on_the_models_surface(ellipsoid_stages):
    sph, det, model, cfg = ellipsoid_stages
    new = generate_points(model, sph, det, cfg, np.random.default_rng(0), np.zeros(3),
                          rim=False)
    d = new.directions
    assert d.theta.shape[0] > 20 and new.rim_report is None
    np.testing.assert_array_equal(new.r, new.r_model)
    np.testing.assert_allclose(new.r, model.predict(d.theta, d.phi), rtol=1e-12)


def test_an_expected_count_out_of_proportion_is_scaled_down(holed_directions):
    th, ph, det = holed_directions
    full = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(0))
    assert not full.limited and full.expected > full.theta.shape[0]
    low = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(0),
                              max_expected=full.expected / 4)
    assert low.limited and low.expected == pytest.approx(full.expected)
    assert low.theta.shape[0] < 0.4 * full.theta.shape[0]


def test_the_proportional_limit_is_ten_spheres_worth():
    from o3d_cpun.core.detect import missing_share
    from o3d_cpun.core.generate import PROPORTION_LIMIT, proportional_limit
    v = np.random.default_rng(0).normal(size=(20000, 3))
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    u = u[u[:, 0] < 0]                                     # half the sphere missing
    det = detect_missing(np.arccos(u[:, 2]), np.arctan2(u[:, 1], u[:, 0]),
                         make_grid(u.shape[0]), 0.35, 2)
    share = missing_share(det)
    cfg = CompletionConfig(density_scale=2.0)
    assert proportional_limit(u.shape[0], det, cfg) == pytest.approx(
        PROPORTION_LIMIT * u.shape[0] * share / (1 - share) * 2.0)
    assert proportional_limit(10, det, cfg) == PROPORTION_LIMIT * 1000 * 2.0


def test_ring_densities_equal_those_of_the_whole_observed_grid(ellipsoid_stages):
    """Only the ring around each hole has its cell areas computed; the densities are
    those of a map over every occupied cell (the slow, obviously-correct reference), to
    float32 rounding (the network's last bit depends on the batch a direction rides in,
    and the finite differences of the areas magnify it)."""
    from o3d_cpun.core.geometry.grid import grow_cells
    sph, det, model, _ = ellipsoid_stages
    occupied = (~det.missing) & (det.counts > 0)
    full = np.full(det.grid.shape, np.nan)
    full[occupied] = det.counts[occupied] / cell_areas(model.predict, det,
                                                       np.argwhere(occupied))
    gen = generate_directions(model.predict, det, sph.theta, sph.phi,
                              np.random.default_rng(0))
    assert det.regions
    for reg in det.regions:
        near = full[grow_cells(reg.mask(det.grid), 2) & occupied]
        assert gen.density[reg.label] == pytest.approx(
            float(np.median(near[np.isfinite(near)])), rel=1e-4)


def test_a_hole_without_an_observed_ring_takes_the_whole_surfaces_density(holed_directions):
    """With no occupied cell within the ring (ring=0: the hole's own cells, all missing),
    the density is the median over every occupied cell."""
    th, ph, det = holed_directions
    occupied = (~det.missing) & (det.counts > 0)
    gen = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(0), ring=0)
    areas = cell_areas(_radius(1.0), det, np.argwhere(occupied))
    assert gen.density[1] == float(np.median(det.counts[occupied] / areas))


def test_the_surface_frame_in_chunks_equals_it_in_one_piece(monkeypatch):
    from o3d_cpun.core import generate
    rng = np.random.default_rng(2)
    th, ph = np.arccos(rng.uniform(-1, 1, 100)), rng.uniform(-np.pi, np.pi, 100)

    def predict(t, p):
        return 1.0 + 0.3 * np.cos(t) ** 2 + 0.1 * np.sin(2 * p)
    whole = generate.surface_frame(predict, th, ph)
    monkeypatch.setattr(generate, "FRAME_CHUNK", 7)
    chunked = generate.surface_frame(predict, th, ph)
    for a, b in zip(whole, chunked):
        assert np.array_equal(a, b)


def test_a_region_whose_cells_the_observed_points_cover_gets_no_points(holed_directions):
    import dataclasses
    from o3d_cpun.core.geometry.grid import Detection
    th, ph, det = holed_directions
    g = det.grid
    hole = det.regions[0]
    # a "region" of six fully observed cells on the far side: a density dip the grid
    # flags but no hole, as a scan's grazing or concave spots give
    i0, j0 = g.n_theta // 2, 2                 # about -x, the hole about +x
    cells = np.array([[i0 + a, (j0 + b) % g.n_phi] for a in (0, 1) for b in (0, 1, 2)])
    dip = dataclasses.replace(hole, label=2, cells=cells,
                              solid_angle=cells.shape[0] * g.cell_solid_angle)
    missing = det.missing.copy()
    missing[cells[:, 0], cells[:, 1]] = True
    both = Detection(grid=g, counts=det.counts, reference=det.reference, missing=missing,
                     regions=[hole, dip], iterations=det.iterations)
    gen = generate_directions(_radius(1.0), both, th, ph, np.random.default_rng(1))
    assert gen.below_scale == (2,)
    assert np.all(gen.region == 1) and gen.theta.shape[0] > 100
    alone = generate_directions(_radius(1.0), det, th, ph, np.random.default_rng(1))
    assert alone.below_scale == ()
