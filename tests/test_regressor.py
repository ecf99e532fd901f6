"""RadialRegressor (core/models/regressor.py): estimator manners, restarts and their frames, the
combined prediction; and the configuration it validates."""

import numpy as np
import pytest
import torch

import o3d_cpun
from o3d_cpun import CompletionConfig, CompletionError, RadialRegressor
from o3d_cpun.core.models import regressor as regressor_mod
from o3d_cpun.core.models.inputs import frame_inputs, restart_frames
from o3d_cpun.core.models.regressor import R_CAP_FACTOR, Prediction
from o3d_cpun.core.models.train import forward_r
from o3d_cpun.errors import ConfigError, InputError, NotFittedError, TooFewPointsError


def _tensors(params):
    """The fitted weights as torch tensors (the separable solver keeps arrays)."""
    return {k: torch.as_tensor(v) for k, v in params.items()}


def _data(n=400, seed=0):
    rng = np.random.default_rng(seed)
    th = rng.uniform(0.3, 2.8, n)
    ph = rng.uniform(-np.pi, np.pi, n)
    return th, ph, 1.0 + 0.2 * np.cos(th) + 0.1 * np.sin(ph)


@pytest.fixture(scope="module")
def fitted():
    """A CPUN with three restarts (each in its own frame), 40 epochs."""
    th, ph, r = _data()
    return RadialRegressor(epochs=40, restarts=3, precision="float64").fit(th, ph, r)


def test_fit_returns_self_and_sets_fitted_attributes():
    th, ph, r = _data()
    m = RadialRegressor(epochs=60, restarts=2)
    assert m.fit(th, ph, r) is m
    assert m.loss_curve_.shape == (m.epochs_run_,) and m.epochs_run_ <= 60
    assert m.restart_scores_.shape == (2,) and m.best_restart_ in (0, 1)
    assert m.training_seconds_ > 0 and m.n_fit_ == 400 and m.retries_ == 0
    assert m.r_max_ == r.max() and m.r_scale_ == np.median(r)
    pred = m.predict(th, ph)
    assert pred.dtype == np.float64 and pred.shape == th.shape and np.isfinite(pred).all()
    assert m.train_mse_ < np.var(r)       # it learned something in 60 epochs


def test_unfitted_model_raises_a_clear_error():
    with pytest.raises(NotFittedError, match="not fitted"):
        RadialRegressor().predict(np.zeros(3), np.zeros(3))
    assert "not fitted" in repr(RadialRegressor())


def test_predicting_does_not_change_the_estimator(fitted):
    before = {k: (v.clone() if isinstance(v, torch.Tensor) else
                  v.copy() if isinstance(v, np.ndarray) else v)
              for k, v in fitted.__dict__.items()}
    th, ph, _ = _data(50, seed=1)
    fitted.predict(th, ph)
    fitted.predict_details(th, ph)
    fitted.predict_with_spread(th, ph)
    fitted.predict_restarts(th, ph)
    assert set(fitted.__dict__) == set(before)
    for k, v in fitted.__dict__.items():
        if isinstance(v, dict):
            assert all(np.array_equal(np.asarray(v[n]), np.asarray(before[k][n]))
                       for n in v), k
        elif isinstance(v, np.ndarray):
            np.testing.assert_array_equal(v, before[k])
        else:
            assert v == before[k], k


def test_get_params_and_set_params_round_trip(fitted):
    params = fitted.get_params()
    assert params == fitted.config.to_dict() and params["restarts"] == 3
    copy = RadialRegressor(**params)
    assert copy.config == fitted.config and not hasattr(copy, "params_")
    with pytest.raises(NotFittedError):
        copy.predict(np.zeros(2), np.zeros(2))
    m = RadialRegressor()
    assert m.set_params(epochs=7, network="nn") is m
    assert m.config.epochs == 7 and m.config.network == "nn"
    assert m.get_params()["epochs"] == 7
    with pytest.raises(ConfigError, match="unknown parameter"):
        m.set_params(epoch=3)
    with pytest.raises(ConfigError, match="epochs"):
        m.set_params(epochs=0)
    assert m.config.epochs == 7                       # a refused change changes nothing


@pytest.mark.parametrize("network", ["cpun", "nn", "nn-l"])
def test_same_seed_same_predictions(network):
    th, ph, r = _data(200)
    kw = dict(network=network, epochs=20, seed=5, restarts=2)
    a = RadialRegressor(**kw).fit(th, ph, r).predict(th, ph)
    b = RadialRegressor(**kw).fit(th, ph, r).predict(th, ph)
    assert np.array_equal(a, b)


def test_different_seeds_different_initial_weights():
    th, ph, r = _data()
    a = RadialRegressor(epochs=1, seed=1, lr=1e-9).fit(th, ph, r)
    b = RadialRegressor(epochs=1, seed=2, lr=1e-9).fit(th, ph, r)
    assert not np.allclose(np.asarray(a.params_["W1r"]), np.asarray(b.params_["W1r"]))


def test_fast_engine_matches_reference_engine_through_the_regressor():
    """Same initial weights, full batch, float64: the two engines are the same computation.

    Measured: losses agree to ~1e-12 relative after 40 epochs; 1e-6 leaves room for the
    different summation order of real-pair and complex arithmetic.
    """
    th, ph, r = _data(200)
    common = dict(epochs=40, seed=3, restarts=1, solver="adam")   # the paper's training
    ref = RadialRegressor(engine="reference", **common).fit(th, ph, r)
    fast = RadialRegressor(engine="fast", precision="float64", validation_fraction=0.0,
                           **common).fit(th, ph, r)
    assert ref.loss_curve_[-1] == pytest.approx(fast.loss_curve_[-1], rel=1e-6)
    assert np.allclose(ref.predict(th, ph), fast.predict(th, ph), rtol=1e-6)
    assert ref.validation_kind_ == fast.validation_kind_ == "none"


def test_fast_engine_fits_a_seeded_subsample_of_max_fit_points():
    th, ph, r = _data(600)
    a = RadialRegressor(epochs=5, restarts=1, max_fit_points=200).fit(th, ph, r)
    b = RadialRegressor(epochs=5, restarts=1, max_fit_points=200).fit(th, ph, r)
    assert a.n_fit_ == 200 and a.r_max_ == r.max()           # the cap is of every point
    np.testing.assert_array_equal(a.predict(th, ph), b.predict(th, ph))
    ref = RadialRegressor(engine="reference", epochs=2, max_fit_points=200).fit(th, ph, r)
    assert ref.n_fit_ == 600                                # full batch: every point


def test_each_restart_sees_the_directions_in_its_own_fixed_frame(fitted):
    th, ph, _ = _data()
    np.testing.assert_array_equal(fitted.frames_, restart_frames(3))
    by_hand = forward_r("cpun", _tensors(fitted.params_),
                        torch.as_tensor(frame_inputs(th, ph, fitted.frames_, "angles")))
    np.testing.assert_allclose(fitted.predict_restarts(th, ph),
                               by_hand.double().numpy() * fitted.r_scale_, rtol=1e-12)
    one = RadialRegressor(epochs=5, restarts=1).fit(*_data(100))
    assert one.frames_ is None                              # one restart: the input frame


def test_frames_given_to_fit_are_used_and_checked():
    th, ph, r = _data(200)
    f = restart_frames(6)[[0, 5, 3, 4]]
    m = RadialRegressor(epochs=5, restarts=4).fit(th, ph, r, frames=f)
    np.testing.assert_array_equal(m.frames_, f)
    f[1] = np.eye(3)
    assert not np.array_equal(m.frames_, f)                 # the model keeps its own copy
    same = RadialRegressor(epochs=5, restarts=3).fit(th, ph, r, frames="same")
    assert same.frames_ is None
    x = torch.as_tensor(frame_inputs(th, ph, None, "angles").astype(same.dtype_))
    np.testing.assert_allclose(same.predict_restarts(th, ph),
                               forward_r("cpun", _tensors(same.params_), x).double().numpy()
                               * same.r_scale_, rtol=1e-5)          # float32 torch vs NumPy
    with pytest.raises(InputError, match=r"expected \(3, 3, 3\)"):
        RadialRegressor(epochs=5, restarts=3).fit(th, ph, r, frames=restart_frames(4))
    with pytest.raises(InputError, match="the first the identity"):
        RadialRegressor(epochs=5, restarts=4).fit(th, ph, r, frames=restart_frames(4)[::-1])
    with pytest.raises(InputError, match="'same'"):
        RadialRegressor(epochs=5, restarts=2).fit(th, ph, r, frames="clear")


def test_predictions_do_not_depend_on_the_chunk(fitted, monkeypatch):
    th, ph, _ = _data()
    whole = fitted.predict_restarts(th, ph)
    monkeypatch.setattr(regressor_mod, "PREDICTION_CHUNK", 7)
    np.testing.assert_allclose(fitted.predict_restarts(th, ph), whole, rtol=1e-12)


@pytest.mark.parametrize("network", ["cpun", "nn"])
def test_direction_inputs_have_no_seam(network):
    th, ph, r = _data(200)
    m = RadialRegressor(network=network, epochs=20, restarts=3, inputs="directions",
                        precision="float64").fit(th, ph, r)
    assert m.inputs_ == "directions" and m.params_["W1r" if network == "cpun" else
                                                   "W1"].shape[-1] == 3
    xt = torch.as_tensor(frame_inputs(th, ph, m.frames_, "directions"))
    by_hand = forward_r(network, _tensors(m.params_), xt).numpy() * m.r_scale_
    assert np.allclose(m.predict_restarts(th, ph), by_hand)
    # phi = -pi and pi are one direction, so one prediction (the angles are two inputs)
    t = np.linspace(0.4, 2.7, 9)
    seam = m.predict_restarts(t, np.full(9, np.pi)), m.predict_restarts(t, np.full(9, -np.pi))
    assert np.allclose(*seam, rtol=1e-9, atol=1e-12)
    angles = RadialRegressor(network=network, epochs=20, restarts=3,
                             precision="float64").fit(th, ph, r)
    assert not np.allclose(angles.predict_restarts(t, np.full(9, np.pi)),
                           angles.predict_restarts(t, np.full(9, -np.pi)), rtol=1e-6)


def test_periodic_inputs_have_no_seam_in_phi():
    th, ph, r = _data(200)
    m = RadialRegressor(epochs=20, restarts=2, inputs="periodic",
                        precision="float64").fit(th, ph, r)
    assert m.inputs_ == "periodic"
    t = np.linspace(0.4, 2.7, 9)
    assert np.allclose(m.predict_restarts(t, np.full(9, np.pi)),
                       m.predict_restarts(t, np.full(9, -np.pi)), rtol=1e-9, atol=1e-12)


def test_the_median_leaves_out_restarts_that_run_away_together_but_the_spread_keeps_them(
        fitted):
    m = RadialRegressor(fitted.config.replace(restarts=4))
    m.__dict__.update({k: v for k, v in fitted.__dict__.items() if k != "config"})
    m.restart_scores_ = np.ones(4)                          # all four selected
    m.r_max_ = 2.0
    hi = m.config.plausible_radius * m.r_max_
    cols = np.array([[1.0, 1.1, hi + 5, hi + 7],            # two run away together
                     [hi + 1, hi + 2, hi + 3, hi + 4],      # all of them: the plain median
                     [1.0, 2.0, 1.5, 1.2],                  # none
                     [1.0, np.nan, hi + 1, np.inf]]).T      # non-finite and wild
    p = m._combine(cols)
    assert isinstance(p, Prediction)
    assert p.r[0] == pytest.approx(1.05)                    # not (1.1 + hi + 5) / 2
    cap = R_CAP_FACTOR * m.r_max_                           # 8: hi + 7 counts as 8
    assert p.spread[0] == pytest.approx(np.std(np.minimum(cols[:, 0], cap)))  # still seen
    assert p.r[1] == pytest.approx(min(hi + 2.5, cap))
    assert p.r[2] == pytest.approx(1.35) and p.spread[2] == pytest.approx(np.std(cols[:, 2]))
    assert p.r[3] == pytest.approx(1.0)
    # the spread counts the overflowing restarts at the cap: NaN and inf disagree most
    assert p.spread[3] == pytest.approx(np.std([1.0, cap, hi + 1, cap]))
    assert np.isfinite(p.r).all()
    assert p.implausible.tolist() == [True, False, False, True]
    assert not p.capped.any()
    over = np.array([[1.0], [1.2], [20.0], [-np.inf]])      # above the cap; -inf overflowed
    assert m._combine(over).spread[0] == pytest.approx(np.std([1.0, 1.2, cap, cap]))
    # no selected restart finite: the prediction comes from an unselected one, and the
    # spread is inf (nothing agrees), not the 0 of four values all counted at the cap
    m.restart_scores_ = np.array([1.0, 1.0, 1.0, 1e3])      # restart 3 not selected
    assert m.selected_restarts_().tolist() == [0, 1, 2]
    u = m._combine(np.array([[np.nan], [np.inf], [np.nan], [1.3]]))
    assert u.r[0] == pytest.approx(1.3) and u.spread[0] == np.inf
    m.restart_scores_ = np.ones(4)
    # 0 turns it off: the plain median of the finite values
    off = RadialRegressor(m.config.replace(plausible_radius=0.0))
    off.__dict__.update({k: v for k, v in m.__dict__.items() if k != "config"})
    p_off = off._combine(cols)
    assert p_off.r[0] == pytest.approx(np.median(cols[:, 0]))
    np.testing.assert_array_equal(p_off.spread, p.spread)
    assert not p_off.implausible.any()
    for bad in (0.5, -1.0, 101.0):
        with pytest.raises(ConfigError, match="plausible_radius"):
            CompletionConfig(plausible_radius=bad)


def test_predictions_far_outside_the_data_are_capped_and_flagged(fitted):
    m = RadialRegressor(fitted.config)
    m.__dict__.update({k: v for k, v in fitted.__dict__.items() if k != "config"})
    cap = R_CAP_FACTOR * m.r_max_
    p = m._combine(np.array([[1.0, 10 * cap, np.inf]] * 3))
    np.testing.assert_allclose(p.r, [1.0, cap, cap])
    assert p.capped.tolist() == [False, True, True]
    assert p.spread[0] == 0.0 and np.isinf(p.spread[1:]).all()


def test_networks_hold_out_random_points_and_harmonics_the_rim_band():
    th, ph, r = _data(800)
    keep = ph < 0.5                            # part of the directions observed: a rim
    th, ph, r = th[keep], ph[keep], r[keep]
    cpun = RadialRegressor(epochs=10, restarts=1).fit(th, ph, r)
    assert cpun.validation_mode == "random" and cpun.validation_kind_ == "random"
    assert cpun.val_curve_.size > 0
    sh = RadialRegressor(network="sh", sh_max_degree=4).fit(th, ph, r)
    assert sh.validation_mode == "rim" and sh.validation_kind_ == "rim"
    none = RadialRegressor(epochs=10, restarts=1, validation_fraction=0.0).fit(th, ph, r)
    assert none.validation_kind_ == "none"


def test_threads_are_set_for_the_fit_and_restored():
    """The ReLU networks train on torch's threads; the CPUN's restart groups take the
    threads and torch keeps one (its threads would only spin beside them)."""
    before = torch.get_num_threads()
    for network, during in (("nn", before + 1), ("cpun", 1)):
        seen = []
        m = RadialRegressor(network=network, epochs=3, restarts=1, threads=before + 1).fit(
            *_data(60), progress=lambda *a: seen.append(torch.get_num_threads()))
        assert seen and set(seen) == {during} and m.threads_ == before + 1
        assert torch.get_num_threads() == before


def test_regressor_refuses_auto():
    with pytest.raises(ConfigError, match="network='auto'"):
        RadialRegressor(network="auto")


@pytest.mark.parametrize("args, err, match", [
    ((np.zeros(5), np.zeros(4), np.ones(5)), InputError, "different lengths"),
    ((np.array([0.1, np.nan] * 40), np.zeros(80), np.ones(80)), InputError, "NaN or infinite"),
    ((np.zeros(80), np.array([np.inf] * 80), np.ones(80)), InputError, "phi has 80 NaN"),
    ((np.zeros(10), np.zeros(10), np.ones(10)), TooFewPointsError, "10 point.*min_points=50"),
    ((np.zeros((3, 2)), np.zeros(3), np.ones(3)), InputError, "1-D array"),
    ((np.zeros(60), np.zeros(60), np.r_[np.ones(59), 0.0]), InputError, r"1 radius.*<= 0"),
    ((np.zeros(60, dtype=complex), np.zeros(60), np.ones(60)), InputError, "real numbers"),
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
    ({"layers": (10,)}, r"layers.*two integers in \[1, 4096\]"),
    ({"epochs": 2.5}, r"epochs = 2.5 is invalid \(not an integer\)"),
    ({"strict": "yes"}, r"strict = 'yes' is invalid \(not a bool\)"),
    ({"inputs": "cartesian"}, r"inputs = 'cartesian'"),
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
    mapped = CompletionConfig.from_mapping({"layers": [20, 240]})
    assert mapped.layers == (20, 240) and mapped.hidden_layers == (20, 240)
    with pytest.raises(ConfigError, match="unknown parameter"):
        CompletionConfig.from_mapping({"completed_color": [1, 0, 0]})


def test_every_name_in_all_is_exported_and_the_errors_are_typed():
    assert issubclass(o3d_cpun.CompletionError, Exception)
    assert issubclass(ConfigError, ValueError)
    for name in o3d_cpun.__all__:
        assert hasattr(o3d_cpun, name)


def _stencil_penalty(model, th, ph):
    """The bending penalty of a fitted model at ``th, ph`` (five blocks, as the stencil)."""
    r = model.predict(th, ph) / model.r_scale_
    r5 = r.reshape(5, -1)
    d1 = r5[1] + r5[2] - 2 * r5[0]
    d2 = r5[3] + r5[4] - 2 * r5[0]
    return float(np.mean(d1 * d1 + d2 * d2))


@pytest.mark.parametrize("network", ["cpun", "nn"])
def test_bending_is_the_same_objective_in_both_engines(network):
    th, ph, r = _data(200)
    common = dict(network=network, epochs=30, seed=3, restarts=1, bending=1e-2,
                  solver="adam")
    ref = RadialRegressor(engine="reference", **common).fit(th, ph, r)
    fast = RadialRegressor(engine="fast", precision="float64", validation_fraction=0.0,
                           **common).fit(th, ph, r)
    assert ref.bending_points_ == fast.bending_points_ > 0
    assert np.allclose(ref.predict(th, ph), fast.predict(th, ph), rtol=1e-6)
    plain = RadialRegressor(engine="fast", precision="float64", validation_fraction=0.0,
                            **{**common, "bending": 0.0}).fit(th, ph, r)
    assert plain.bending_points_ == 0
    assert not np.allclose(plain.predict(th, ph), fast.predict(th, ph), rtol=1e-6)


@pytest.mark.slow
def test_bending_makes_the_network_bend_less_in_a_hole():
    """A sphere with a bump, a 45-degree cap removed: with the penalty the CPUN's surface
    over the cap bends less (measured on fresh directions in the cap) and still fits.

    Measured at this budget (200 epochs, 2 restarts, 200 fitting points): the penalty at
    the probe falls to 0.1 % of the plain network's, and the training error rises from
    0.27 to 0.74 of the variance of r (at 400 epochs, 2 restarts and 800 points: 0.2 % and
    0.23 to 0.63): the network is global, so a smooth continuation costs fit elsewhere
    (in a completion the residual spline carries that misfit at the rim)."""
    from o3d_cpun.core.models.inputs import bending_stencil
    rng = np.random.default_rng(2)
    u = rng.standard_normal((6000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    u = u[u[:, 2] < np.cos(np.radians(45))]
    th = np.arccos(u[:, 2])
    ph = np.arctan2(u[:, 1], u[:, 0])
    r = 1.0 + 0.15 * np.cos(th) ** 2 + 0.1 * np.sin(th) * np.cos(ph)
    common = dict(epochs=200, restarts=2, seed=0, max_fit_points=200)
    plain = RadialRegressor(bending=0.0, **common).fit(th, ph, r)
    bent = RadialRegressor(bending=1e-3, **common).fit(th, ph, r)
    assert bent.bending_points_ > 0
    probe = bending_stencil(th, ph, CompletionConfig(seed=99, bending=1.0))
    assert _stencil_penalty(bent, *probe) < 0.05 * _stencil_penalty(plain, *probe)
    assert plain.train_mse_ < bent.train_mse_ < 0.85 * np.var(r)
