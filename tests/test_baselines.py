"""The reference ReLU networks of paper section 2.4 (core/models/baselines.py)."""

import math

import torch

from o3d_cpun.core.models import baselines


def test_parameter_count_of_the_papers_networks():
    g = torch.Generator().manual_seed(0)
    for h1, h2 in ((10, 120), (20, 240)):
        p = baselines.init_params(g, 1, 2, h1, h2)
        assert sum(v.numel() for v in p.values()) == baselines.n_parameters(h1, h2)
    assert baselines.n_parameters(10, 120) == 1471


def test_initialisation_is_pytorchs_linear_default_and_seeded():
    p = baselines.init_params(torch.Generator().manual_seed(1), 3, 2, 10, 120)
    assert p["W1"].abs().max() <= 1 / math.sqrt(2) and p["W2"].abs().max() <= 1 / math.sqrt(10)
    assert p["W3"].abs().max() <= 1 / math.sqrt(120) and p["W1"].shape == (3, 10, 2)
    q = baselines.init_params(torch.Generator().manual_seed(1), 3, 2, 10, 120)
    assert all(torch.equal(p[k], q[k]) for k in p)


def test_forward_is_linear_relu_linear_relu_linear_per_restart():
    g = torch.Generator().manual_seed(2)
    p = baselines.init_params(g, 2, 2, 10, 12)
    x = torch.rand(50, 2, generator=g, dtype=torch.float64)
    out = baselines.forward(p, x)
    assert out.shape == (2, 50)
    for k in range(2):
        h = torch.relu(x @ p["W1"][k].T + p["b1"][k])
        h = torch.relu(h @ p["W2"][k].T + p["b2"][k])
        assert torch.allclose(out[k], h @ p["W3"][k] + p["b3"][k], rtol=1e-12)
    per = baselines.forward(p, torch.stack([x, x.flip(0)]))        # inputs per restart
    assert torch.allclose(per[0], out[0]) and torch.allclose(per[1], out[1].flip(0))
    y = torch.rand(50, dtype=torch.float64)
    assert torch.allclose(baselines.mse(y, out), ((y - out) ** 2).mean(-1))
