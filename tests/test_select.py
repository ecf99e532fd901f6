import numpy as np
import pytest

from o3d_cpun import CompletionConfig, RadialRegressor, complete_points
from o3d_cpun.core import shapes
from o3d_cpun.core.detect import detect_missing, make_grid
from o3d_cpun.core.select import (CANDIDATES, REFERENCE, choose, hidden_prediction,
                                  paired_margin, pseudo_hole)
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


def test_pseudo_hole_shift_leaves_observed_surface_between_it_and_the_hole():
    """``shift=2`` moves the copy by two of the hole's widths: it no longer touches the
    hole (as the default copy does), and it is about as large."""
    from scipy import ndimage
    obs, frac = _capped_sphere()
    s = to_spherical(obs)
    det = detect_missing(s.theta, s.phi, make_grid(len(s)), 0.35, 2)
    near, _ = pseudo_hole(det, s.theta, s.phi)
    far, how = pseudo_hole(det, s.theta, s.phi, shift=2.0)
    assert how == "shifted" and 0.5 * frac < far.mean() < 1.5 * frac

    def touches_hole(hidden):
        cells = np.zeros(det.missing.shape, dtype=bool)
        cells[det.grid.cell_of(s.theta[hidden], s.phi[hidden])] = True
        grown = ndimage.binary_dilation(np.pad(det.missing, ((0, 0), (1, 1)), mode="wrap"),
                                        np.ones((3, 3), dtype=bool))[:, 1:-1]
        return bool((cells & grown).any())

    assert touches_hole(near) and not touches_hole(far)


def test_auto_shift_chooses_the_pseudo_hole(monkeypatch):
    """``auto_shift`` is the ``shift`` of the pseudo-hole ``network="auto"`` scores on: the
    hidden points are the ones :func:`pseudo_hole` picks with it, and the report says so."""
    from o3d_cpun.core import select
    monkeypatch.setattr(select, "CANDIDATES", ("cpun", "sh"))    # two fits suffice here
    made = []

    def spy(*args, **kwargs):
        out = pseudo_hole(*args, **kwargs)
        made.append((kwargs.get("shift"), out[0]))
        return out

    monkeypatch.setattr(select, "pseudo_hole", spy)
    obs, _ = _capped_sphere(3000)
    s = to_spherical(obs)
    det = detect_missing(s.theta, s.phi, make_grid(len(s)), 0.35, 2)
    for shift in (1.0, 2.0):
        cfg = CompletionConfig(**FAST, network="auto", auto_shift=shift)
        _, sel = select.select_network(s.theta, s.phi, s.r, det, cfg)
        want, how = pseudo_hole(det, s.theta, s.phi, cfg.validation_fraction or 0.1,
                                shift=shift)
        assert made[-1][0] == shift and np.array_equal(made[-1][1], want)
        assert sel["auto_shift"] == shift and sel["pseudo_hole"] == how == "shifted"
        assert sel["hidden_points"] == int(want.sum())
    assert not np.array_equal(made[0][1], made[1][1])      # two different copies
    with pytest.raises(ConfigError, match="auto_shift"):
        CompletionConfig(auto_shift=0.5)                   # the copy would cover the hole


def test_pseudo_hole_shift_never_comes_round_to_the_hole():
    """A hole a quarter of the circle wide (a 50-degree cap: 6 of 22 columns) has room for
    a copy two widths away, not three: that copy would wrap round the circle onto the
    hole's other side, so the rim band is hidden instead."""
    p, _ = shapes.sphere(6000, seed=0)
    obs = p[~shapes.cut_cap(p, [1.0, 0.0, 0.0], np.radians(50))]
    s = to_spherical(obs)
    det = detect_missing(s.theta, s.phi, make_grid(len(s)), 0.35, 2)
    assert pseudo_hole(det, s.theta, s.phi, shift=2.0)[1] == "shifted"
    assert pseudo_hole(det, s.theta, s.phi, shift=3.0)[1] == "rim"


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
    res = complete_points(obs, CompletionConfig(**FAST, network="auto", auto_margin=0.0))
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


def test_auto_keeps_the_cpun_unless_another_is_clearly_better():
    """With a margin of 2 the report's margins explain the choice: a candidate that
    won must beat the CPUN by more than auto_margin standard errors, and be the best
    scored of those that do; the CPUN kept means none did."""
    obs, _ = _capped_sphere(4000, seed=2)
    cfg = CompletionConfig(**FAST, network="auto", auto_margin=2.0)
    sel = complete_points(obs, cfg).report["fit"]["selection"]
    z = sel["margins_se"]
    assert set(z) == set(CANDIDATES) - {REFERENCE} and sel["auto_margin"] == 2.0
    clear = [k for k, v in z.items() if v is not None and v < -2.0]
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
