"""The confidence stage (core/confidence.py): the error estimate, its terms and the ranking
it gives the completed points."""

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, RadialRegressor, complete_points
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.confidence import (CONF_ERROR, CONF_SLOPE, ESTIMATE_TERMS,
                                      error_estimate, error_terms, estimate_confidence,
                                      local_residual, second_opinion)
from o3d_cpun.core.geometry.spherical import to_spherical

from .conftest import QUICK, capped


def test_estimate_adds_four_lengths_and_the_confidence_decays_with_it():
    r = np.array([1.0, 1.0, 2.0, 1.0, 1.0])
    second = np.array([1.0, 1.1, 2.0, 1.0, 1.0])
    spread = np.array([0.0, 0.0, 0.05, 0.0, np.inf])
    angle = np.array([0.0, 0.0, 0.0, 0.2, 0.0])
    e = error_estimate(r, second, spread, angle)
    # each term is a length: the disagreement, the spread, and the arc r * angle
    np.testing.assert_allclose(e[:4], [0.0, 0.1, 0.05, CONF_SLOPE * 0.2])
    assert np.isinf(e[4])                                # a capped prediction
    # the local fit residual adds, in the same units
    e2 = error_estimate(r, second, spread, angle, np.array([0.03, 0.0, 0.0, 0.01, 0.0]))
    np.testing.assert_allclose(e2[:4] - e[:4], [0.03, 0.0, 0.0, 0.01])
    c = estimate_confidence(e, diagonal=2.0)
    np.testing.assert_allclose(c[:4], np.exp(-e[:4] / (CONF_ERROR * 2.0)))
    assert c[0] == 1.0 and c[4] == 0.0
    # the scale is the cloud's: the same errors on a cloud twice as large weigh half
    np.testing.assert_allclose(estimate_confidence(e[:4], 4.0) ** 2, c[:4])
    np.testing.assert_array_equal(estimate_confidence(np.array([np.nan, np.inf]), 1.0),
                                  [0.0, 0.0])


def test_local_residual_is_the_fit_error_of_the_nearest_observed_directions():
    d = np.random.default_rng(0).normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    bump = d[:, 2] > 0.9                       # a cap the model gets wrong by 0.5
    sph = to_spherical(d * np.where(bump, 1.5, 1.0)[:, None], centre=np.zeros(3))

    class Unit:                                # predicts the unit sphere everywhere
        def predict(self, theta, phi):
            return np.ones_like(theta)

    theta = np.array([0.0, np.pi / 2, np.pi])  # the cap's pole, the equator, the other pole
    phi = np.zeros(3)
    res = local_residual(Unit(), sph, theta, phi, k=10)
    np.testing.assert_allclose(res, [0.5, 0.0, 0.0], atol=1e-12)
    assert local_residual(Unit(), sph, theta[:0], phi[:0]).shape == (0,)


def test_the_second_opinion_is_an_independent_harmonics_fit():
    rng = np.random.default_rng(1)
    th, ph = np.arccos(rng.uniform(-1, 1, 1500)), rng.uniform(-np.pi, np.pi, 1500)
    r = 1.0 + 0.2 * np.cos(th) ** 2
    sph = to_spherical(np.c_[np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)]
                       * r[:, None], centre=np.zeros(3))
    cfg = CompletionConfig(**QUICK)
    cpun = RadialRegressor(cfg.replace(epochs=5, restarts=1)).fit(sph.theta, sph.phi, sph.r)
    other = second_opinion(cpun, sph, cfg)
    assert other.config.network == "sh" and other is not cpun
    np.testing.assert_allclose(other.predict(sph.theta, sph.phi), sph.r, atol=1e-3)
    sh = RadialRegressor(cfg.replace(network="sh")).fit(sph.theta, sph.phi, sph.r)
    lower = second_opinion(sh, sph, cfg)
    assert lower.config.network == "sh" and lower.sh_.degree == max(sh.sh_.degree - 2, 1)


@pytest.fixture(scope="module")
def ellipsoid_result():
    """An ellipsoid with a 55-degree cap cut, completed: the confidence's test case."""
    obs, removed, _ = capped("ellipsoid", 3000, seed=0, direction=(0.7, -0.5, 0.5),
                             angle_deg=55)
    return complete_points(obs, CompletionConfig(**QUICK)), obs, removed


def test_confidence_ranks_the_completed_points_by_their_error(ellipsoid_result):
    """The claim is the benchmarks' (docs/RESULTS.md); this guards the machinery: the
    points the estimate trusts less are farther from the removed surface."""
    from scipy.spatial import cKDTree
    from scipy.stats import spearmanr
    res, _, removed = ellipsoid_result
    assert res.report["seconds"]["confidence"] > 0
    err = cKDTree(removed).query(res.completed_points)[0]
    conf = res.confidence[res.completed_mask]
    assert spearmanr(conf, err).statistic < -0.3


def test_the_report_sums_up_the_estimate_the_confidence_inverts(ellipsoid_result):
    res, _, _ = ellipsoid_result
    conf = res.confidence[res.completed_mask]
    est = res.report["fit"]["error_estimate"]
    np.testing.assert_allclose(est["median"], np.median(-np.log(conf)) * CONF_ERROR,
                               rtol=1e-5)
    assert 0 < est["median"] <= est["p90"]


def test_error_terms_recovered_from_the_result_sum_to_the_confidence(ellipsoid_result):
    res, _, _ = ellipsoid_result
    conf = res.confidence[res.completed_mask]
    terms = error_terms(res)
    assert tuple(terms) == ESTIMATE_TERMS
    for t in terms.values():
        assert t.shape == conf.shape and np.all(t >= 0)
    assert np.all(terms["arc"] > 0) and np.any(terms["spread"] > 0)
    np.testing.assert_allclose(np.exp(-sum(terms.values()) / CONF_ERROR), conf, rtol=0,
                               atol=1e-9)


def test_error_terms_of_a_result_without_completed_points_are_empty():
    p, _ = shapes.sphere(2000, seed=4)
    res = complete_points(p, CompletionConfig(**QUICK))
    assert res.n_completed == 0
    assert {k: v.shape for k, v in error_terms(res).items()} == {k: (0,) for k in ESTIMATE_TERMS}
