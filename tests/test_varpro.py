"""The separable solver (core/models/varpro.py): its output layer is the least-squares one,
it reaches the Adam solver's training loss in a tenth of the steps, its numbers do not
depend on the thread count, and at the defaults the CPUN extrapolates a sparse power law
better than the ReLU network (the paper's claim)."""

from __future__ import annotations

import numpy as np
import pytest

from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.geometry.spherical import to_spherical
from o3d_cpun.core.models import varpro
from o3d_cpun.core.models.regressor import RadialRegressor
from o3d_cpun.presets import apply_preset


def _values(rng, R, n, h2, stencil=0):
    """Product-unit values [Re y ; Im y] (R, 2 (n + 5 stencil), h2)."""
    nt = n + 5 * stencil
    return rng.standard_normal((R, 2 * nt, h2))


def _complex_design(yy, n):
    R, two_nt, h2 = yy.shape
    nt = two_nt // 2
    A = yy[:, :n] + 1j * yy[:, nt:nt + n]
    return np.concatenate([A, np.ones((R, n, 1))], axis=2)


def test_the_solved_output_layer_is_the_least_squares_one():
    rng = np.random.default_rng(0)
    yy, y = _values(rng, 2, 60, 7), rng.standard_normal(60)
    out, bad = varpro.solve_output(yy, 60, y, ridge=0.0)
    assert not bad.any()
    A = _complex_design(yy, 60)
    for r in range(2):
        c = np.linalg.lstsq(A[r], y.astype(complex), rcond=None)[0]
        np.testing.assert_allclose(out["W3r"][r] + 1j * out["W3i"][r], c[:7], atol=1e-9)
        np.testing.assert_allclose(out["b3r"][r] + 1j * out["b3i"][r], c[7], atol=1e-9)


def test_the_bending_rows_add_the_penalty_on_the_stencils_second_differences():
    rng = np.random.default_rng(1)
    n, m, h2, w = 40, 6, 5, 0.3
    yy, y = _values(rng, 1, n, h2, m), rng.standard_normal(n)
    out, _ = varpro.solve_output(yy, n, y, bend_weight=w, ridge=0.0)
    c = np.concatenate([out["W3r"][0] + 1j * out["W3i"][0],
                        [out["b3r"][0] + 1j * out["b3i"][0]]])
    A = _complex_design(yy, n)[0]
    nt = n + 5 * m
    S = (yy[0, n:nt] + 1j * yy[0, nt + n:]).reshape(5, m, h2)
    D = np.concatenate([S[1] + S[2] - 2 * S[0], S[3] + S[4] - 2 * S[0]])

    def objective(v):
        o_d = D @ v[:h2]
        return np.mean(np.abs(y - A @ v) ** 2) + w / m * np.sum(np.abs(o_d) ** 2)

    best = objective(c)
    for _ in range(20):           # the solution is the minimum: any step away costs
        step = 1e-4 * (rng.standard_normal(h2 + 1) + 1j * rng.standard_normal(h2 + 1))
        assert objective(c + step) > best


def test_a_restart_whose_values_overflow_is_marked_and_gets_zero_weights():
    rng = np.random.default_rng(2)
    yy, y = _values(rng, 2, 30, 4), rng.standard_normal(30)
    yy[1, 3, 2] = np.inf
    out, bad = varpro.solve_output(yy, 30, y)
    assert bad.tolist() == [False, True]
    assert np.all(out["W3r"][1] == 0) and np.all(np.isfinite(out["W3r"][0]))


def _cloud():
    p, _ = shapes.ellipsoid(1500, seed=3)
    s = to_spherical(p, p.mean(0))
    return s.theta, s.phi, s.r


def test_the_separable_solver_reaches_the_adam_solvers_training_loss_in_a_tenth_of_the_steps():
    th, ph, r = _cloud()
    common = dict(restarts=2, max_fit_points=500, seed=5, bending=0.0)
    adam = RadialRegressor(solver="adam", epochs=400, **common).fit(th, ph, r)
    vp = RadialRegressor(solver="varpro", epochs=40, **common).fit(th, ph, r)
    assert vp.epochs_run_ <= 40
    # stated tolerance: at most the Adam solver's training MSE (1.0x); measured about a
    # tenth of it
    assert vp.train_mse_ <= adam.train_mse_


def test_the_separable_solvers_numbers_do_not_depend_on_the_thread_count():
    th, ph, r = _cloud()
    fits = [RadialRegressor(epochs=12, restarts=3, max_fit_points=300, seed=1,
                            threads=t).fit(th, ph, r) for t in (1, 2, 3)]
    for m in fits[1:]:
        for k, v in fits[0].params_.items():
            np.testing.assert_array_equal(m.params_[k], v)
        np.testing.assert_array_equal(m.restart_scores_, fits[0].restart_scores_)


def test_the_separable_solver_keeps_each_restarts_best_held_out_weights():
    th, ph, r = _cloud()
    m = RadialRegressor(epochs=30, restarts=2, max_fit_points=400, seed=2).fit(th, ph, r)
    assert m.val_curve_.size > 0
    assert m.restart_scores_[m.best_restart_] == pytest.approx(np.min(m.val_curve_))
    assert np.isfinite(m.predict(th, ph)).all()


def test_at_the_defaults_the_cpun_extrapolates_a_power_law_better_than_the_relu_network():
    # a sparse power law of theta, fitted on theta in [0.5, 1.7] and asked for [1.7, 2.5]
    rng = np.random.default_rng(11)

    def law(t):
        return 0.3 + 0.25 * t ** 1.5

    th, ph = rng.uniform(0.5, 1.7, 3000), rng.uniform(-np.pi, np.pi, 3000)
    tt, pp = rng.uniform(1.7, 2.5, 2000), rng.uniform(-np.pi, np.pi, 2000)
    cpun = RadialRegressor(apply_preset("default", bending=0.0)).fit(th, ph, law(th))
    # the ReLU network with the paper's training (at 50 epochs it would not be a fair peer)
    nn = RadialRegressor(apply_preset("paper", network="nn", restarts=1, bending=0.0,
                                      epochs=1000)).fit(th, ph, law(th))
    e_cpun = np.mean((cpun.predict(tt, pp) - law(tt)) ** 2)
    e_nn = np.mean((nn.predict(tt, pp) - law(tt)) ** 2)
    assert e_cpun < e_nn / 3, (e_cpun, e_nn)
