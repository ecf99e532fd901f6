"""network="auto" (core/models/select.py): the pseudo-hole, the candidates' scores and the choice."""

import numpy as np
import pytest
from scipy import ndimage

from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.detect import detect_missing
from o3d_cpun.core.geometry.grid import make_grid
from o3d_cpun.core.models.select import (CANDIDATES, REFERENCE, choose, copy_step,
                                         hidden_prediction, paired_margin, pseudo_hole,
                                         visible_samples)
from o3d_cpun.core.geometry.spherical import to_spherical

from .conftest import QUICK


def _detected(angle_deg=30, n=6000, seed=0):
    p, _ = shapes.sphere(n, seed=seed)
    cut = shapes.cut_cap(p, [1.0, 0.0, 0.0], np.radians(angle_deg))
    s = to_spherical(p[~cut])
    return s, detect_missing(s.theta, s.phi, make_grid(len(s)), 0.35, 2), cut.mean()


def _touches_hole(det, s, hidden):
    cells = np.zeros(det.missing.shape, dtype=bool)
    cells[det.grid.cell_of(s.theta[hidden], s.phi[hidden])] = True
    grown = ndimage.binary_dilation(np.pad(det.missing, ((0, 0), (1, 1)), mode="wrap"),
                                    np.ones((3, 3), dtype=bool))[:, 1:-1]
    return bool((cells & grown).any())


def test_pseudo_hole_is_a_shifted_copy_on_observed_surface_beside_the_hole():
    s, det, frac = _detected()
    hidden, how = pseudo_hole(det, s.theta, s.phi)
    assert how == "shifted"
    # about the hole's area, taken from observed points only, touching the hole
    assert 0.5 * frac < hidden.mean() < 1.5 * frac
    i, j = det.grid.cell_of(s.theta[hidden], s.phi[hidden])
    assert not det.missing[i, j].any()
    assert _touches_hole(det, s, hidden)


def test_the_copy_moves_by_the_regions_width_while_there_is_room():
    assert copy_step(3, 22) == 3 and copy_step(0, 22) == 1
    assert copy_step(10, 22) == 10 and copy_step(11, 22) is None   # half the columns or more
    s, det, _ = _detected(50)                        # a 50-degree cap still has room
    assert pseudo_hole(det, s.theta, s.phi)[1] == "shifted"


def test_pseudo_hole_falls_back_to_the_rim_for_a_band_all_around():
    p, _ = shapes.sphere(6000, seed=1)
    s = to_spherical(p[np.abs(p[:, 2]) > 0.25])      # an equatorial band removed
    det = detect_missing(s.theta, s.phi, make_grid(len(s)), 0.35, 2)
    hidden, how = pseudo_hole(det, s.theta, s.phi, 0.1)
    assert how == "rim" and 0.1 <= hidden.mean() <= 0.5
    assert _touches_hole(det, s, hidden)


def test_visible_samples_are_the_points_not_hidden():
    s, det, _ = _detected()
    hidden, _ = pseudo_hole(det, s.theta, s.phi)
    v = visible_samples(s.theta, s.phi, s.r, ~hidden)
    assert len(v) == int((~hidden).sum())
    np.testing.assert_array_equal(v.r, s.r[~hidden])
    np.testing.assert_array_equal(v.index, np.flatnonzero(~hidden))


def test_candidates_are_scored_on_the_rim_corrected_prediction():
    """The pseudo-hole scores what the completion would produce: the model's radius moved
    by the rim correction from the points that stay visible, strongest next to them."""
    class Flat:                                       # fits r = 1 where the truth is 1.1
        config = CompletionConfig()
        r_max_ = 1.1                                  # the largest observed radius
        r_scale_ = 1.0

        def predict(self, theta, phi):
            return np.ones(np.shape(theta))

        def predict_with_spread(self, theta, phi):
            spread = np.zeros(np.shape(theta))
            spread[:3] = np.inf                       # three capped predictions
            return self.predict(theta, phi), spread

    s, det, _ = _detected()
    hidden, _ = pseudo_hole(det, s.theta, s.phi)
    r = np.full(len(s), 1.1)
    on = hidden_prediction(Flat(), s.theta, s.phi, r, hidden)
    assert on.shape == (int(hidden.sum()),)
    np.testing.assert_array_equal(on[:3], 1.0)       # a capped prediction keeps its cap
    on = on[3:]
    assert np.all((on > 1.0) & (on <= 1.1 + 1e-12))
    # nearer the visible points, the closer to their radius
    from scipy.spatial import cKDTree

    from o3d_cpun.core.geometry.spherical import unit_directions
    u = unit_directions(s.theta, s.phi)
    d = cKDTree(u[~hidden]).query(u[hidden])[0][3:]
    near, far = d < np.quantile(d, 0.25), d > np.quantile(d, 0.75)
    assert on[near].mean() > on[far].mean()


@pytest.fixture(scope="module")
def auto_result():
    p, _ = shapes.sphere(3000, seed=2)
    obs = p[~shapes.cut_cap(p, [1.0, 0.0, 0.0], np.radians(30))]
    res = complete_points(obs, CompletionConfig(**QUICK, network="auto"))
    return res, obs


def test_auto_scores_every_candidate_and_refits_the_choice_on_every_point(auto_result):
    res, obs = auto_result
    sel = res.report["fit"]["selection"]
    assert set(sel["scores"]) == set(CANDIDATES) and sel["hidden_points"] > 0
    assert sel["pseudo_hole"] == "shifted" and set(sel["seconds"]) == set(CANDIDATES)
    assert all(v is None or v >= 0 for v in sel["scores"].values())
    assert res.model.config.network == sel["choice"] == res.report["fit"]["network"]
    if sel["choice"] in ("cpun", "nn", "nn-l"):
        assert res.model.n_fit_ == min(obs.shape[0], QUICK["max_fit_points"])
    assert res.n_completed > 0 and np.isfinite(res.points).all()


def test_auto_keeps_the_cpun_unless_another_is_clearly_better(auto_result):
    """The report's margins explain the choice: a candidate that won must beat the CPUN
    by more than auto_margin standard errors, and be the best scored of those that do;
    the CPUN kept means none did."""
    res, _ = auto_result
    sel = res.report["fit"]["selection"]
    margin = CompletionConfig().auto_margin
    z = sel["margins_se"]
    assert set(z) == set(CANDIDATES) - {REFERENCE} and sel["auto_margin"] == margin
    clear = [k for k, v in z.items() if v is not None and v < -margin]
    if sel["choice"] == REFERENCE:
        assert not clear
    else:
        assert sel["choice"] in clear
        assert sel["scores"][sel["choice"]] == min(sel["scores"][k] for k in clear)


def test_paired_margin_counts_cells_not_points():
    """Two cells, one where the candidate is better by 2 and one where it is worse by 1,
    with many points each: the standard error is a cell-to-cell one, not the tiny one of
    2000 independent points."""
    ref = np.zeros(2000)
    err = np.r_[np.full(1000, -2.0), np.full(1000, 1.0)]
    cells = np.r_[np.zeros(1000, int), np.ones(1000, int)]
    mean, se = paired_margin(err, ref, cells)
    assert mean == pytest.approx(-0.5)
    # cells of 1000 with means -2 and 1 about -0.5: sqrt(2 * (1500^2 + 1500^2)) / 2000
    assert se == pytest.approx(np.sqrt(2 * 2 * 1500.0 ** 2) / 2000)
    assert abs(mean) / se < 1.0                     # not a clear difference
    assert paired_margin(err, ref, np.zeros(2000, int)) == (pytest.approx(-0.5), 0.0)
    assert paired_margin(np.zeros(0), np.zeros(0), np.zeros(0, int)) == (0.0, 0.0)


def test_choose_needs_a_clear_margin_over_the_reference():
    scores = {"cpun": 1.0, "nn": 0.9, "sh": 0.95, "spline": None}
    margins = {"nn": (-0.1, 0.08), "sh": (-0.05, 0.01)}   # nn: 1.25 SE, sh: 5 SE
    assert choose(scores, margins, 2.0) == "sh"            # the clear one, not the lowest
    assert choose(scores, margins, 0.0) == "nn"            # the lowest score wins
    assert choose(scores, margins, 6.0) == "cpun"          # none clear: the reference
    assert choose(scores, {"nn": (-0.1, 0.0)}, 2.0) == "cpun"  # one cell: no evidence
    assert choose({"cpun": None, "nn": 0.9, "sh": 0.8}, {}, 2.0) == "sh"
    assert choose({"cpun": None}, {}, 2.0) == "cpun"       # nothing scored
