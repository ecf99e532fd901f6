"""The rim of a hole (core/models/surface.py): the observed neighbours of a completed direction and the
correction that carries the model's misfit there into the hole."""

import math

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, RadialRegressor
from o3d_cpun.core.models import spline
from o3d_cpun.core.models.surface import (NEIGHBOURS, RIM_FADE_DEG, CompletedSurface,
                                          corrected_radius, rim_correction, rim_neighbours,
                                          spline_residuals)
from o3d_cpun.core.geometry.spherical import SphericalSamples, to_spherical, unit_directions
from o3d_cpun.core.models.spline import MIN_SUPPORT, support_mask


class _SphereModel:
    """Predicts a sphere of radius 2 everywhere; its r_scale_ is 2, so a residual spline
    that lost the units would be off by 2x."""

    config = CompletionConfig()
    r_scale_ = 2.0
    r_max_ = 2.5

    def predict(self, theta, phi):
        return np.full_like(theta, 2.0)

    def predict_with_spread(self, theta, phi):
        return self.predict(theta, phi), np.zeros_like(theta)


def _cap_case(resid, n=4000):
    """Observed directions with a 37-degree cap around +z missing, at radius 2 + resid(u);
    the cap's sample directions (as the missing cells' would be); probe directions from
    the pole to the rim at two azimuths."""
    d = np.random.default_rng(0).normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    obs = d[d[:, 2] <= 0.8]
    sph = to_spherical(obs * (2.0 + resid(obs))[:, None], centre=np.zeros(3))
    tg, pg = np.meshgrid(np.radians(np.arange(0.0, 37.0, 4.0)),
                         np.radians(np.arange(-180.0, 180.0, 20.0)))
    targets = unit_directions(tg.ravel(), pg.ravel())
    theta = np.radians(np.array([0.0, 10.0, 20.0, 30.0, 20.0]))
    phi = np.radians(np.array([0.0, 0.0, 0.0, 0.0, 90.0]))
    return sph, targets, theta, phi


def test_the_spline_correction_carries_a_known_radial_offset_into_the_hole():
    """The model misses every observed point by +0.1: the completed surface is the model
    plus that offset, faded by exp(-angle / RIM_FADE_DEG) from the nearest observed
    direction."""
    sph, targets, theta, phi = _cap_case(lambda u: np.full(u.shape[0], 0.1))
    surface = CompletedSurface(_SphereModel(), sph, targets)
    assert surface.used == "spline" and surface.failed is None
    near = np.array([np.min(np.arccos(np.clip(unit_directions(sph.theta, sph.phi)
                                              @ u, -1, 1)))
                     for u in unit_directions(theta, phi)])
    fade = np.exp(-near / math.radians(RIM_FADE_DEG))
    np.testing.assert_allclose(surface.correction(theta, phi), 0.1 * fade, atol=1e-3)
    np.testing.assert_allclose(surface(theta, phi), 2.0 + 0.1 * fade, atol=1e-3)
    # the same numbers as spline_residuals, faded over RIM_FADE_DEG
    np.testing.assert_allclose(surface.correction(theta, phi),
                               spline_residuals(_SphereModel(), sph, targets, theta, phi, near,
                                                math.radians(RIM_FADE_DEG)), rtol=1e-9)
    assert fade[0] < fade[3] < 1.0                 # the pole is farthest from the rim


def test_spline_residuals_continue_a_trend_across_the_hole():
    """The residual r - 2 is 0.4 z + 0.2 x^2 (curved, and larger in the cap than anywhere
    on its rim): the spline through the band around the missing cap follows it into the
    middle, where the nearest residuals only give the rim's values; faded like those."""
    def resid(u):
        return 0.4 * u[:, 2] + 0.2 * u[:, 0] ** 2

    sph, targets, theta, phi = _cap_case(resid, n=6000)
    band = support_mask(unit_directions(sph.theta, sph.phi), targets, 8.0).sum()
    assert MIN_SUPPORT <= band < len(sph) // 10               # the band, not every point
    truth = resid(unit_directions(theta, phi))
    model = _SphereModel()
    got = spline_residuals(model, sph, targets, theta, phi, np.zeros(5), decay=1.0)
    r, a = rim_neighbours(model, sph, theta, phi)
    mean = rim_correction(r, a, decay=1e9)
    assert np.abs(got - truth).max() < 0.015
    assert abs(got[0] - truth[0]) < 0.25 * abs(mean[0] - truth[0])   # the pole
    faded = spline_residuals(model, sph, targets, theta, phi, np.full(5, 0.5), decay=0.5)
    np.testing.assert_allclose(faded, got * np.exp(-1.0), rtol=1e-9)
    assert spline_residuals(model, sph, targets, theta[:0], phi[:0], np.zeros(0),
                            1.0).shape == (0,)


def test_nearest_residual_mean_is_inverse_angle_weighted_and_faded():
    resid = np.array([[0.1, 0.3], [0.2, 0.2], [-0.4, 0.0]])
    angle = np.array([[0.1, 0.3], [0.0, 0.5], [0.2, 0.2]])
    c = rim_correction(resid, angle, decay=0.5)
    w = 1 / np.array([0.1, 0.3])
    np.testing.assert_allclose(c[0], (0.1 * w[0] + 0.3 * w[1]) / w.sum() * np.exp(-0.2))
    np.testing.assert_allclose(c[1], 0.2, rtol=1e-6)    # on the rim: the residual itself
    np.testing.assert_allclose(c[2], -0.2 * np.exp(-0.4))
    assert rim_correction(np.zeros((4, 0)), np.zeros((4, 0)), 0.5).shape == (4,)


def test_a_residual_spline_that_cannot_be_fitted_falls_back_to_the_nearest(monkeypatch):
    def fail(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    sph, targets, theta, phi = _cap_case(lambda u: 0.3 * u[:, 2])
    monkeypatch.setattr(spline, "fit_spline", fail)
    model = _SphereModel()
    surface = CompletedSurface(model, sph, targets)
    assert surface.used == "nearest" and "Singular matrix" in surface.failed
    want = rim_correction(*rim_neighbours(model, sph, theta, phi), surface.decay)
    np.testing.assert_allclose(surface.correction(theta, phi), want, rtol=1e-12)
    assert np.all(surface.correction(theta, phi) > 0)    # the rim's residuals are > 0


def test_corrected_radius_keeps_the_model_cap_and_half_the_model():
    r = corrected_radius(np.array([1.0, 1.0, 1.0, 3.0]), np.array([5.0, -0.9, 0.2, 1.0]),
                         np.array([0.0, 0.0, 0.0, np.inf]), r_cap=4.0)
    np.testing.assert_allclose(r, [4.0, 0.5, 1.2, 3.0])


def test_rim_neighbours_are_the_nearest_observed_directions_and_their_residuals():
    sph, _, theta, phi = _cap_case(lambda u: 0.1 * u[:, 0])
    resid, angle = rim_neighbours(_SphereModel(), sph, theta, phi)
    assert resid.shape == angle.shape == (5, NEIGHBOURS)
    assert (np.diff(angle, axis=1) >= 0).all()
    u = unit_directions(sph.theta, sph.phi)
    for k, v in enumerate(unit_directions(theta, phi)):
        ang = np.arccos(np.clip(u @ v, -1, 1))
        j = np.argsort(ang)[:NEIGHBOURS]
        np.testing.assert_allclose(angle[k], ang[j], atol=1e-7)
        np.testing.assert_allclose(resid[k], sph.r[j] - 2.0, atol=1e-12)
    empty = rim_neighbours(_SphereModel(), sph, theta[:0], phi[:0])
    assert empty[0].shape == (0, 0)


def test_rim_residuals_of_a_spline_are_those_of_its_neighbours_only():
    v = np.random.default_rng(7).normal(size=(2000, 3))
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    th, ph = np.arccos(u[:, 2]), np.arctan2(u[:, 1], u[:, 0])
    r = 1.0 + 0.2 * u[:, 0] ** 2
    hole = u[:, 2] > np.cos(np.radians(25))
    m = RadialRegressor(network="spline").fit(th[~hole], ph[~hole], r[~hole],
                                              support=u[hole])
    seen = np.flatnonzero(~hole)
    sph = SphericalSamples(th[seen], ph[seen], r[seen], seen, np.zeros(0, dtype=np.int64),
                           np.zeros(3))
    resid, angle = rim_neighbours(m, sph, th[hole], ph[hole])
    full = sph.r - m.predict(sph.theta, sph.phi)       # every observed point
    from scipy.spatial import cKDTree
    _, j = cKDTree(u[seen]).query(u[hole], k=resid.shape[1])
    np.testing.assert_allclose(resid, full[j], atol=1e-9)
    assert resid.shape == angle.shape == (hole.sum(), NEIGHBOURS)


@pytest.fixture(scope="module")
def cuboid_stages():
    """A short fit of a box with a cap cut (10 epochs of the paper's Adam training): a
    model that misses the observed surface."""
    from .conftest import QUICK, capped, fitted_stages
    obs, _, _ = capped("cuboid", 2000, seed=0, direction=(0.7, -0.5, 0.5))
    cfg = CompletionConfig(**{**QUICK, "epochs": 10, "restarts": 1, "pose": "none",
                              "solver": "adam"})
    return (*fitted_stages(obs, cfg), cfg)


def test_the_rim_correction_closes_the_step_where_the_model_misses_the_observed_surface(
        cuboid_stages):
    """A short fit misses the observed surface; the corrected points meet it at the rim:
    the tenth of the completed points nearest to observed directions lie closer to the
    observed points than the model's own points there."""
    from scipy.spatial import cKDTree

    from o3d_cpun.core.generate import generate_points
    sph, det, model, cfg = cuboid_stages
    obs = unit_directions(sph.theta, sph.phi) * sph.r[:, None]

    def gap(rim):
        new = generate_points(model, sph, det, cfg, np.random.default_rng(0), np.zeros(3),
                              rim=rim)
        ang = new.directions.nearest_observed
        near = np.argsort(ang)[: max(new.points.shape[0] // 10, 5)]
        return cKDTree(obs).query(new.points[near])[0].mean(), new

    g_on, on = gap(True)
    g_off, off = gap(False)
    assert on.points.shape[0] > 20 and off.points.shape[0] > 20
    assert on.rim_report["mean_abs"] > 0 and off.rim_report is None
    assert g_on < 0.6 * g_off, (g_on, g_off)           # measured: 0.2


def test_rim_residuals_of_a_network_equal_those_of_predicting_every_point(cuboid_stages):
    """Only the observed points that are a neighbour are predicted: the residuals are
    those of predicting every observed point (the reference) to float32 rounding (a
    float32 network's last bit depends on the batch a point rides in: torch's vectorised
    element-wise kernels take a scalar path for a tensor's last elements)."""
    from scipy.spatial import cKDTree
    sph, det, model, _ = cuboid_stages
    from o3d_cpun.core.geometry.pose import missing_cell_samples
    u = missing_cell_samples(det)
    th, ph = np.arccos(np.clip(u[:, 2], -1, 1)), np.arctan2(u[:, 1], u[:, 0])
    resid, angle = rim_neighbours(model, sph, th, ph)
    full = sph.r - model.predict(sph.theta, sph.phi)
    _, j = cKDTree(unit_directions(sph.theta, sph.phi)).query(u, k=NEIGHBOURS)
    assert resid.shape == (th.shape[0], NEIGHBOURS)
    np.testing.assert_allclose(resid, full[j], rtol=0, atol=1e-6 * model.r_max_)
