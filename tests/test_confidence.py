"""The confidence stage (core/confidence.py): each completed point's estimated error, from
its hole's measured rim-band error grown with the distance into the hole, and the
confidence it gives."""

from types import SimpleNamespace

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.core.confidence import (CONF_TOLERANCE, GROWTH, estimated_error,
                                      probability_within)

from .conftest import QUICK, capped


def _hole(label, error, distance):
    return SimpleNamespace(label=label, error=error, band_distance=distance)


def test_a_holes_band_error_grows_with_the_distance_into_it():
    holes = [_hole(1, 0.01, 0.1), _hole(2, 0.04, 0.2)]
    reach = np.array([0.05, 0.1, 0.2, 0.4, 0.2])
    region = np.array([1, 1, 1, 1, 2])
    e = estimated_error(reach, region, holes)
    # nearer the rim than the band: the band's own error; beyond it, grown
    np.testing.assert_allclose(e, [0.01, 0.01, 0.01 * 2 ** GROWTH, 0.01 * 4 ** GROWTH, 0.04])


def test_a_hole_without_a_measured_band_takes_the_others_median_or_the_reach():
    holes = [_hole(1, 0.01, 0.1), _hole(2, 0.03, 0.3), _hole(3, None, None)]
    e = estimated_error(np.array([0.2, 0.4]), np.array([3, 4]), holes)
    np.testing.assert_allclose(e, [0.02, 0.02 * 2 ** GROWTH])       # medians 0.02, 0.2
    # nothing measured anywhere: the extrapolation itself is the prior
    reach = np.array([0.1, 0.3])
    np.testing.assert_array_equal(estimated_error(reach, np.array([1, 1]), [_hole(1, None, None)]),
                                  reach)
    assert estimated_error(np.zeros(0), np.zeros(0, dtype=int), holes).shape == (0,)


def test_the_confidence_is_the_chance_of_an_error_below_one_percent():
    diag = 2.0
    tau = CONF_TOLERANCE * diag
    e = np.array([0.0, tau / 2, tau, 2 * tau, np.inf, np.nan])
    c = probability_within(e, diag)
    np.testing.assert_allclose(c, [1.0, 0.75, 0.5, 1 - 2 ** -0.5, 0.0, 0.0])
    # the documented inversion: estimate = tau / log2(1 / (1 - confidence))
    np.testing.assert_allclose(tau / np.log2(1.0 / (1.0 - c[1:4])), e[1:4], rtol=1e-12)
    # the scale is the cloud's: the same error on a cloud twice as large is likelier within
    assert probability_within(np.array([tau]), 2 * diag)[0] > 0.5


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


def test_the_estimated_error_is_in_input_units_and_the_confidence_its_probability(
        ellipsoid_result):
    """The result's estimated error (input units, 0 for observed points) is what the
    confidence stands for, the report's per-hole and overall figures sum it up, and a
    cloud in other units gets the same estimate in those units."""
    res, obs, _ = ellipsoid_result
    mask = res.completed_mask
    err = res.estimated_error
    assert err.shape == res.confidence.shape and np.all(err[~mask] == 0)
    assert np.all(np.isfinite(err)) and np.all(err[mask] > 0)
    working_diag = float(np.linalg.norm(np.ptp(res.frame.to_frame(obs), axis=0)))
    diag_input = working_diag * res.frame.scale
    np.testing.assert_allclose(probability_within(err[mask], diag_input), res.confidence[mask],
                               rtol=1e-9, atol=1e-12)
    est = res.report["fit"]["error_estimate"]
    assert est["measured"] is True
    np.testing.assert_allclose(est["median"], np.median(err[mask]) / diag_input, rtol=1e-5)
    assert 0 < est["median"] <= est["p90"]
    (hole,) = [h for h in res.report["holes"] if h["region"] == 1]
    assert hole["estimated_error"] > 0 and hole["band_error"]["radial"] > 0
    mm = complete_points(obs * 1000.0, CompletionConfig(**QUICK))
    np.testing.assert_allclose(mm.estimated_error, 1000.0 * err, rtol=1e-6, atol=1e-9)


def test_with_the_radial_surface_only_the_bands_are_still_measured(ellipsoid_result):
    _, obs, _ = ellipsoid_result
    res = complete_points(obs, CompletionConfig(**QUICK, hole_surfaces="radial"))
    assert res.report["fit"]["error_estimate"]["measured"] is True
    assert all(set(h["band_error"]) == {"radial"} for h in res.report["holes"])
    assert all(h["surface"] == "radial" for h in res.report["holes"])




def test_an_exact_fill_is_still_less_sure_than_an_observed_point():
    """A box corner the planes rebuild exactly: the estimate stops at ERROR_FLOOR of the
    diagonal, so the confidence stays below 1 (the observed points' value, which MeshLab's
    select-by-quality tells them apart by)."""
    from o3d_cpun.core.confidence import ERROR_FLOOR
    from o3d_cpun.core.evaluation import shapes
    p, _ = shapes.cuboid(6000, seed=1, size=(1.0, 0.6, 0.4))
    obs = p[~shapes.cut_box(p, [0.3, 0.1, 0.05], [1, 1, 1])]
    res = complete_points(obs, CompletionConfig(**QUICK))
    assert [h["surface"] for h in res.report["holes"]] == ["plane"]
    c = res.confidence[res.completed_mask]
    assert c.size and c.max() == pytest.approx(1 - 2 ** -(CONF_TOLERANCE / ERROR_FLOOR))
    assert float(np.float32(c.max())) < 1.0
