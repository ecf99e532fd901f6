import numpy as np
import torch

from o3d_cpun.core.models import product_units as pu
from o3d_cpun.core.models.baselines import mse


def test_eq1_and_eq2_agree_for_positive_real_inputs_and_real_weights():
    g = torch.Generator().manual_seed(1)
    z = torch.rand(50, 4, generator=g, dtype=torch.float64) * 3 + 0.1
    w = torch.randn(6, 4, generator=g, dtype=torch.float64)
    eq1 = torch.prod(z[:, None, :] ** w[None, :, :], dim=-1)          # prod x_i^w_i
    eq2 = pu.product_unit(z.to(torch.complex128), w.to(torch.complex128))
    assert torch.allclose(eq2.real, eq1, rtol=1e-12)
    assert torch.allclose(eq2.imag, torch.zeros_like(eq1), atol=1e-12)


def test_negative_input_takes_the_complex_branch():
    # log(-2) = log 2 + i pi, so (-2)^0.5 = exp(0.5 log 2 + 0.5 i pi) = sqrt(2) i
    y = pu.product_unit(torch.tensor([[-2.0 + 0j]], dtype=torch.complex128),
                        torch.tensor([[0.5 + 0j]], dtype=torch.complex128))
    assert abs(y.item() - 1j * np.sqrt(2)) < 1e-12
    # and an integer power of a negative number stays real: (-2)^3 = -8
    y3 = pu.product_unit(torch.tensor([[-2.0 + 0j]], dtype=torch.complex128),
                         torch.tensor([[3.0 + 0j]], dtype=torch.complex128))
    assert abs(y3.item() - (-8.0)) < 1e-9


def test_cmse_equals_mse_when_imaginary_parts_are_zero():
    g = torch.Generator().manual_seed(2)
    y = torch.rand(3, 40, generator=g, dtype=torch.float64)
    yh = torch.rand(3, 40, generator=g, dtype=torch.float64)
    assert torch.allclose(pu.cmse(y, yh, torch.zeros_like(yh)), mse(y, yh), rtol=1e-14)
    # with an imaginary part the CMSE adds its square (eq. 6)
    assert torch.all(pu.cmse(y, yh, torch.ones_like(yh)) > mse(y, yh))


def test_real_pair_forward_equals_complex_forward():
    g = torch.Generator().manual_seed(3)
    p = pu.init_params(g, 3, 2, 10, 120)
    p["b1r"] = p["b1r"] - 1.2   # push some first-layer units negative: complex branch in use
    x = torch.rand(200, 2, generator=g, dtype=torch.float64)
    o_r, o_i = pu.forward_pairs(p, x)
    oc = pu.forward_complex(pu.complex_params(p), x)
    assert torch.allclose(o_r, oc.real, rtol=1e-9, atol=1e-12)
    assert torch.allclose(o_i, oc.imag, rtol=1e-9, atol=1e-12)


def test_layer_sizes_follow_the_paper_by_default():
    from o3d_cpun import CompletionConfig
    assert CompletionConfig().hidden_layers == (10, 120)
    assert CompletionConfig(network="nn").hidden_layers == (10, 120)
    assert CompletionConfig(network="nn-l").hidden_layers == (20, 240)
    assert CompletionConfig(layers=(4, 30)).hidden_layers == (4, 30)


def test_hand_derived_gradients_equal_autograd():
    from o3d_cpun.core.models.train import network_loss
    g = torch.Generator().manual_seed(0)
    p = pu.init_params(g, 3, 2, 10, 120)
    p["b1r"] = p["b1r"] - 0.8          # some units on the complex branch
    x = torch.rand(300, 2, generator=g, dtype=torch.float64)
    y = torch.rand(300, generator=g, dtype=torch.float64)
    q = {k: v.clone().requires_grad_(True) for k, v in p.items()}
    auto = network_loss("cpun", q, x, y)
    auto.sum().backward()
    loss, grads = pu.loss_and_grad_pairs(p, x, y)
    assert torch.allclose(loss, auto.detach(), rtol=1e-13)
    for k in p:
        assert torch.allclose(grads[k], q[k].grad, rtol=1e-10, atol=1e-14), k


def test_inputs_per_restart_give_each_restart_its_own_forward_and_gradient():
    """x of shape (R, N, n_in) (each restart in its own frame): restart k computes exactly
    what it would with x[k] alone, and the hand-derived gradients still equal autograd."""
    from o3d_cpun.core.models.baselines import forward as nn_forward
    from o3d_cpun.core.models.baselines import init_params as nn_init
    from o3d_cpun.core.models.train import network_loss
    g = torch.Generator().manual_seed(5)
    p = pu.init_params(g, 3, 2, 10, 120)
    p["b1r"] = p["b1r"] - 0.8
    x = torch.rand(3, 250, 2, generator=g, dtype=torch.float64)
    y = torch.rand(250, generator=g, dtype=torch.float64)
    o_r, o_i = pu.forward_pairs(p, x)
    for k in range(3):
        pk = {n: v[k:k + 1] for n, v in p.items()}
        rk, ik = pu.forward_pairs(pk, x[k])
        assert torch.allclose(o_r[k], rk[0], rtol=1e-12) and torch.allclose(o_i[k], ik[0],
                                                                             rtol=1e-12)
    q = {k: v.clone().requires_grad_(True) for k, v in p.items()}
    network_loss("cpun", q, x, y).sum().backward()
    loss, grads = pu.loss_and_grad_pairs(p, x, y)
    assert torch.allclose(loss, network_loss("cpun", p, x, y), rtol=1e-13)
    for k in p:
        assert torch.allclose(grads[k], q[k].grad, rtol=1e-10, atol=1e-14), k
    pn = nn_init(g, 3, 2, 10, 120)
    out = nn_forward(pn, x)
    assert torch.allclose(out[1], nn_forward({n: v[1:2] for n, v in pn.items()}, x[1])[0])


def test_the_numpy_prediction_is_the_torch_forward_pass():
    """predict_radius (NumPy, in blocks) gives |o| of forward_pairs: to rounding in float64,
    to float32 rounding in float32, with shared and with per-restart inputs."""
    g = torch.Generator().manual_seed(7)
    for dtype, tol in ((torch.float64, 1e-12), (torch.float32, 1e-5)):
        p = pu.init_params(g, 3, 2, 10, 120, dtype=dtype)
        p["b1r"] = p["b1r"] - 0.8                       # some units on the complex branch
        for x in (torch.rand(pu.PREDICT_CHUNK + 50, 2, generator=g, dtype=dtype),
                  torch.rand(3, 70, 2, generator=g, dtype=dtype)):
            o_r, o_i = pu.forward_pairs(p, x)
            ref = torch.sqrt(o_r * o_r + o_i * o_i).double().numpy()
            got = pu.predict_radius(p, x)
            assert got.dtype == np.float64 and got.shape == ref.shape
            assert np.allclose(got, ref, rtol=tol, atol=0)
