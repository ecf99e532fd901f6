"""Training (core/models/train.py): the fast engine against the reference one, Adam, the learning
rate, early stopping, divergence and the bending penalty."""

import numpy as np
import pytest
import torch

from o3d_cpun.core.models import baselines
from o3d_cpun.core.models import product_units as pu
from o3d_cpun.core.models.train import (FlatAdam, bending_penalty, linear_lr, network_loss,
                                        second_differences, train_fast, train_reference)


def _problem(n=120, seed=0):
    """A smooth radius of (theta / pi, phi / pi) in the network's scaled units."""
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(n, 2, generator=g, dtype=torch.float64)
    y = 1.0 + 0.2 * torch.cos(np.pi * x[:, 0]) + 0.1 * torch.sin(np.pi * x[:, 1])
    return x, y


def _init(network, restarts=1, seed=3):
    g = torch.Generator().manual_seed(seed)
    init = pu.init_params if network == "cpun" else baselines.init_params
    return init(g, restarts, 2, 10, 24, dtype=torch.float64)


def test_linear_lr_decays_from_lr0_to_the_final_fraction():
    assert linear_lr(0, 101, 0.02, 0.01) == 0.02
    assert linear_lr(100, 101, 0.02, 0.01) == pytest.approx(0.0002)
    assert linear_lr(50, 101, 0.02, 0.01) == pytest.approx(0.02 * (1 - 0.99 / 2))
    assert linear_lr(0, 1, 0.02, 0.01) == 0.02


@pytest.mark.parametrize("network", ["cpun", "nn"])
def test_fast_and_reference_engines_agree_on_a_tiny_problem(network):
    """The same initial weights, full batch, float64: the same losses epoch by epoch and
    the same weights at the end (the fast engine without a held-out set keeps the weights
    of its best full-batch loss, here the last)."""
    x, y = _problem()
    fast = train_fast(network, _init(network), x, y, None, None, epochs=30, lr0=0.01,
                      patience=1000)
    ref = train_reference(network, _init(network), x, y, epochs=30, lr0=0.01)
    assert fast.epochs_run == ref.epochs_run == 30
    np.testing.assert_allclose(fast.train_curve, ref.train_curve, rtol=1e-8)
    assert fast.train_curve[-1, 0] < 0.5 * fast.train_curve[0, 0]      # it learned
    for k in fast.params:
        np.testing.assert_allclose(fast.params[k].numpy(), ref.params[k].numpy(),
                                   rtol=1e-6, atol=1e-9, err_msg=k)


@pytest.mark.parametrize("network", ["cpun", "nn"])
def test_the_engines_agree_with_the_bending_penalty(network):
    x, y = _problem()
    xb = torch.rand(5 * 8, 2, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    bend = (xb, 0.3)
    fast = train_fast(network, _init(network), x, y, None, None, epochs=20, lr0=0.01,
                      patience=1000, bend=bend)
    ref = train_reference(network, _init(network), x, y, epochs=20, lr0=0.01, bend=bend)
    plain = train_reference(network, _init(network), x, y, epochs=20, lr0=0.01)
    np.testing.assert_allclose(fast.train_curve, ref.train_curve, rtol=1e-8)
    assert not np.allclose(ref.train_curve[-1], plain.train_curve[-1], rtol=1e-6)


def test_each_restart_keeps_its_weights_at_its_best_held_out_loss():
    x, y = _problem(200)
    xv, yv = x[150:], y[150:]
    res = train_fast("cpun", _init("cpun", restarts=3), x[:150], y[:150], xv, yv,
                     epochs=40, lr0=0.01, patience=1000)
    assert res.params["W1r"].shape[0] == 3 and res.val_curve.shape == (4, 3)
    np.testing.assert_array_equal(res.val_epochs, [9, 19, 29, 39])
    np.testing.assert_array_equal(res.best_val, res.val_curve.min(axis=0))
    again = network_loss("cpun", res.params, xv, yv).numpy()
    np.testing.assert_allclose(again, res.best_val, rtol=1e-12)


def test_training_stops_when_the_held_out_loss_stops_improving():
    x, y = _problem()
    # a learning rate of 0: the held-out loss never improves after its first evaluation
    res = train_fast("nn", _init("nn"), x[:100], y[:100], x[100:], y[100:], epochs=1000,
                     lr0=0.0, patience=20)
    assert res.epochs_run == 30 and res.train_curve.shape == (30, 1)
    go_on = train_fast("nn", _init("nn"), x[:100], y[:100], x[100:], y[100:], epochs=60,
                       lr0=0.01, patience=20)
    assert go_on.epochs_run == 60


def test_a_diverged_restart_does_not_stop_the_others():
    """Restart 1 starts with NaN weights: it is marked diverged and scored inf; restart 0
    trains exactly as it would alone (Adam's state is per weight, and the diverged one's
    gradients are zeroed)."""
    x, y = _problem()
    both = _init("cpun", restarts=2)
    both["W2r"][1] = float("nan")
    alone = {k: v[:1].clone() for k, v in both.items()}
    res = train_fast("cpun", both, x[:100], y[:100], x[100:], y[100:], epochs=20, lr0=0.01,
                     patience=1000)
    one = train_fast("cpun", alone, x[:100], y[:100], x[100:], y[100:], epochs=20, lr0=0.01,
                     patience=1000)
    assert res.diverged.tolist() == [False, True] and np.isinf(res.best_val[1])
    np.testing.assert_allclose(res.train_curve[:, 0], one.train_curve[:, 0], rtol=1e-12)
    np.testing.assert_allclose(res.best_val[0], one.best_val[0], rtol=1e-12)
    everything = {k: v.clone() for k, v in both.items()}
    everything["W2r"][0] = float("nan")
    dead = train_fast("cpun", everything, x[:100], y[:100], x[100:], y[100:], epochs=100,
                      lr0=0.01, patience=1000)
    assert dead.diverged.all() and np.isinf(dead.best_val).all()
    assert dead.epochs_run == 10                    # nothing left alive at the first check


def test_progress_is_called_at_each_evaluation():
    x, y = _problem()
    seen = []
    train_fast("nn", _init("nn"), x, y, None, None, epochs=25, lr0=0.01, patience=1000,
               progress=lambda *a: seen.append(a))
    assert [s[0] for s in seen] == [10, 20, 25] and all(s[1] == 25 for s in seen)
    assert all(np.isfinite(s[2]) for s in seen)


def test_flat_adam_matches_torch_adam():
    g = torch.Generator().manual_seed(3)
    p = pu.init_params(g, 2, 2, 10, 120)
    x = torch.rand(200, 2, generator=g, dtype=torch.float64)
    y = 1.0 + 0.3 * torch.rand(200, generator=g, dtype=torch.float64)
    flat = FlatAdam(p)
    leaves = [v.clone().requires_grad_(True) for v in p.values()]
    ref = torch.optim.Adam(leaves, lr=0.01)
    for epoch in range(25):
        lr = linear_lr(epoch, 25, 0.01, 0.01)
        _, grads = pu.loss_and_grad_pairs(flat.views, x, y)
        flat.step(flat.flatten(grads), lr)
        for grp in ref.param_groups:
            grp["lr"] = lr
        _, grads_ref = pu.loss_and_grad_pairs({k: t.detach() for k, t in zip(p, leaves)}, x, y)
        for k, t in zip(p, leaves):
            t.grad = grads_ref[k]
        ref.step()
    for k, t in zip(p, leaves):
        assert torch.allclose(flat.views[k], t.detach(), rtol=1e-12, atol=1e-14), k
    assert not torch.equal(flat.views["W2r"], p["W2r"])     # it did move


def test_the_cpuns_hand_derived_gradient_with_the_bending_penalty_is_autograds():
    """With the stencil riding along, the hand-derived gradient equals autograd's of
    CMSE + weight * penalty, with shared and with per-restart inputs."""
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


def test_second_differences_vanish_on_a_linear_stencil_and_measure_curvature():
    M = 4
    c = torch.tensor([1.0, 2.0, 3.0, 4.0], dtype=torch.float64)
    d = torch.tensor([0.1, 0.2, 0.3, 0.4], dtype=torch.float64)
    linear = torch.cat([c, c + d, c - d, c + 2 * d, c - 2 * d])[None]      # (1, 5 M)
    assert second_differences(linear).item() == pytest.approx(0.0, abs=1e-15)
    curved = torch.cat([c, c + 0.5, c + 0.5, c, c])[None]                  # d1 = 1, d2 = 0
    assert second_differences(curved).item() == pytest.approx(1.0)
    assert second_differences(torch.zeros(3, 5 * M, dtype=torch.float64)).shape == (3,)


def test_training_threads_follow_the_cores_other_work_leaves_free():
    from o3d_cpun.core.models.schedule import fit_threads, thread_cap, training_threads
    top = thread_cap()
    assert training_threads(3, cores=2, load=9.0) == 3                  # asked for
    assert training_threads(0, cores=2, load=1.0) == min(2, top)        # idle: all
    assert training_threads(0, cores=2, load=2.1) == 1                  # one core busy
    assert training_threads(0, cores=2, load=7.5) == 1                  # never below 1
    assert training_threads(0, cores=16, load=0.2) == min(16, top)
    with fit_threads(1):                                 # a batch worker's share
        assert thread_cap() == 1 and training_threads(0, cores=16, load=0.2) == 1
    assert thread_cap() == top


def test_the_fit_is_the_same_on_one_and_on_two_threads():
    """The thread count chosen for the fit changes its time, not its numbers."""
    from o3d_cpun import RadialRegressor
    rng = np.random.default_rng(0)
    th, ph = np.arccos(rng.uniform(-1, 1, 1500)), rng.uniform(-np.pi, np.pi, 1500)
    r = 1.0 + 0.2 * np.cos(th) ** 2
    before = torch.get_num_threads()
    one = RadialRegressor(epochs=30, threads=1, solver="adam").fit(th, ph, r)
    two = RadialRegressor(epochs=30, threads=2, solver="adam").fit(th, ph, r)
    assert torch.get_num_threads() == before                           # restored
    assert (one.threads_, two.threads_) == (1, 2)
    for k in one.params_:
        assert torch.equal(one.params_[k], two.params_[k])
    assert np.array_equal(one.predict(th, ph), two.predict(th, ph))
