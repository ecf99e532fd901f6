import numpy as np
import pytest

from o3d_cpun import CompletionConfig, RadialRegressor, complete_points
from o3d_cpun.core import shapes
from o3d_cpun.core.detect import detect_missing, make_grid
from o3d_cpun.core.select import CANDIDATES, hidden_prediction, pseudo_hole
from o3d_cpun.core.spherical import to_spherical
from o3d_cpun.errors import ConfigError

from .conftest import FAST


def _capped_sphere(n=6000, seed=0):
    p, _ = shapes.sphere(n, seed=seed)
    cut = shapes.cut_cap(p, [1.0, 0.0, 0.0], np.radians(30))
    return p[~cut], cut.mean()


def test_pseudo_hole_is_a_shifted_copy_on_observed_surface():
    obs, frac = _capped_sphere()
    s = to_spherical(obs)
    det = detect_missing(s.theta, s.phi, make_grid(len(s)), 0.35, 2)
    hidden, how = pseudo_hole(det, s.theta, s.phi)
    assert how == "shifted"
    # about the hole's area, taken from observed points only, beside the hole
    assert 0.5 * frac < hidden.mean() < 1.5 * frac
    i, j = det.grid.cell_of(s.theta[hidden], s.phi[hidden])
    assert not det.missing[i, j].any()


def test_candidates_are_scored_on_the_rim_corrected_prediction():
    """The pseudo-hole scores what the completion would produce: the model's radius moved
    by the rim correction from the points that stay visible, strongest next to them."""
    class Flat:                                       # fits r = 1 where the truth is 1.1
        r_max_ = 1.1                                  # the largest observed radius

        def predict(self, theta, phi):
            return np.ones(np.shape(theta))

        def predict_with_spread(self, theta, phi):
            spread = np.zeros(np.shape(theta))
            spread[:3] = np.inf                       # three capped predictions
            return self.predict(theta, phi), spread

    obs, _ = _capped_sphere()
    s = to_spherical(obs)
    det = detect_missing(s.theta, s.phi, make_grid(len(s)), 0.35, 2)
    hidden, _ = pseudo_hole(det, s.theta, s.phi)
    r = np.full(len(s), 1.1)
    off = hidden_prediction(Flat(), s.theta, s.phi, r, hidden, 0.0)
    np.testing.assert_array_equal(off, 1.0)
    on = hidden_prediction(Flat(), s.theta, s.phi, r, hidden, 25.0)
    np.testing.assert_array_equal(on[:3], 1.0)       # a capped prediction keeps its cap
    on = on[3:]
    assert np.all((on > 1.0) & (on <= 1.1 + 1e-12))
    assert np.mean((on - 1.1) ** 2) < np.mean((off - 1.1) ** 2)
    # nearer the visible points, the closer to their radius
    from scipy.spatial import cKDTree

    from o3d_cpun.core.spherical import unit_directions
    u = unit_directions(s.theta, s.phi)
    d = cKDTree(u[~hidden]).query(u[hidden])[0][3:]
    near, far = d < np.quantile(d, 0.25), d > np.quantile(d, 0.75)
    assert on[near].mean() > on[far].mean()


def test_pseudo_hole_falls_back_to_the_rim_for_a_band_all_around():
    p, _ = shapes.sphere(6000, seed=1)
    obs = p[np.abs(p[:, 2]) > 0.25]                 # an equatorial band removed
    s = to_spherical(obs)
    det = detect_missing(s.theta, s.phi, make_grid(len(s)), 0.35, 2)
    hidden, how = pseudo_hole(det, s.theta, s.phi, 0.1)
    assert how == "rim" and 0.1 <= hidden.mean() <= 0.5


def test_auto_scores_every_candidate_and_keeps_the_best():
    obs, _ = _capped_sphere(4000, seed=2)
    res = complete_points(obs, CompletionConfig(**FAST, network="auto"))
    sel = res.report["fit"]["selection"]
    assert set(sel["scores"]) == set(CANDIDATES) and sel["hidden_points"] > 0
    valid = {k: v for k, v in sel["scores"].items() if v is not None}
    assert sel["choice"] == min(valid, key=valid.get)
    assert res.model.config.network == sel["choice"] == res.report["fit"]["network"]
    assert res.model.n_fit_ == min(obs.shape[0], res.model.n_fit_)  # refitted on all points
    assert res.n_completed > 0 and np.isfinite(res.points).all()


def test_regressor_refuses_auto():
    with pytest.raises(ConfigError, match="network='auto'"):
        RadialRegressor(network="auto")
