import numpy as np
import pytest

from o3d_cpun import CompletionConfig, ConfigError, complete_points
from o3d_cpun.core import shapes
from o3d_cpun.core.metrics import detection_metrics
from o3d_cpun.core.spherical import to_spherical

from .conftest import FAST


@pytest.fixture(scope="module")
def sphere_result():
    p, n = shapes.sphere(6000, seed=3)
    cut = shapes.cut_cap(p, [0.8, 0.5, 0.3], np.radians(35))
    # at the tests' 150 epochs the rim hold-out fits this sphere better than the default's
    # random one, which was chosen at the full 2,500 epochs (docs/BENCHMARKS.md, "Which
    # points are held out")
    res = complete_points(p[~cut], CompletionConfig(**FAST, validation="rim"), normals=n[~cut])
    return res, p[~cut], p[cut]


def test_originals_come_back_bit_identical_and_in_order(sphere_result):
    res, obs, _ = sphere_result
    n = obs.shape[0]
    assert res.points[:n].tobytes() == obs.tobytes()
    assert res.source_index.tolist() == list(range(n))


def test_mask_confidence_and_counts_agree(sphere_result):
    res, obs, _ = sphere_result
    m = res.points.shape[0] - obs.shape[0]
    assert m > 0 and res.completed_mask.sum() == m == res.report["points_added"]
    assert np.all(res.confidence[~res.completed_mask] == 1.0)
    c = res.confidence[res.completed_mask]
    assert np.all((c >= 0) & (c <= 1)) and c.std() > 0
    assert np.isfinite(res.points).all() and np.isfinite(res.normals).all()


def test_the_cap_is_detected_and_filled_on_the_surface(sphere_result):
    res, obs, removed = sphere_result
    d = detection_metrics(res, obs, removed)
    assert d["found"] > 0.85 and d["false_flag"] < 0.05
    r = np.linalg.norm(res.completed_points, axis=1)
    assert np.abs(r - 1).mean() < 0.05          # unit sphere, even after 150 epochs


def test_completed_density_matches_the_observed_density(sphere_result):
    res, obs, removed = sphere_result
    # the sphere is sampled uniformly by area: the hole should get about as many points
    # as were removed (minus the part of rim cells that stays observed)
    ratio = res.n_completed / removed.shape[0]
    assert 0.6 < ratio < 1.4, ratio


def test_completed_normals_point_outwards(sphere_result):
    res, _, _ = sphere_result
    p = res.completed_points
    nrm = res.normals[res.completed_mask]
    cos = np.einsum("ij,ij->i", nrm, p / np.linalg.norm(p, axis=1, keepdims=True))
    assert np.all(cos > 0) and np.median(cos) > 0.95


def test_nothing_missing_returns_the_input_unchanged():
    p, _ = shapes.sphere(5000, seed=7)
    res = complete_points(p, CompletionConfig(**FAST))
    assert res.n_completed == 0 and res.points.tobytes() == p.tobytes()
    assert res.model is None and res.missing_regions == []


def test_float32_input_keeps_its_dtype_and_bits():
    p, _ = shapes.sphere(4000, seed=8)
    cut = shapes.cut_cap(p, [0, 1, 0], np.radians(30))
    obs = p[~cut].astype(np.float32)
    res = complete_points(obs, CompletionConfig(**FAST))
    assert res.points.dtype == np.float32
    assert res.points[:obs.shape[0]].tobytes() == obs.tobytes()
    assert res.n_completed > 0


def test_same_seed_same_completion():
    p, _ = shapes.sphere(3000, seed=9)
    obs = p[~shapes.cut_cap(p, [1, 0, 0], np.radians(30))]
    cfg = CompletionConfig(**{**FAST, "epochs": 40})
    a = complete_points(obs, cfg)
    b = complete_points(obs, cfg)
    assert a.points.tobytes() == b.points.tobytes()


def test_same_seed_same_completion_in_another_process():
    """Two fresh interpreters give byte-identical points and confidences (nothing depends
    on process state such as torch's first-use caches or hash seeds)."""
    import os
    import subprocess
    import sys

    from .conftest import ROOT
    code = (
        "import hashlib, numpy as np\n"
        "from o3d_cpun import CompletionConfig, complete_points\n"
        "from o3d_cpun.core import shapes\n"
        "p, _ = shapes.sphere(3000, seed=9)\n"
        "obs = p[~shapes.cut_cap(p, [1, 0, 0], np.radians(30))]\n"
        f"res = complete_points(obs, CompletionConfig(**{dict(FAST, epochs=40)!r}))\n"
        "print(hashlib.sha256(res.points.tobytes() + res.confidence.tobytes()).hexdigest())\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONHASHSEED": "random"}
    outs = [subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, timeout=300, check=True).stdout.split()[-1]
            for _ in range(2)]
    assert len(outs[0]) == 64 and outs[0] == outs[1]


def test_report_is_json_serialisable_and_names_the_stages(sphere_result):
    import json
    res, _, _ = sphere_result
    rep = json.loads(json.dumps(res.report))
    for k in ("prepare", "detect", "fit", "generate", "total"):
        assert k in rep["seconds"]
    assert rep["regions"][0]["cells"] >= 1 and rep["seed"] == 0
    assert rep["versions"]["torch"]
    assert rep["max_extrapolation_deg"] > 0


def test_recentring_moves_the_centre_toward_the_true_one():
    p, _ = shapes.sphere(4000, seed=12)
    half = p[p[:, 0] < 0.1]
    cfg = CompletionConfig(**{**FAST, "epochs": 60})
    plain = complete_points(half, cfg.replace(recenter_rounds=0))
    assert plain.report["recenter_rounds_run"] == 0
    # the threshold on the missing share is the next test's; here re-centring must run
    rec = complete_points(half, cfg.replace(recenter_rounds=2, recenter_min_missing=0.0))
    assert rec.report["recenter_rounds_run"] >= 1
    # the mean of a hemisphere sits at x ~ -0.45; the true centre is the origin
    assert abs(rec.report["centre"][0]) < abs(plain.report["centre"][0])
    assert rec.report["mean"] == plain.report["mean"]
    assert rec.points[:half.shape[0]].tobytes() == half.tobytes()


def test_recentring_runs_only_when_enough_is_missing():
    p, _ = shapes.sphere(4000, seed=12)
    half = p[p[:, 0] < 0.1]
    cfg = CompletionConfig(**{**FAST, "epochs": 60, "recenter_rounds": 2})
    share = complete_points(half, cfg.replace(recenter_rounds=0)).report["missing_share"]
    # half the sphere is missing; seen from the mean, pulled toward the observed side,
    # the hole spans fewer directions (about a quarter)
    assert 0.15 < share < 0.6
    below = complete_points(half, cfg.replace(recenter_min_missing=100 * share - 5))
    above = complete_points(half, cfg.replace(recenter_min_missing=100 * share + 5))
    assert below.report["recenter_rounds_run"] >= 1 and not below.report["recenter_skipped"]
    assert above.report["recenter_rounds_run"] == 0 and above.report["recenter_skipped"]
    assert above.report["centre"] == above.report["mean"]


def test_confidence_ranks_the_errors():
    from scipy.spatial import cKDTree
    from scipy.stats import spearmanr

    from o3d_cpun import ConfigError
    from o3d_cpun.core.pipeline import error_terms, recompute_confidence

    p, _ = shapes.sample_shape("ellipsoid", 8000, 0)
    # a 55-degree cap: on the 40-degree cap this test used before rim_model="spline"
    # became the default, that default completes the short fit to 0.67 % of the diagonal
    # on average and its confidence barely ranks what is left (rho -0.14; with
    # rim_model="nearest", below, -0.55; benchmarks/confidence_cap.py). The benchmarks
    # carry the claim (docs/BENCHMARKS.md, "Confidence"); this guards the machinery
    cut = shapes.cut_cap(p, [0.7, -0.5, 0.5], np.radians(55))
    res = complete_points(p[~cut], CompletionConfig(**FAST))
    assert res.report["seconds"]["confidence"] > 0
    err = cKDTree(p[cut]).query(res.completed_points)[0]
    conf = res.confidence[res.completed_mask]
    assert spearmanr(conf, err).statistic < -0.3
    cut40 = shapes.cut_cap(p, [0.7, -0.5, 0.5], np.radians(40))
    near = complete_points(p[~cut40], CompletionConfig(**FAST, rim_model="nearest",
                                                       rim_correction=25.0))
    err40 = cKDTree(p[cut40]).query(near.completed_points)[0]
    assert spearmanr(near.confidence[near.completed_mask], err40).statistic < -0.3
    # the report sums the estimate up, relative to the diagonal; it inverts the confidence
    est = res.report["fit"]["error_estimate"]
    from o3d_cpun.core.pipeline import CONF_ERROR
    np.testing.assert_allclose(est["median"], np.median(-np.log(conf)) * CONF_ERROR,
                               rtol=1e-5)
    assert 0 < est["median"] <= est["p90"]
    # the other measures are still there, bounded, and leave the completion alone
    others = {mode: complete_points(p[~cut], CompletionConfig(**FAST, confidence=mode))
              for mode in ("agreement", "extrapolation")}
    for mode, other in others.items():
        c = other.confidence[other.completed_mask]
        assert np.all((c >= 0) & (c <= 1)) and not np.array_equal(c, conf)
        assert (other.report["seconds"]["confidence"] > 0) == (mode == "agreement")
        np.testing.assert_array_equal(other.points, res.points)   # the same completion
    # recomputed from the first result, without fitting again: the same, to rounding
    # (after the completions: docs/BENCHMARKS.md, "Determinism", saw a same-seed
    # difference only where a recompute ran between two completions)
    for mode, other in others.items():
        np.testing.assert_allclose(recompute_confidence(res, mode),
                                   other.confidence[other.completed_mask], rtol=0, atol=1e-9)
    np.testing.assert_allclose(recompute_confidence(res, "estimate"), conf, rtol=0, atol=1e-9)
    # the estimate's four terms, relative to the diagonal, sum to what the confidence inverts
    terms = error_terms(res)
    assert set(terms) == {"disagreement", "spread", "local_residual", "arc"}
    for t in terms.values():
        assert t.shape == conf.shape and np.all(t >= 0)
    assert np.all(terms["arc"] > 0) and np.any(terms["spread"] > 0)
    np.testing.assert_allclose(np.exp(-sum(terms.values()) / CONF_ERROR), conf, rtol=0,
                               atol=1e-9)
    with pytest.raises(ConfigError):
        recompute_confidence(res, "psychic")


def test_estimate_confidence_formula():
    from o3d_cpun.core.pipeline import (CONF_ERROR, CONF_SLOPE, error_estimate,
                                        estimate_confidence)
    r = np.array([1.0, 1.0, 2.0, 1.0, 1.0])
    e = error_estimate(r, np.array([1.0, 1.1, 2.0, 1.0, 1.0]),
                       np.array([0.0, 0.0, 0.05, 0.0, np.inf]),
                       np.array([0.0, 0.0, 0.0, 0.2, 0.0]))
    # each term is a length: the disagreement, the spread, and the arc r * angle
    np.testing.assert_allclose(e[:4], [0.0, 0.1, 0.05, CONF_SLOPE * 0.2])
    assert np.isinf(e[4])
    # the local fit residual adds, in the same units
    e2 = error_estimate(r, np.array([1.0, 1.1, 2.0, 1.0, 1.0]),
                        np.array([0.0, 0.0, 0.05, 0.0, np.inf]),
                        np.array([0.0, 0.0, 0.0, 0.2, 0.0]),
                        np.array([0.03, 0.0, 0.0, 0.01, 0.0]))
    np.testing.assert_allclose(e2[:4] - e[:4], [0.03, 0.0, 0.0, 0.01])
    c = estimate_confidence(e, diagonal=2.0)
    np.testing.assert_allclose(c[:4], np.exp(-e[:4] / (CONF_ERROR * 2.0)))
    assert c[0] == 1.0 and c[4] == 0.0
    # the scale is the cloud's: the same errors on a cloud twice as large weigh half
    np.testing.assert_allclose(estimate_confidence(e[:4], 4.0) ** 2, c[:4])
    np.testing.assert_array_equal(estimate_confidence(np.array([np.nan, np.inf]), 1.0),
                                  [0.0, 0.0])


def test_agreement_confidence_formula():
    from o3d_cpun.core.pipeline import CONF_AGREE, agreement_confidence
    r = np.array([1.0, 1.0, 2.0, 1.0])
    c = agreement_confidence(r, np.array([1.0, 1.0 + CONF_AGREE, 2.0, 1.0]),
                             np.array([0.0, 0.0, 0.0, np.inf]))
    np.testing.assert_allclose(c, [1.0, np.exp(-1.0), 1.0, 0.0])
    # the local fit residual adds to the disagreement, in the same units as r
    c = agreement_confidence(r, r, np.zeros(4), np.array([0.0, CONF_AGREE, CONF_AGREE, 0.0]))
    np.testing.assert_allclose(c, [1.0, np.exp(-1.0), np.exp(-0.5), 1.0])


def test_local_residual_is_the_fit_error_of_the_nearest_observed_directions():
    from o3d_cpun.core.pipeline import local_residual
    from o3d_cpun.core.spherical import to_spherical

    d = np.random.default_rng(0).normal(size=(4000, 3))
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


def test_rim_correction_formula():
    from o3d_cpun.core.pipeline import rim_correction
    resid = np.array([[0.1, 0.3], [0.2, 0.2], [-0.4, 0.0]])
    angle = np.array([[0.1, 0.3], [0.0, 0.5], [0.2, 0.2]])
    c = rim_correction(resid, angle, decay=0.5)
    w = 1 / np.array([0.1, 0.3])
    np.testing.assert_allclose(c[0], (0.1 * w[0] + 0.3 * w[1]) / w.sum() * np.exp(-0.2))
    np.testing.assert_allclose(c[1], 0.2, rtol=1e-6)    # on the rim: the residual itself
    np.testing.assert_allclose(c[2], -0.2 * np.exp(-0.4))
    assert rim_correction(np.zeros((4, 0)), np.zeros((4, 0)), 0.5).shape == (4,)


@pytest.mark.parametrize("rim_model", ["nearest", "spline"])
def test_rim_correction_closes_the_step_at_the_rim_and_keeps_the_rest(rim_model):
    """A short fit misses the observed surface; the correction makes the completed surface
    meet it at the rim. Originals, pose and the completed directions stay the same."""
    from scipy.spatial import cKDTree

    p, _ = shapes.sample_shape("cuboid", 8000, 0)
    cut = shapes.cut_cap(p, [0.7, -0.5, 0.5], np.radians(35))
    obs = p[~cut]
    # counted on the model's surface, so the correction moves the radii and nothing else
    cfg = CompletionConfig(**{**FAST, "epochs": 40}, fill_surface="model")
    off = complete_points(obs, cfg.replace(rim_correction=0.0))
    on = complete_points(obs, cfg.replace(rim_correction=25.0, rim_model=rim_model))
    np.testing.assert_array_equal(on.points[:obs.shape[0]], obs)
    np.testing.assert_array_equal(on.rotation, off.rotation)
    assert on.n_completed == off.n_completed > 50
    assert np.isfinite(on.points).all()
    rep = on.report["fit"]["rim_correction"]
    assert rep["mean_abs"] > 0 and "rim_correction" not in off.report["fit"]
    # how many completed directions had a restart left out of the median (plausible_radius)
    n_out = on.report["fit"]["implausible_predictions"]
    assert isinstance(n_out, int) and 0 <= n_out <= on.n_completed
    plain = complete_points(obs, cfg.replace(rim_correction=25.0, rim_model=rim_model,
                                             plausible_radius=0.0))
    assert plain.report["fit"]["implausible_predictions"] == 0

    def unit(x, res):
        d = x - res.report["centre"]
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    def gap(res):
        # the tenth of the completed points whose directions are nearest to observed ones
        # (the same directions with and without), and their distance to the observed points
        new = res.completed_points
        ang = cKDTree(unit(obs, res)).query(unit(new, res))[0]
        near = np.argsort(ang)[: new.shape[0] // 10]
        return cKDTree(obs).query(new[near])[0].mean()

    assert gap(on) < 0.8 * gap(off)
    # the directions are the same, only the radii moved
    u_off = off.completed_points - off.report["centre"]
    u_on = on.completed_points - on.report["centre"]
    cos = np.sum(u_off * u_on, 1) / np.linalg.norm(u_off, axis=1) / np.linalg.norm(u_on, axis=1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-9)


def test_two_runaway_restarts_do_not_carry_the_completion(monkeypatch):
    """Two of four restarts far out everywhere: the median of four would follow them
    half-way; plausible_radius leaves them out, and their spread keeps the confidence low."""
    from o3d_cpun.core.regressor import RadialRegressor

    real = RadialRegressor.predict_restarts

    def two_run_away(self, theta, phi):
        out = real(self, theta, phi)
        if out.shape[0] == 4:
            out[2:] *= 10.0
        return out

    monkeypatch.setattr(RadialRegressor, "predict_restarts", two_run_away)
    p, _ = shapes.sample_shape("ellipsoid", 8000, 0)
    obs = p[~shapes.cut_cap(p, [0.7, -0.5, 0.5], np.radians(35))]
    cfg = CompletionConfig(**{**FAST, "epochs": 40, "restarts": 4})
    on = complete_points(obs, cfg)
    off = complete_points(obs, cfg.replace(plausible_radius=0.0))
    r_obs = np.linalg.norm(obs - on.report["centre"], axis=1).max()

    def radii(res):
        return np.linalg.norm(res.completed_points - res.report["centre"], axis=1)

    assert on.n_completed > 50
    assert on.report["fit"]["implausible_predictions"] == on.n_completed
    assert off.report["fit"]["implausible_predictions"] == 0
    assert radii(on).max() <= cfg.plausible_radius * r_obs
    assert np.median(radii(off)) > 2.0 * np.median(radii(on))
    # the runaways still count in the spread, so these points get a low confidence
    assert np.median(on.confidence[on.completed_mask]) < 0.05


class _SphereModel:
    """Predicts a sphere of radius 2 everywhere (a model for the rim's residual tests);
    its r_scale_ is 2, so a residual spline that lost the units would be off by 2x."""

    config = CompletionConfig()
    r_scale_ = 2.0

    def predict(self, theta, phi):
        return np.full_like(theta, 2.0)

    def predict_with_spread(self, theta, phi):
        return self.predict(theta, phi), np.zeros_like(theta)


def test_spline_residuals_continue_a_trend_across_the_hole():
    """The residual r - 2 is 0.4 z + 0.2 x^2 (curved, and larger in the cap than anywhere
    on its rim): the spline through the band around the missing cap follows it into the
    middle, where the nearest residuals only give the rim's values; faded like those."""
    from o3d_cpun.core.rim import rim_correction, rim_neighbours, spline_residuals
    from o3d_cpun.core.spherical import unit_directions
    from o3d_cpun.core.spline import MIN_SUPPORT, support_mask

    d = np.random.default_rng(0).normal(size=(6000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    obs = d[d[:, 2] <= 0.8]                                  # a 37-degree cap is missing

    def resid(u):
        return 0.4 * u[:, 2] + 0.2 * u[:, 0] ** 2

    sph = to_spherical(obs * (2.0 + resid(obs))[:, None], centre=np.zeros(3))
    tg, pg = np.meshgrid(np.radians(np.arange(0.0, 37.0, 4.0)),
                         np.radians(np.arange(-180.0, 180.0, 20.0)))
    targets = unit_directions(tg.ravel(), pg.ravel())        # over the cap, as the cells'
    band = support_mask(unit_directions(sph.theta, sph.phi), targets, 8.0).sum()
    assert MIN_SUPPORT <= band < len(sph) // 10               # the band, not every point
    theta = np.radians(np.array([0.0, 10.0, 20.0, 30.0, 20.0]))  # pole to rim, two phis
    phi = np.radians(np.array([0.0, 0.0, 0.0, 0.0, 90.0]))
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


def test_a_residual_spline_that_cannot_be_fitted_falls_back_to_the_nearest(monkeypatch):
    from o3d_cpun.core import spline

    def fail(*args, **kwargs):
        raise np.linalg.LinAlgError("Singular matrix")

    p, _ = shapes.sample_shape("cuboid", 4000, 0)
    obs = p[~shapes.cut_cap(p, [0.7, -0.5, 0.5], np.radians(35))]
    cfg = CompletionConfig(**{**FAST, "epochs": 20})
    monkeypatch.setattr(spline, "fit_spline", fail)
    res = complete_points(obs, cfg)
    rep = res.report["fit"]["rim_correction"]
    assert rep["model"] == "nearest" and "Singular matrix" in rep["spline_error"]
    near = complete_points(obs, cfg.replace(rim_model="nearest"))
    np.testing.assert_array_equal(res.points, near.points)


def test_corrected_radius_keeps_the_model_cap():
    from o3d_cpun.core.rim import corrected_radius
    r = corrected_radius(np.array([1.0, 1.0, 1.0, 3.0]), np.array([5.0, -0.9, 0.2, 1.0]),
                         np.array([0.0, 0.0, 0.0, np.inf]), r_cap=4.0)
    np.testing.assert_allclose(r, [4.0, 0.5, 1.2, 3.0])


def test_rim_model_spline_moves_only_the_completed_radii():
    p, _ = shapes.sample_shape("cuboid", 8000, 0)
    obs = p[~shapes.cut_cap(p, [0.7, -0.5, 0.5], np.radians(35))]
    # counted on the model's surface (fill_surface="model"), so the directions are shared
    cfg = CompletionConfig(**{**FAST, "epochs": 40}, fill_surface="model")
    assert cfg.rim_model == "spline"                    # the default since 2026-12-14
    near = complete_points(obs, cfg.replace(rim_model="nearest"))
    spl = complete_points(obs, cfg)
    np.testing.assert_array_equal(spl.points[:obs.shape[0]], obs)
    assert spl.n_completed == near.n_completed > 50
    assert np.isfinite(spl.points).all() and np.isfinite(spl.confidence).all()
    assert spl.report["fit"]["rim_correction"]["model"] == "spline"
    assert near.report["fit"]["rim_correction"]["model"] == "nearest"
    u = [r.completed_points - r.report["centre"] for r in (near, spl)]
    cos = np.sum(u[0] * u[1], 1) / np.linalg.norm(u[0], axis=1) / np.linalg.norm(u[1], axis=1)
    np.testing.assert_allclose(cos, 1.0, atol=1e-9)
    assert not np.allclose(np.linalg.norm(u[0], axis=1), np.linalg.norm(u[1], axis=1))
    with pytest.raises(ConfigError):
        cfg.replace(rim_model="kriging")


@pytest.mark.parametrize("rim_model", ["spline", "nearest"])
def test_fill_surface_completed_counts_and_orients_on_the_surface_the_points_lie_on(rim_model):
    """fill_surface="completed": the new points lie on CompletedSurface (model + rim
    correction) and take its normals; its correction is the pipeline's own (same
    numbers as spline_residuals / rim_correction); directions and count may differ from
    "model", the originals do not."""
    from o3d_cpun.core import pose as pose_mod
    from o3d_cpun.core.generate import surface_frame
    from o3d_cpun.core.rim import (CompletedSurface, rim_correction, rim_neighbours,
                                   spline_residuals)
    from o3d_cpun.core.pipeline import frame_angles

    p, _ = shapes.sample_shape("cuboid", 8000, 0)
    cut = shapes.cut_cap(p, [0.7, -0.5, 0.5], np.radians(35))
    obs = p[~cut]
    cfg = CompletionConfig(**{**FAST, "epochs": 60}, rim_model=rim_model, pose="none")
    normals = np.tile([0.0, 0.0, 1.0], (obs.shape[0], 1))
    res = complete_points(obs, cfg.replace(fill_surface="completed"), normals=normals)
    assert CompletionConfig().fill_surface == "completed"      # the default since session 17
    base = complete_points(obs, cfg.replace(fill_surface="model"), normals=normals)
    np.testing.assert_array_equal(res.points[:obs.shape[0]], obs)
    assert res.n_completed > 50 and np.isfinite(res.points).all()
    assert res.report["fit"]["rim_correction"]["model"] == rim_model
    sph = frame_angles(res, obs)         # the working frame (pose="none": no rotation)
    surf = CompletedSurface(res.model, sph, pose_mod.missing_cell_samples(res.detection))
    s = frame_angles(res, res.completed_points)
    np.testing.assert_allclose(surf(s.theta, s.phi), s.r, rtol=1e-9, atol=1e-12)
    _, _, nrm = surface_frame(surf, s.theta, s.phi)
    np.testing.assert_allclose(res.normals[res.completed_mask], nrm, atol=1e-6)
    # the correction is the pipeline's "model" path's formula at the same directions
    nb_resid, nb_angle = rim_neighbours(res.model, sph, s.theta, s.phi)
    decay = np.radians(cfg.rim_correction)
    want = (spline_residuals(res.model, sph, pose_mod.missing_cell_samples(res.detection),
                             s.theta, s.phi, nb_angle[:, 0], decay) if rim_model == "spline"
            else rim_correction(nb_resid, nb_angle, decay))
    np.testing.assert_allclose(surf.correction(s.theta, s.phi), want, rtol=1e-9, atol=1e-12)
    assert base.n_completed > 50
