"""The reference ReLU networks of paper section 2.4 (Fig. 3b): NN 10-120-1, NN-L 20-240-1.

Parameters are a dict of real tensors with a leading restart dimension ``R`` so that
several initialisations train as one batched program, as for the CPUN:
``W1 (R, h1, n_in)``, ``b1 (R, h1)``, ``W2 (R, h2, h1)``, ``b2 (R, h2)``, ``W3 (R, h2)``,
``b3 (R,)``.
"""

from __future__ import annotations

import math

import torch

__all__ = ["init_params", "forward", "mse", "n_parameters"]


def init_params(generator: torch.Generator, restarts: int, n_in: int, h1: int, h2: int,
                dtype: torch.dtype = torch.float64) -> dict[str, torch.Tensor]:
    """PyTorch's default ``nn.Linear`` initialisation: U(-1/sqrt(fan_in), 1/sqrt(fan_in))."""
    def u(fan_in: int, *shape: int) -> torch.Tensor:
        b = 1.0 / math.sqrt(fan_in)
        return (torch.rand(*shape, generator=generator, dtype=torch.float64) * 2 - 1) * b

    R = restarts
    p = {"W1": u(n_in, R, h1, n_in), "b1": u(n_in, R, h1),
         "W2": u(h1, R, h2, h1), "b2": u(h1, R, h2),
         "W3": u(h2, R, h2), "b3": u(h2, R)}
    return {k: v.to(dtype) for k, v in p.items()}


def forward(p: dict[str, torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """Output (R, N) for inputs ``x`` (N, n_in), or (R, N, n_in) with inputs per restart:
    Linear-ReLU-Linear-ReLU-Linear."""
    spec = "rhi,ni->rnh" if x.dim() == 2 else "rhi,rni->rnh"
    h = torch.relu(torch.einsum(spec, p["W1"], x) + p["b1"][:, None, :])
    h = torch.relu(torch.bmm(h, p["W2"].transpose(1, 2)) + p["b2"][:, None, :])
    return torch.bmm(h, p["W3"][:, :, None]).squeeze(-1) + p["b3"][:, None]


def mse(target: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
    """Eq. 7 per restart: mean squared error over points."""
    return ((target - out) ** 2).mean(dim=-1)


def n_parameters(h1: int, h2: int, n_in: int = 2) -> int:
    return h1 * n_in + h1 + h2 * h1 + h2 + h2 + 1
