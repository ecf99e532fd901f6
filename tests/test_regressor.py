import numpy as np
import pytest

import o3d_cpun
from o3d_cpun import CompletionConfig, CompletionError, RadialRegressor
from o3d_cpun.errors import ConfigError, InputError, NotFittedError, TooFewPointsError


def _data(n=400, seed=0):
    rng = np.random.default_rng(seed)
    th = rng.uniform(0.3, 2.8, n)
    ph = rng.uniform(-np.pi, np.pi, n)
    return th, ph, 1.0 + 0.2 * np.cos(th) + 0.1 * np.sin(ph)


def test_fit_returns_self_and_sets_fitted_attributes():
    th, ph, r = _data()
    m = RadialRegressor(epochs=60, restarts=2)
    assert m.fit(th, ph, r) is m
    assert m.loss_curve_.shape == (m.epochs_run_,)
    assert m.training_seconds_ > 0
    pred = m.predict(th, ph)
    assert pred.dtype == np.float64 and pred.shape == th.shape and np.isfinite(pred).all()
    assert m.train_mse_ < np.var(r)       # it learned something in 60 epochs


def test_unfitted_model_raises_a_clear_error():
    with pytest.raises(NotFittedError, match="not fitted"):
        RadialRegressor().predict(np.zeros(3), np.zeros(3))


@pytest.mark.parametrize("network", ["cpun", "nn", "nn-l"])
def test_same_seed_same_predictions(network):
    th, ph, r = _data()
    a = RadialRegressor(network=network, epochs=30, seed=5).fit(th, ph, r).predict(th, ph)
    b = RadialRegressor(network=network, epochs=30, seed=5).fit(th, ph, r).predict(th, ph)
    assert np.array_equal(a, b)


def test_different_seeds_different_initial_weights():
    th, ph, r = _data()
    a = RadialRegressor(epochs=1, seed=1, lr=1e-9).fit(th, ph, r)
    b = RadialRegressor(epochs=1, seed=2, lr=1e-9).fit(th, ph, r)
    assert not np.allclose(a.params_["W1r"].numpy(), b.params_["W1r"].numpy())


def test_fast_engine_matches_reference_engine_on_a_small_case():
    """Same initial weights, full batch, float64: the two engines are the same computation.

    Measured: losses agree to ~1e-12 relative after 40 epochs; 1e-6 leaves room for the
    different summation order of real-pair and complex arithmetic.
    """
    th, ph, r = _data(200)
    common = dict(epochs=40, seed=3, restarts=1)
    ref = RadialRegressor(engine="reference", **common).fit(th, ph, r)
    fast = RadialRegressor(engine="fast", precision="float64", validation_fraction=0.0,
                           **common).fit(th, ph, r)
    assert ref.loss_curve_[-1] == pytest.approx(fast.loss_curve_[-1], rel=1e-6)
    assert np.allclose(ref.predict(th, ph), fast.predict(th, ph), rtol=1e-6)


def test_exponent_l1_is_the_same_objective_in_both_engines_and_shrinks_the_exponents():
    import torch
    from o3d_cpun.core.train import exponent_penalty
    W2 = torch.complex(torch.tensor([[[1.0, -2.0]]]), torch.tensor([[[0.5, 0.0]]]))
    assert exponent_penalty(W2).tolist() == [3.5]
    th, ph, r = _data(200)
    common = dict(epochs=40, seed=3, restarts=1, exponent_l1=1e-3, bending=0.0)
    ref = RadialRegressor(engine="reference", **common).fit(th, ph, r)
    fast = RadialRegressor(engine="fast", precision="float64", validation_fraction=0.0,
                           **common).fit(th, ph, r)
    assert ref.loss_curve_[-1] == pytest.approx(fast.loss_curve_[-1], rel=1e-6)
    assert np.allclose(ref.predict(th, ph), fast.predict(th, ph), rtol=1e-6)
    plain = RadialRegressor(engine="fast", precision="float64", validation_fraction=0.0,
                            **{**common, "exponent_l1": 0.0}).fit(th, ph, r)
    size = lambda m: float(m.params_["W2r"].abs().sum() + m.params_["W2i"].abs().sum())  # noqa: E731
    assert size(fast) < 0.9 * size(plain)


def test_clear_frames_keep_the_hole_off_each_frames_poles_and_seam():
    from o3d_cpun import InputError
    from o3d_cpun.core.pose import SAFE_DEG, seam_clearance
    from o3d_cpun.core.regressor import CLEAR_POOL, clear_frames, restart_frames
    from o3d_cpun.core.spherical import unit_directions
    rng = np.random.default_rng(0)
    # a large hole on the +x side (large, so that few frames reach the clearance cap)
    dirs = unit_directions(rng.uniform(0.5, 2.6, 400), rng.uniform(-1.3, 1.3, 400))
    f = clear_frames(4, dirs)
    assert f.shape == (4, 3, 3) and np.array_equal(f[0], np.eye(3))
    pool = restart_frames(CLEAR_POOL + 1)[1:]
    scores = np.array([np.mean(np.minimum(np.degrees(seam_clearance(dirs @ m.T)), SAFE_DEG))
                       for m in pool])
    assert np.unique(scores).size == scores.size          # no ties: the order is the test
    best = np.argsort(-scores)[:3]
    np.testing.assert_array_equal(f[1:], pool[best])
    # frames applied as frame_inputs applies them: u @ f.T; the transposes score worse
    assert scores[best].min() > np.median(scores)
    assert any(not np.allclose(a, b) for a, b in zip(f[1:], restart_frames(4)[1:]))
    assert np.array_equal(clear_frames(4, np.zeros((0, 3))), restart_frames(4))
    # the regressor takes the frames it is given, and checks their shape
    th, ph, r = _data()
    m = RadialRegressor(epochs=5, restarts=4).fit(th, ph, r, frames=f)
    assert np.array_equal(m.frames_, f)
    with pytest.raises(InputError):
        RadialRegressor(epochs=5, restarts=3).fit(th, ph, r, frames=f)
    with pytest.raises(InputError):                       # the first must be the identity
        RadialRegressor(epochs=5, restarts=4).fit(th, ph, r, frames=f[::-1])


def test_pipeline_passes_clear_frames_for_the_detected_hole():
    from o3d_cpun import CompletionConfig, complete_points
    from o3d_cpun.core import pose, shapes
    from o3d_cpun.core.regressor import clear_frames
    p, _ = shapes.sphere(4000, seed=1)
    cut = shapes.cut_cap(p, [0.8, 0.5, 0.3], np.radians(35))
    res = complete_points(p[~cut], CompletionConfig(epochs=20, restarts=3,
                                                     restart_frames="clear"))
    from o3d_cpun.core.regressor import restart_frames
    np.testing.assert_array_equal(res.model.frames_,
                                  clear_frames(3, pose.missing_directions(res.detection)))
    assert not np.array_equal(res.model.frames_, restart_frames(3))   # really chosen


def test_restart_frames_are_fixed_rotations_and_predictions_do_not_depend_on_the_chunk():
    from o3d_cpun.core.regressor import frame_inputs, restart_frames, scale_inputs
    f = restart_frames(5)
    assert np.array_equal(f[0], np.eye(3)) and np.array_equal(restart_frames(3), f[:3])
    assert np.allclose(f @ f.transpose(0, 2, 1), np.eye(3)) and np.allclose(np.linalg.det(f), 1)
    th, ph, r = _data()
    x = frame_inputs(th, ph, f)
    assert x.shape == (5, 400, 2) and np.array_equal(x[0], scale_inputs(th, ph))
    # frame k sees the direction turned by f[k]
    from o3d_cpun.core.spherical import unit_directions
    u = unit_directions(x[2, :, 0] * np.pi, x[2, :, 1] * np.pi)
    assert np.allclose(u, unit_directions(th, ph) @ f[2].T)
    m = RadialRegressor(epochs=30, restarts=3).fit(th, ph, r)
    assert m.frames_.shape == (3, 3, 3)
    assert RadialRegressor(epochs=30, restarts=3, restart_frames="same").fit(
        th, ph, r).frames_ is None
    # "all_rotated": the next fixed rotations instead of the identity, restart 0 included
    a = RadialRegressor(epochs=30, restarts=3, restart_frames="all_rotated").fit(th, ph, r)
    np.testing.assert_array_equal(a.frames_, restart_frames(4)[1:])
    xa = frame_inputs(th, ph, a.frames_)
    np.testing.assert_array_equal(xa, frame_inputs(th, ph, restart_frames(4))[1:])
    assert not np.allclose(xa[0], scale_inputs(th, ph))
    from o3d_cpun.core.train import forward_r
    import torch
    by_hand = forward_r("cpun", a.params_, torch.as_tensor(xa, dtype=a.dtype_))
    assert np.allclose(a.predict_restarts(th, ph), by_hand.double().numpy() * a.r_scale_)
    whole = m.predict_restarts(th, ph)
    chunked = RadialRegressor(m.config.replace(prediction_chunk=7))
    chunked.__dict__.update({k: v for k, v in m.__dict__.items() if k != "config"})
    assert np.allclose(chunked.predict_restarts(th, ph), whole, rtol=1e-6)


@pytest.mark.parametrize("network", ["cpun", "nn"])
def test_direction_inputs_are_unit_vectors_in_each_frame_and_have_no_seam(network):
    from o3d_cpun.core.regressor import frame_inputs, restart_frames, scale_inputs
    from o3d_cpun.core.spherical import unit_directions
    from o3d_cpun.core.train import forward_r
    import torch
    th, ph, r = _data()
    f = restart_frames(3)
    x = frame_inputs(th, ph, f, 2.0, "directions")
    assert x.shape == (3, 400, 3)
    assert np.allclose(x[0], 2.0 * unit_directions(th, ph))
    assert np.array_equal(x[0], scale_inputs(th, ph, 2.0, "directions"))
    assert np.allclose(x[2], 2.0 * unit_directions(th, ph) @ f[2].T)   # as the angles' frames
    m = RadialRegressor(network=network, epochs=30, restarts=3, inputs="directions",
                        precision="float64").fit(th, ph, r)
    assert m.inputs_ == "directions" and m.params_["W1r" if network == "cpun" else
                                                   "W1"].shape[-1] == 3
    xt = torch.as_tensor(frame_inputs(th, ph, m.frames_, 1.0, "directions"))
    by_hand = forward_r(network, m.params_, xt).numpy() * m.r_scale_
    assert np.allclose(m.predict_restarts(th, ph), by_hand)
    # phi = -pi and pi are one direction, so one prediction (the angles are two inputs)
    t = np.linspace(0.4, 2.7, 9)
    seam = m.predict_restarts(t, np.full(9, np.pi)), m.predict_restarts(t, np.full(9, -np.pi))
    assert np.allclose(*seam, rtol=1e-9, atol=1e-12)
    angles = RadialRegressor(network=network, epochs=30, restarts=3,
                             precision="float64").fit(th, ph, r)
    assert not np.allclose(angles.predict_restarts(t, np.full(9, np.pi)),
                           angles.predict_restarts(t, np.full(9, -np.pi)), rtol=1e-6)
    with pytest.raises(ConfigError, match="inputs"):
        CompletionConfig(inputs="cartesian")


def test_periodic_inputs_keep_theta_and_wrap_phi_in_every_frame():
    from o3d_cpun.core.regressor import frame_inputs, restart_frames, scale_inputs
    from o3d_cpun.core.spherical import to_spherical, unit_directions
    th, ph, r = _data()
    f = restart_frames(3)
    x = frame_inputs(th, ph, f, 1.0, "periodic")
    assert x.shape == (3, 400, 3)
    assert np.array_equal(x[0], scale_inputs(th, ph, 1.0, "periodic"))
    assert np.allclose(x[0], np.stack([th / np.pi, np.cos(ph), np.sin(ph)], axis=1))
    s2 = to_spherical(unit_directions(th, ph) @ f[2].T, centre=np.zeros(3))   # frame 2
    assert np.allclose(x[2], np.stack([s2.theta / np.pi, np.cos(s2.phi), np.sin(s2.phi)], 1))
    assert np.allclose(scale_inputs(th, ph, 2.0, "periodic"), 2.0 * x[0])
    m = RadialRegressor(epochs=30, restarts=2, inputs="periodic",
                        precision="float64").fit(th, ph, r)
    t = np.linspace(0.4, 2.7, 9)
    assert np.allclose(m.predict_restarts(t, np.full(9, np.pi)),
                       m.predict_restarts(t, np.full(9, -np.pi)), rtol=1e-9, atol=1e-12)


def test_per_restart_subsamples_keep_restart_zero_and_change_the_others(monkeypatch):
    from o3d_cpun.core import regressor as reg
    th, ph, r = _data(n=600)
    seen = []
    real = reg.RadialRegressor._train_with_retries

    def spy(self, xt, yt, xv, yv, dtype, progress, bend=None):
        seen.append((xt.clone(), yt.clone(), xv.clone(), yv.clone()))
        return real(self, xt, yt, xv, yv, dtype, progress, bend)

    monkeypatch.setattr(reg.RadialRegressor, "_train_with_retries", spy)
    kw = dict(epochs=20, restarts=3, max_fit_points=200, precision="float64")
    shared = RadialRegressor(**kw).fit(th, ph, r)
    bagged = RadialRegressor(**kw, fit_sample="per_restart").fit(th, ph, r)
    (xs, ys, xvs, yvs), (xb, yb, xvb, yvb) = seen
    from torch import equal as torch_equal
    assert yb.shape == (3, 180) and yvb.shape == (3, 20) and xb.shape == (3, 180, 2)
    assert torch_equal(xb[0], xs[0]) and torch_equal(yb[0], ys)       # restart 0: the same
    assert torch_equal(xvb[0], xvs[0]) and torch_equal(yvb[0], yvs)
    assert not torch_equal(yb[1], ys) and not torch_equal(yb[2], yb[1])
    assert np.isclose(bagged.restart_scores_[0], shared.restart_scores_[0])
    # every restart's points are observed points, seen in that restart's frame
    from o3d_cpun.core.regressor import frame_inputs
    full = frame_inputs(th, ph, bagged.frames_)[2]
    rows = {tuple(np.round(v, 12)) for v in full}
    assert all(tuple(np.round(v, 12)) in rows for v in xb[2].numpy())
    # with no more points than max_fit_points there is nothing to draw: the same fit
    few = dict(kw, max_fit_points=600)
    a = RadialRegressor(**few).fit(th, ph, r).predict(th, ph)
    b = RadialRegressor(**few, fit_sample="per_restart").fit(th, ph, r).predict(th, ph)
    np.testing.assert_array_equal(a, b)


def test_median_leaves_out_restarts_that_run_away_together_but_the_spread_keeps_them():
    from o3d_cpun.core.regressor import R_CAP_FACTOR
    th, ph, r = _data()
    m = RadialRegressor(epochs=10, restarts=4).fit(th, ph, r)
    m.restart_scores_ = np.ones(4)                          # all four selected
    m.r_max_ = 2.0
    hi = m.config.plausible_radius * m.r_max_
    cols = np.array([[1.0, 1.1, hi + 5, hi + 7],            # two run away together
                     [hi + 1, hi + 2, hi + 3, hi + 4],      # all of them: the plain median
                     [1.0, 2.0, 1.5, 1.2],                  # none
                     [1.0, np.nan, hi + 1, np.inf]]).T      # non-finite and wild
    pred, spread = m._combine(cols)
    assert pred[0] == pytest.approx(1.05)                   # not (1.1 + hi + 5) / 2
    cap = R_CAP_FACTOR * m.r_max_                           # 8: hi + 7 counts as 8
    assert spread[0] == pytest.approx(np.std(np.minimum(cols[:, 0], cap)))  # still seen
    assert pred[1] == pytest.approx(min(hi + 2.5, R_CAP_FACTOR * m.r_max_))
    assert pred[2] == pytest.approx(1.35) and spread[2] == pytest.approx(np.std(cols[:, 2]))
    assert pred[3] == pytest.approx(1.0)
    # the spread counts the overflowing restarts at the cap: NaN and inf disagree most
    assert spread[3] == pytest.approx(np.std([1.0, cap, hi + 1, cap]))
    assert np.isfinite(pred).all()
    assert m.n_implausible_ == 2                            # columns 0 and 3
    over = np.array([[1.0], [1.2], [20.0], [-np.inf]])      # above the cap; -inf overflowed
    assert m._combine(over)[1][0] == pytest.approx(np.std([1.0, 1.2, cap, cap]))
    # no selected restart finite: the prediction comes from an unselected one, and the
    # spread is inf (nothing agrees), not the 0 of four values all counted at the cap
    m.restart_scores_ = np.array([1.0, 1.0, 1.0, 1e3])      # restart 3 not selected
    assert m.selected_restarts_().tolist() == [0, 1, 2]
    pred_u, spread_u = m._combine(np.array([[np.nan], [np.inf], [np.nan], [1.3]]))
    assert pred_u[0] == pytest.approx(1.3) and spread_u[0] == np.inf
    m.restart_scores_ = np.ones(4)
    # 0 turns it off: the plain median of the finite values
    off = RadialRegressor(m.config.replace(plausible_radius=0.0))
    off.__dict__.update({k: v for k, v in m.__dict__.items() if k != "config"})
    pred_off, spread_off = off._combine(cols)
    assert pred_off[0] == pytest.approx(np.median(cols[:, 0]))
    np.testing.assert_array_equal(spread_off, spread)
    assert off.n_implausible_ == 0
    for bad in (0.5, -1.0, 101.0):
        with pytest.raises(ConfigError, match="plausible_radius"):
            CompletionConfig(plausible_radius=bad)


def test_input_scale_multiplies_the_network_inputs_at_fit_and_predict():
    from o3d_cpun.core.regressor import frame_inputs, restart_frames, scale_inputs
    from o3d_cpun.core.train import forward_r
    import torch
    th, ph, r = _data()
    assert np.allclose(scale_inputs(th, ph, np.pi), np.stack([th, ph], axis=1))
    f = restart_frames(3)
    assert np.allclose(frame_inputs(th, ph, f, 2.0), 2.0 * frame_inputs(th, ph, f))
    m = RadialRegressor(epochs=30, restarts=3, input_scale=np.pi, precision="float64",
                        validation_fraction=0.0).fit(th, ph, r)
    assert m.input_scale_ == pytest.approx(np.pi)
    x = torch.as_tensor(frame_inputs(th, ph, m.frames_, np.pi))
    by_hand = forward_r("cpun", m.params_, x).numpy() * m.r_scale_
    assert np.allclose(m.predict_restarts(th, ph), by_hand)
    # the fit trained on the scaled inputs: its recorded loss (all points, no hold-out) is
    # the loss of its weights on them, not on the unscaled ones
    from o3d_cpun.core.train import network_loss
    y = torch.as_tensor(r / m.r_scale_)
    on = lambda xx: network_loss("cpun", m.params_, torch.as_tensor(xx), y).numpy()  # noqa: E731
    assert np.allclose(m.restart_scores_, on(frame_inputs(th, ph, m.frames_, np.pi)))
    assert not np.allclose(m.restart_scores_, on(frame_inputs(th, ph, m.frames_)))
    plain = RadialRegressor(epochs=30, restarts=3, precision="float64").fit(th, ph, r)
    assert not np.allclose(plain.predict(th, ph), m.predict(th, ph))
    with pytest.raises(ConfigError, match="input_scale"):
        CompletionConfig(input_scale=0.0)


def test_benchmark_set_overrides_take_the_field_types():
    from benchmarks.protocol import parse_set
    assert parse_set(["input_scale=3.14159", "restarts=8", "combine=best", "lr=0.1"]) == {
        "input_scale": 3.14159, "restarts": 8, "combine": "best", "lr": 0.1}
    got = parse_set(["strict=true", "layers=20,240", "completed_color=1,0.5,0", "lr=none",
                     "strict=Off"])
    assert got == {"strict": False, "layers": (20, 240), "completed_color": (1.0, 0.5, 0.0),
                   "lr": None}
    assert CompletionConfig(**got).layers == (20, 240)
    with pytest.raises(ConfigError, match="FIELD=VALUE"):
        parse_set(["restarts"])
    with pytest.raises(ConfigError, match="true or false"):
        parse_set(["strict=maybe"])
    with pytest.raises(ConfigError, match="comma-separated"):
        parse_set(["layers=20,x"])
    with pytest.raises(ConfigError, match="a number"):
        parse_set(["epochs=many"])


def test_cpun_extrapolates_a_power_law_at_least_5_times_better_than_nn():
    """r = 0.5 theta^2.5 on theta in [0.4, 1.6], evaluated on [1.6, 2.4] (ref. [12]).

    Measured with benchmarks/power_law.py (1500 epochs, 4 restarts, seeds 0-2): mean
    extrapolation MSE CPUN 0.016 vs NN 0.84 (53x); asserted with margin at 5x. The
    claim is the paper's networks' (bending=0, power_law.py's default): the library's
    default penalty flattens the law beyond the data (docs/BENCHMARKS.md).
    """
    from benchmarks.power_law import extrapolation_mse
    cpun = np.mean([extrapolation_mse("cpun", 1500, 4, s) for s in (0, 1, 2)])
    nn = np.mean([extrapolation_mse("nn", 1500, 4, s) for s in (0, 1, 2)])
    assert nn / cpun >= 5.0, (cpun, nn)


@pytest.mark.parametrize("args, err, match", [
    ((np.zeros(5), np.zeros(4), np.ones(5)), InputError, "different lengths"),
    ((np.array([0.1, np.nan] * 40), np.zeros(80), np.ones(80)), InputError, "NaN or infinite"),
    ((np.zeros(80), np.array([np.inf] * 80), np.ones(80)), InputError, "phi has 80 NaN"),
    ((np.zeros(10), np.zeros(10), np.ones(10)), TooFewPointsError, "10 point.*min_points=50"),
    ((np.zeros((3, 2)), np.zeros(3), np.ones(3)), InputError, "1-D array"),
])
def test_bad_input_gives_typed_errors(args, err, match):
    with pytest.raises(err, match=match) as e:
        RadialRegressor(epochs=2).fit(*args)
    assert isinstance(e.value, CompletionError)


@pytest.mark.parametrize("kw, match", [
    ({"network": "relu"}, r"network = 'relu'.*one of 'cpun', 'nn', 'nn-l'"),
    ({"epochs": 0}, r"epochs = 0 .*\[1, 1000000\]"),
    ({"lr": -1.0}, r"lr = -1.0.*\(0.0, 10.0\]"),
    ({"density_threshold": 150.0}, r"density_threshold = 150.0"),
    ({"completed_color": (2, 0, 0)}, r"completed_color.*three numbers in \[0, 1\]"),
    ({"layers": (10,)}, r"layers.*two positive integers"),
    ({"epochs": 2.5}, r"epochs = 2.5 is invalid \(not an integer\)"),
    ({"strict": "yes"}, r"strict = 'yes' is invalid \(not a bool\)"),
])
def test_invalid_config_values_name_the_field_and_the_range(kw, match):
    with pytest.raises(ConfigError, match=match):
        CompletionConfig(**kw)


def test_config_is_frozen_and_replace_validates():
    c = CompletionConfig()
    with pytest.raises(Exception):
        c.epochs = 3  # type: ignore[misc]
    assert c.replace(epochs=3).epochs == 3
    with pytest.raises(ConfigError, match="unknown parameter"):
        c.replace(epoch=3)
    mapped = CompletionConfig.from_mapping({"completed_color": [1, 0, 0]})
    assert mapped.completed_color == (1, 0, 0)


def test_top_level_exports():
    assert issubclass(o3d_cpun.CompletionError, Exception)
    assert issubclass(ConfigError, ValueError)
    for name in o3d_cpun.__all__:
        assert hasattr(o3d_cpun, name)


def test_checkpoint_after_delays_checkpoints_and_early_stopping():
    th, ph, r = _data()
    m = RadialRegressor(epochs=200, restarts=2, patience=10, checkpoint_after=50.0).fit(th, ph, r)
    assert m.epochs_run_ >= 100
    last = RadialRegressor(epochs=60, restarts=2, checkpoint="last").fit(th, ph, r)
    assert last.epochs_run_ == 60


def test_auto_validation_is_random_for_networks_and_rim_for_harmonics():
    # half the directions observed, so a rim band exists
    th, ph, r = _data(800)
    keep = ph < 0.5
    th, ph, r = th[keep], ph[keep], r[keep]
    assert CompletionConfig().validation == "auto"
    cpun = RadialRegressor(epochs=20, restarts=1).fit(th, ph, r)
    assert cpun.validation_mode == "random" and cpun.validation_kind_ == "random"
    sh = RadialRegressor(network="sh", sh_max_degree=4).fit(th, ph, r)
    assert sh.validation_mode == "rim" and sh.validation_kind_ == "rim"
    rim = RadialRegressor(epochs=20, restarts=1, validation="rim").fit(th, ph, r)
    assert rim.validation_kind_ == "rim"
    # the hold-out decides what the restarts are ranked on: different held-out sets here
    assert not np.array_equal(cpun.predict(th, ph), rim.predict(th, ph))


def test_table1_fits_take_overrides_and_its_command_line_refuses_protocol_fields(monkeypatch):
    import sys
    from benchmarks import table1
    seen = []

    phis, predicted = [], []

    class Recording(table1.RadialRegressor):
        def __init__(self, cfg):
            seen.append(cfg)
            super().__init__(cfg)

        def fit(self, theta, phi, r, **kw):
            phis.append(np.asarray(phi))
            return super().fit(theta, phi, r, **kw)

        def predict(self, theta, phi):
            predicted.append(np.asarray(phi))
            return super().predict(theta, phi)

    monkeypatch.setattr(table1, "RadialRegressor", Recording)
    out = table1.run_one("cone", "cpun", 0, "azimuth", 20, "fast",
                         overrides={"input_scale": np.pi, "exponent_l1": 3e-4, "restarts": 2,
                                    "lr": 0.005})
    assert all(np.isfinite(out[k]) and out[k] > 0 for k in ("interp", "extrap", "total"))
    cfg = seen[0]
    assert (cfg.input_scale, cfg.exponent_l1, cfg.restarts, cfg.lr) == (np.pi, 3e-4, 2, 0.005)
    assert cfg.restart_frames == "same" and cfg.epochs == 20
    table1.run_one("cone", "nn", 0, "azimuth", 5, "fast", overrides={"restarts": 2},
                   frames="rotated")
    assert seen[-1].restart_frames == "rotated" and seen[-1].network == "nn"
    # --phi-offset: the same training points, phi turned about z and wrapped to (-pi, pi]
    table1.run_one("ellipsoid", "nn", 0, "azimuth", 5, "fast", overrides={"restarts": 2},
                   phi_offset=np.pi)
    train, extrap = table1.split_case("ellipsoid", 0, "azimuth")
    # the fit and the extrapolation loss (the last prediction) both see phi turned
    for got, part in ((phis[-1], train), (predicted[-1], extrap)):
        turned = part["phi"] + np.pi
        np.testing.assert_allclose(np.cos(got), np.cos(turned), atol=1e-9)
        np.testing.assert_allclose(np.sin(got), np.sin(turned), atol=1e-9)
        assert got.min() > -np.pi and got.max() <= np.pi
    monkeypatch.setattr(sys, "argv", ["table1.py", "--set", "lr=0.1"])
    with pytest.raises(SystemExit) as e:
        table1.main()
    assert e.value.code == 2


def test_table1_paper_training_is_the_reference_engine_on_the_fast_one(monkeypatch, capsys):
    """--paper-training's settings make the fast engine train as the reference engine does
    (full batch, one run, no hold-out): in float64 the same predictions; and the flag
    refuses a --set of the fields it fixes."""
    import sys
    from benchmarks import table1
    train, _ = table1.split_case("cone", 0, "azimuth", n=400)
    kw = dict(network="cpun", epochs=30, seed=3, lr=0.01,
              input_scale=table1.PAPER_TRAINING["input_scale"],
              bending=table1.PAPER_TRAINING["bending"])
    fast = RadialRegressor(engine="fast", precision="float64",
                           **{**table1.PAPER_TRAINING, **kw}).fit(
        train["theta"], train["phi"], train["r"])
    ref = RadialRegressor(engine="reference", **kw).fit(train["theta"], train["phi"],
                                                        train["r"])
    assert fast.n_fit_ == ref.n_fit_ == train["r"].size and fast.validation_kind_ == "none"
    np.testing.assert_allclose(fast.predict(train["theta"], train["phi"]),
                               ref.predict(train["theta"], train["phi"]), rtol=1e-7)
    calls = []
    monkeypatch.setattr(table1, "run_one", lambda *a, **k: calls.append((a, k)) or
                        {"interp": 1.0, "extrap": 1.0, "total": 1.0, "seconds": 0.0})
    monkeypatch.setattr(sys, "argv", ["table1.py", "--paper-training", "--shapes", "cone",
                                      "--networks", "nn", "--runs", "1"])
    table1.main()
    assert calls[0][0][7] == table1.PAPER_TRAINING
    for extra, said in ((["--set", "restarts=4"], "fixes"),
                        (["--validation", "rim"], "leaves no hold-out"),
                        (["--frames", "rotated"], "leaves no hold-out")):
        monkeypatch.setattr(sys, "argv", ["table1.py", "--paper-training", *extra])
        with pytest.raises(SystemExit) as e:
            table1.main()
        err = capsys.readouterr().err
        assert e.value.code == 2 and "--paper-training" in err and said in err


def test_fig4_paper_training_refuses_other_recipes(monkeypatch, capsys):
    """figures.py --paper-training trains every network one way: a --cpun-set or a
    --validation beside it is refused before any fit."""
    import sys
    from benchmarks import figures
    for extra in (["--cpun-set", "lr=0.1"], ["--validation", "rim"]):
        monkeypatch.setattr(sys, "argv", ["figures.py", "--paper-training", *extra])
        with pytest.raises(SystemExit) as e:
            figures.main()
        assert e.value.code == 2 and "fixes the training" in capsys.readouterr().err


def test_fig4_set_refuses_the_protocols_fields(monkeypatch, capsys):
    """figures.py --set and --cpun-set change the recipe, never the protocol's learning
    rate, epochs or seed (its own options, as table1.py fixes them); refused before any
    fit."""
    import sys
    from benchmarks import figures
    for extra, field in ((["--set", "lr=0.1"], "lr"), (["--cpun-set", "epochs=3"], "epochs"),
                         (["--set", "bending=0", "seed=4"], "seed")):
        monkeypatch.setattr(sys, "argv", ["figures.py", *extra])
        with pytest.raises(SystemExit) as e:
            figures.main()
        err = capsys.readouterr().err
        assert e.value.code == 2 and "may not change" in err and repr(field) in err


def _stencil_penalty(model, th, ph):
    """The bending penalty of a fitted model at ``th, ph`` (five blocks, as the stencil)."""
    r = model.predict(th, ph) / model.r_scale_
    r5 = r.reshape(5, -1)
    d1 = r5[1] + r5[2] - 2 * r5[0]
    d2 = r5[3] + r5[4] - 2 * r5[0]
    return float(np.mean(d1 * d1 + d2 * d2))


@pytest.mark.parametrize("network", ["cpun", "nn"])
def test_bending_gradient_is_autograds_and_the_same_in_both_engines(network):
    """The CPUN's hand-derived gradient with the stencil riding along equals autograd's
    of CMSE + weight * penalty, with shared and with per-restart inputs; the reference
    engine trains the same objective as the fast one."""
    import torch
    from o3d_cpun.core import product_units as pu
    from o3d_cpun.core.train import bending_penalty
    g = torch.Generator().manual_seed(0)
    R, N, M = 3, 40, 6
    for per_restart in (False, True):
        p = pu.init_params(g, R, 2, 10, 12)
        x = torch.rand(R, N, 2, dtype=torch.float64) if per_restart else \
            torch.rand(N, 2, dtype=torch.float64)
        xb = torch.rand(5 * M, 2, dtype=torch.float64)
        y = torch.rand(N, dtype=torch.float64) + 0.5
        loss, grads = pu.loss_and_grad_pairs(p, x, y, (xb, 0.37))
        q = {k: v.clone().requires_grad_(True) for k, v in p.items()}
        o_r, o_i = pu.forward_pairs(q, x)
        (pu.cmse(y, o_r, o_i) + 0.37 * bending_penalty("cpun", q, xb)).sum().backward()
        assert torch.allclose(loss, pu.cmse(y, o_r, o_i).detach(), rtol=1e-12, atol=0)
        for k in p:
            assert torch.allclose(grads[k], q[k].grad, rtol=1e-10, atol=1e-13), k
    th, ph, r = _data(200)
    common = dict(network=network, epochs=40, seed=3, restarts=1, bending=1e-2,
                  bending_region="all", bending_points=32)
    ref = RadialRegressor(engine="reference", **common).fit(th, ph, r)
    fast = RadialRegressor(engine="fast", precision="float64", validation_fraction=0.0,
                           **common).fit(th, ph, r)
    assert ref.bending_points_ == fast.bending_points_ == 32
    assert np.allclose(ref.predict(th, ph), fast.predict(th, ph), rtol=1e-6)
    plain = RadialRegressor(engine="fast", precision="float64", validation_fraction=0.0,
                            **{**common, "bending": 0.0}).fit(th, ph, r)
    assert plain.bending_points_ == 0
    assert not np.allclose(plain.predict(th, ph), fast.predict(th, ph), rtol=1e-6)


def test_bending_stencil_lies_in_the_empty_directions_and_steps_as_configured():
    from o3d_cpun.core.regressor import bending_stencil
    from o3d_cpun.core.spherical import unit_directions
    rng = np.random.default_rng(1)
    u = rng.standard_normal((20000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    keep = u[:, 2] < np.cos(np.radians(40))                  # a 40-degree cap is empty
    th = np.arccos(u[keep, 2])
    ph = np.arctan2(u[keep, 1], u[keep, 0])
    cfg = CompletionConfig(bending=1e-3, bending_points=200, bending_gap=3.0, bending_step=2.0)
    st_th, st_ph = bending_stencil(th, ph, cfg)
    v = unit_directions(st_th, st_ph).reshape(5, 200, 3)
    centres = v[0]
    # every centre is more than 3 degrees from every observed direction, so in the cap
    nearest = np.degrees(np.arccos(np.clip((centres @ u[keep].T).max(axis=1), -1, 1)))
    assert nearest.min() > 3.0 and np.degrees(np.arccos(centres[:, 2])).max() < 40.0
    # the neighbours: 2 degrees away (atan of the step), in two perpendicular directions
    for j in range(1, 5):
        ang = np.degrees(np.arccos(np.clip(np.sum(v[j] * centres, axis=1), -1, 1)))
        assert np.allclose(ang, np.degrees(np.arctan(np.radians(2.0))), atol=1e-6)
    t1 = v[1] - v[2]
    t2 = v[3] - v[4]
    assert np.abs(np.sum(t1 * t2, axis=1)).max() < 1e-9
    # the same seed draws the same directions; with nothing empty there is no stencil
    assert np.array_equal(bending_stencil(th, ph, cfg)[0], st_th)
    full_th = np.arccos(u[:, 2])
    full_ph = np.arctan2(u[:, 1], u[:, 0])
    assert bending_stencil(full_th, full_ph, cfg.replace(bending_gap=5.0)) is None
    assert bending_stencil(full_th, full_ph, cfg.replace(bending_region="all"))[0].shape == (1000,)


def test_bending_makes_the_network_bend_less_in_a_hole():
    """A sphere with a bump, a 45-degree cap removed: with the penalty the CPUN's surface
    over the cap bends less (measured on fresh directions in the cap) and still fits.

    Measured (400 epochs): the penalty at the probe falls from 9.2e-4 to 6.7e-6, and the
    training error rises from 0.23 to 0.56 of the variance of r: the network is global,
    so a smooth continuation costs fit elsewhere (in the pipeline the residual spline
    carries that misfit at the rim)."""
    from o3d_cpun.core.regressor import bending_stencil
    rng = np.random.default_rng(2)
    u = rng.standard_normal((6000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    u = u[u[:, 2] < np.cos(np.radians(45))]
    th = np.arccos(u[:, 2])
    ph = np.arctan2(u[:, 1], u[:, 0])
    r = 1.0 + 0.15 * np.cos(th) ** 2 + 0.1 * np.sin(th) * np.cos(ph)
    common = dict(epochs=400, restarts=2, seed=0, max_fit_points=800, bending_points=64)
    plain = RadialRegressor(bending=0.0, **common).fit(th, ph, r)
    bent = RadialRegressor(bending=1e-3, **common).fit(th, ph, r)
    assert bent.bending_points_ == 64
    probe = bending_stencil(th, ph, CompletionConfig(seed=99, bending=1.0, bending_points=300))
    assert _stencil_penalty(bent, *probe) < 0.05 * _stencil_penalty(plain, *probe)
    assert plain.train_mse_ < bent.train_mse_ < 0.75 * np.var(r)
