import numpy as np
import pytest

from o3d_cpun import CompletionConfig, RadialRegressor, complete_points
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.models import spline
from o3d_cpun.core.evaluation.metrics import completion_metrics
from o3d_cpun.core.models.spline import MIN_SUPPORT, support_mask, thin_directions
from o3d_cpun.errors import ConfigError, InputError

from .conftest import QUICK


def _dirs(n, seed=0):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return np.arccos(v[:, 2]), np.arctan2(v[:, 1], v[:, 0]), v


def test_thinning_keeps_at_most_the_cap_one_median_point_per_cell():
    _, _, u = _dirs(5000, seed=1)
    y = np.random.default_rng(2).normal(size=5000)
    keep = thin_directions(u, y, 700)
    assert 0.8 * 700 <= keep.size <= 700          # the bisection fills the cap closely
    assert np.array_equal(keep, np.sort(keep)) and np.unique(keep).size == keep.size
    assert np.array_equal(keep, thin_directions(u, y, 700))      # deterministic
    # few enough points: all of them, but exact duplicates collapse to one
    uu = np.vstack([u[:50], u[:10]])
    assert thin_directions(uu, np.arange(60.0), 700).size == 50


def test_thinning_keeps_the_median_of_points_sharing_a_direction():
    u = np.tile([[0.0, 0.0, 1.0]], (5, 1))
    y = np.array([5.0, 1.0, 3.0, 100.0, 2.0])
    assert thin_directions(u, y, 8).tolist() == [2]              # y = 3, the median


def test_support_is_the_points_within_the_band():
    _, _, u = _dirs(3000, seed=3)
    targets = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
    ang = np.degrees(np.arccos(np.clip(u @ targets.T, -1, 1))).min(axis=1)
    mask = support_mask(u, targets, 20.0)
    assert np.array_equal(mask[np.abs(ang - 20.0) > 1e-6], (ang < 20.0)[np.abs(ang - 20.0) > 1e-6])
    assert not support_mask(u, np.zeros((0, 3)), 20.0).any()


def test_spline_reproduces_a_linear_radius_and_fills_a_cap():
    th, ph, u = _dirs(4000, seed=4)
    r = 2.0 + 0.3 * u[:, 0] - 0.2 * u[:, 2]       # the spline's own polynomial part
    hole = u[:, 0] > np.cos(np.radians(30))
    m = RadialRegressor(network="spline").fit(th[~hole], ph[~hole], r[~hole],
                                              support=u[hole][:200])
    assert m.epochs_run_ == 0 and m.predict_restarts(th[:3], ph[:3]).shape == (1, 3)
    assert MIN_SUPPORT <= m.n_fit_ <= 4000 and m.spline_.band_deg == 8.0
    np.testing.assert_allclose(m.predict(th[hole], ph[hole]), r[hole], rtol=1e-6)
    r_hat, spread = m.predict_with_spread(th[hole], ph[hole])
    assert np.array_equal(spread, np.zeros(hole.sum()))


def test_spline_without_support_uses_every_point_thinned():
    th, ph, u = _dirs(3000, seed=5)
    r = 1.0 + 0.1 * u[:, 1] ** 2
    m = RadialRegressor(network="spline", spline_points=500).fit(th, ph, r)
    assert m.n_fit_ <= 500 and m.spline_.band_deg is None
    assert np.abs(m.predict(th, ph) - r).max() < 0.01


def test_a_narrow_band_is_widened_until_it_holds_enough_points():
    th, ph, u = _dirs(2000, seed=6)
    far = np.array([[0.0, 0.0, 1.0]])
    keep = u[:, 2] < np.cos(np.radians(40))       # nothing within 40 degrees of the target
    m = RadialRegressor(network="spline", spline_band=2.0).fit(
        th[keep], ph[keep], np.ones(keep.sum()), support=far)
    assert m.spline_.band_deg == 64.0 and m.n_fit_ >= MIN_SUPPORT
    with pytest.raises(InputError, match="finite"):
        RadialRegressor(network="spline").fit(th, ph, np.ones(2000),
                                              support=np.full((1, 3), np.nan))


def test_spline_config_is_validated():
    with pytest.raises(ConfigError, match="spline_points"):
        CompletionConfig(spline_points=4)
    with pytest.raises(ConfigError, match="spline_band"):
        CompletionConfig(spline_band=0.0)


def test_spline_completes_an_ellipsoid_cap():
    p, _ = shapes.sample_shape("ellipsoid", 3000, 0)
    cut = shapes.cut_cap(p, [1, 0, 0], np.radians(35))
    obs = p[~cut]
    diag = float(np.linalg.norm(p.max(0) - p.min(0)))
    res = complete_points(obs, CompletionConfig(**{**QUICK, "network": "spline"}))
    assert res.n_completed > 0 and res.report["fit"]["network"] == "spline"
    assert res.report["fit"]["spline_support"] >= MIN_SUPPORT
    assert res.report["fit"]["spline_band_deg"] == 8.0          # supported around the hole
    assert res.points[:obs.shape[0]].tobytes() == obs.tobytes()
    assert np.isfinite(res.points).all() and np.isfinite(res.confidence).all()
    m = completion_metrics(res.completed_points, p[cut], diag)
    # a 70-degree cap over the ellipsoid's sharpest end: the surface of least bending
    # flattens it (measured here 1.7 %; 1.5 % at 8,000 points, the harmonics 0.7 %)
    assert m["accuracy_rel"] < 0.025, m


def test_two_surfaces_along_nearly_one_direction_do_not_make_the_spline_explode():
    """A scanner's double wall: 40 points beside observed ones (1e-4 rad apart) at 5 %
    more radius, on the rim of the hole. An interpolant through both oscillates wildly
    (17.6 % of the diagonal at 8,000 points, docs/RESULTS.md); the spline's smoothing
    absorbs it: measured here 2.5 % (1.9 % without the double wall), and the unsmoothed
    interpolant of the same support swings 160 times as far in the hole."""
    from o3d_cpun.core.geometry.pose import missing_cell_samples
    from o3d_cpun.core.models.spline import SMOOTHING, fit_spline

    p, _ = shapes.sample_shape("ellipsoid", 3000, 0)
    diag = float(np.linalg.norm(p.max(0) - p.min(0)))
    cut = shapes.cut_cap(p, [0, 0, 1], np.radians(30))
    doubled = shapes.double_wall(p, cut)
    res = complete_points(doubled, CompletionConfig(**{**QUICK, "network": "spline"}))
    assert res.n_completed > 0
    assert completion_metrics(res.completed_points, p[cut], diag)["accuracy_rel"] < 0.03
    # the same support without the smoothing: the interpolant swings in the hole
    sph = res.frame.angles(doubled)
    targets = missing_cell_samples(res.detection)
    new = res.frame.angles(res.completed_points)
    s = float(np.median(sph.r))
    assert SMOOTHING > 0
    fits = {sm: fit_spline(sph.theta, sph.phi, sph.r / s, targets, 8.0, 4000, smoothing=sm)
            for sm in (SMOOTHING, 0.0)}
    swing = {sm: np.abs(f.predict(new.theta, new.phi) * s - new.r).max()
             for sm, f in fits.items()}
    assert swing[0.0] > 5 * swing[SMOOTHING], swing


def test_a_support_of_too_few_distinct_directions_is_a_clear_error():
    from o3d_cpun.errors import TrainingDivergedError
    th = np.repeat([0.5, 1.0, 2.0], 20)                 # 60 points on 3 directions
    ph = np.repeat([0.0, 1.0, -1.0], 20)
    with pytest.raises(TrainingDivergedError, match="too few distinct directions"):
        RadialRegressor(network="spline").fit(th, ph, np.ones(60))


def test_missing_cell_samples_cover_each_cell_to_its_edges():
    from o3d_cpun.core.detect import detect_missing
    from o3d_cpun.core.geometry.grid import make_grid
    from o3d_cpun.core.geometry.pose import missing_cell_samples, missing_directions
    from o3d_cpun.core.geometry.spherical import to_spherical
    p, _ = shapes.sample_shape("sphere", 6000, 0)
    cut = shapes.cut_cap(p, [0, 1, 0], np.radians(30))
    s = to_spherical(p[~cut])
    det = detect_missing(s.theta, s.phi, make_grid(len(s)), 0.35, 2)
    centres, samples = missing_directions(det), missing_cell_samples(det)
    assert samples.shape == (9 * centres.shape[0], 3)
    np.testing.assert_allclose(np.linalg.norm(samples, axis=1), 1.0)
    np.testing.assert_allclose(samples[4::9], centres, atol=1e-12)   # the middle sample
    # the first and last samples of a cell are its corners
    i, j = np.nonzero(det.missing)
    g = det.grid
    z = samples[:, 2].reshape(-1, 9)
    az = np.arctan2(samples[:, 1], samples[:, 0]).reshape(-1, 9)
    np.testing.assert_allclose(z[:, 0], g.cos_edges[i], atol=1e-12)
    np.testing.assert_allclose(z[:, 8], g.cos_edges[i + 1], atol=1e-12)
    inner = (j > 0) & (j < g.n_phi - 1)                 # away from the +-pi wrap
    np.testing.assert_allclose(az[inner, 0], g.phi_edges[j[inner]], atol=1e-9)
    np.testing.assert_allclose(az[inner, 8], g.phi_edges[j[inner] + 1], atol=1e-9)


def test_the_thin_plate_spline_is_scipys_rbf_interpolant_to_rounding():
    """ThinPlateSpline solves and evaluates the function of scipy's RBFInterpolator
    (thin_plate_spline kernel, degree 1, the same smoothing) on directions."""
    from scipy.interpolate import RBFInterpolator
    rng = np.random.default_rng(4)
    c = rng.standard_normal((600, 3))
    c = c / np.linalg.norm(c, axis=1, keepdims=True)
    c = c[c[:, 2] > -0.2]                                  # a cap missing, as around a hole
    y = 1.0 + 0.2 * c[:, 0] ** 2 + 0.02 * rng.standard_normal(c.shape[0])
    q = rng.standard_normal((3000, 3))                      # more than one block
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    for smoothing in (0.0, 1e-4):
        ours = spline.ThinPlateSpline(c, y, smoothing)
        ref = RBFInterpolator(c, y, kernel="thin_plate_spline", smoothing=smoothing, degree=1)
        assert np.allclose(ours(q), ref(q), rtol=0, atol=1e-9)
        assert np.allclose(ours(c), ref(c), rtol=0, atol=1e-9)


def test_the_thin_plate_spline_refuses_directions_on_one_plane():
    t = np.linspace(0.0, 2.0 * np.pi, 40, endpoint=False)
    ring = np.stack([np.cos(t), np.sin(t), np.zeros_like(t)], axis=1)    # the equator
    with pytest.raises(ValueError, match="one plane"):
        spline.ThinPlateSpline(ring, np.ones(40))
