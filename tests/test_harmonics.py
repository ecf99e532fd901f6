import numpy as np
import pytest

from o3d_cpun import CompletionConfig, RadialRegressor, complete_points
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.models.harmonics import fit_degree, n_coefficients, real_sph_basis
from o3d_cpun.core.evaluation.metrics import completion_metrics

from .conftest import QUICK


def _sphere_dirs(n, seed=0):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    return np.arccos(v[:, 2]), np.arctan2(v[:, 1], v[:, 0]), v


def test_basis_matches_closed_forms_and_is_orthonormal():
    th, ph, v = _sphere_dirs(40000)
    B = real_sph_basis(th, ph, 4)
    assert B.shape == (th.shape[0], n_coefficients(4)) == (th.shape[0], 25)
    np.testing.assert_allclose(B[:, 0], 0.5 / np.sqrt(np.pi))
    # l = 1: m = -1, 0, 1 are sqrt(3 / 4 pi) times y, z, x
    c = np.sqrt(3 / (4 * np.pi))
    np.testing.assert_allclose(B[:, 1:4], c * v[:, [1, 2, 0]] * [-1, 1, -1], atol=1e-12)
    gram = B.T @ B * (4 * np.pi / th.shape[0])      # Monte Carlo: error ~ 1/sqrt(n)
    assert np.abs(gram - np.eye(25)).max() < 0.05


def test_degree_is_chosen_on_the_held_out_band_and_recovers_the_function():
    th, ph, _ = _sphere_dirs(6000, seed=1)
    y = 1.0 + 0.3 * np.cos(th) ** 2 + 0.1 * np.sin(th) * np.cos(ph)      # degree 2
    fit = fit_degree(th, ph, y, held_out=ph > 2.6, max_degree=10)
    assert fit.degree == 2
    assert np.isinf(fit.scores).sum() < fit.scores.shape[0]
    tq, pq, _ = _sphere_dirs(500, seed=2)
    truth = 1.0 + 0.3 * np.cos(tq) ** 2 + 0.1 * np.sin(tq) * np.cos(pq)
    np.testing.assert_allclose(fit.predict(tq, pq), truth, atol=1e-5)  # ridge bias


def test_degree_is_limited_by_the_number_of_points():
    th, ph, _ = _sphere_dirs(120, seed=3)
    fit = fit_degree(th, ph, np.ones(120), np.zeros(120, bool), max_degree=30)
    assert n_coefficients(fit.degree) * 3 <= 120


def test_regressor_with_network_sh_has_estimator_manners():
    th, ph, _ = _sphere_dirs(3000, seed=4)
    r = 2.0 + 0.5 * np.cos(th)
    m = RadialRegressor(CompletionConfig(network="sh", seed=0)).fit(th, ph, r)
    assert m.sh_.degree >= 1 and m.epochs_run_ == 0
    assert m.predict_restarts(th[:5], ph[:5]).shape == (1, 5)
    np.testing.assert_allclose(m.predict(th, ph), r, atol=1e-4)
    assert m.train_mse_ < 1e-8


def test_sh_completes_an_ellipsoid_cap_through_the_pipeline():
    p, _ = shapes.sample_shape("ellipsoid", 3000, 0)
    cut = shapes.cut_cap(p, [1, 0, 0], np.radians(35))
    res = complete_points(p[~cut], CompletionConfig(**{**QUICK, "network": "sh",
                                                       "sh_max_degree": 10}))
    assert res.n_completed > 0 and res.report["fit"]["sh_degree"] >= 2
    diag = float(np.linalg.norm(p.max(0) - p.min(0)))
    m = completion_metrics(res.completed_points, p[cut], diag)
    assert m["accuracy_rel"] < 0.02, m


def test_sh_config_is_validated():
    with pytest.raises(ValueError, match="sh_max_degree"):
        CompletionConfig(sh_max_degree=-1)


def test_the_recurrence_basis_equals_scipys_harmonics_to_1e_12():
    """The fast basis (three-term recurrences) against one ``sph_harm_y`` call per column,
    the poles and the seam of phi included."""
    from o3d_cpun.core.models.harmonics import real_sph_basis_reference
    rng = np.random.default_rng(3)
    th = np.concatenate([[0.0, np.pi, 1e-12, np.pi / 2], np.arccos(rng.uniform(-1, 1, 500))])
    ph = np.concatenate([[0.0, np.pi, -np.pi, 2.5], rng.uniform(-np.pi, np.pi, 500)])
    for degree in (0, 1, 2, 7, 16, 30):
        fast = real_sph_basis(th, ph, degree)
        assert fast.shape == (th.shape[0], (degree + 1) ** 2)
        np.testing.assert_allclose(fast, real_sph_basis_reference(th, ph, degree),
                                   rtol=0, atol=1e-12)
