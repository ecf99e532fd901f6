"""The complex-valued product-unit network of paper section 2.4 (Fig. 3a).

Architecture, for inputs x = (theta, phi):

* layer 1, ``h1`` complex summation units, linear:          z = W1 x + b1
* layer 2, ``h2`` complex product units (eq. 2):            y_k = exp(sum_j W2_kj log z_j)
  with the principal complex logarithm log z = log|z| + i arg z (so log x = log|x| + i pi
  for a negative real x);
* output, one complex summation unit, no activation:        o = W3 y + b3
* prediction r_hat = |o|; loss: the complex MSE of eq. 6, mean (r - o)(r - o)^*.

Two implementations of the same function share one parameter layout and one initialiser:

* :func:`forward_complex` uses complex tensors, exactly as written above. It is the
  ``engine="reference"`` path and the obviously-correct version tests compare against.
* :func:`forward_pairs` computes the same numbers on (real, imaginary) pairs of real
  tensors with a leading "restart" dimension, so several initialisations train as one
  batched program (``engine="fast"``).

Parameters are a dict of real tensors with a leading restart dimension ``R``:
``W1r, W1i (R, h1, n_in)``, ``b1r, b1i (R, h1)``, ``W2r, W2i (R, h2, h1)``,
``W3r, W3i (R, h2)``, ``b3r, b3i (R,)``.
"""

from __future__ import annotations

import torch

__all__ = ["init_params", "forward_pairs", "forward_complex", "cmse", "complex_params",
           "product_unit", "n_parameters", "LOG_EPS"]

#: |z|^2 is floored here before the logarithm so that a unit exactly at z = 0 gives a large
#: negative log instead of -inf (whose gradient would poison training).
LOG_EPS = 1e-30


def init_params(generator: torch.Generator, restarts: int, n_in: int, h1: int, h2: int,
                dtype: torch.dtype = torch.float64) -> dict[str, torch.Tensor]:
    """Random initial weights for ``restarts`` independent networks.

    First-layer units start near z = 1 (b1 = 1 + noise, small W1), so log z starts near 0
    and the product units start as mild power laws y ~ prod z_j^{w} rather than
    overflowing; the exponents W2 and output weights W3 start small. Imaginary parts
    start at a tenth of the real parts' scale: the target is real and the paper observes
    the imaginary parts converging toward zero.
    """
    def n(*shape: int) -> torch.Tensor:
        return torch.randn(*shape, generator=generator, dtype=torch.float64)

    R = restarts
    p = {
        "W1r": 0.5 * n(R, h1, n_in), "W1i": 0.05 * n(R, h1, n_in),
        "b1r": 1.0 + 0.5 * n(R, h1), "b1i": 0.05 * n(R, h1),
        "W2r": 0.1 * n(R, h2, h1), "W2i": 0.01 * n(R, h2, h1),
        "W3r": 0.1 * n(R, h2), "W3i": 0.01 * n(R, h2),
        "b3r": 0.1 * n(R), "b3i": 0.01 * n(R),
    }
    return {k: v.to(dtype) for k, v in p.items()}


def forward_pairs(p: dict[str, torch.Tensor], x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Real and imaginary part of the output, each (R, N), for real inputs ``x`` (N, n_in)."""
    # layer 1: z = W1 x + b1 with real x
    zr = torch.einsum("rhi,ni->rnh", p["W1r"], x) + p["b1r"][:, None, :]
    zi = torch.einsum("rhi,ni->rnh", p["W1i"], x) + p["b1i"][:, None, :]
    # principal log: log|z| + i arg z
    lr_ = 0.5 * torch.log(torch.clamp(zr * zr + zi * zi, min=LOG_EPS))
    li = torch.atan2(zi, zr)
    # layer 2: s = W2 log z (complex matrix product on pairs), y = exp(s)
    W2r, W2i = p["W2r"].transpose(1, 2), p["W2i"].transpose(1, 2)
    sr = torch.bmm(lr_, W2r) - torch.bmm(li, W2i)
    si = torch.bmm(lr_, W2i) + torch.bmm(li, W2r)
    e = torch.exp(sr)
    yr, yi = e * torch.cos(si), e * torch.sin(si)
    # output unit: o = W3 y + b3
    W3r, W3i = p["W3r"][:, :, None], p["W3i"][:, :, None]
    o_r = (torch.bmm(yr, W3r) - torch.bmm(yi, W3i)).squeeze(-1) + p["b3r"][:, None]
    o_i = (torch.bmm(yr, W3i) + torch.bmm(yi, W3r)).squeeze(-1) + p["b3i"][:, None]
    return o_r, o_i


def complex_params(p: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The pair layout as complex tensors: ``W1, b1, W2, W3, b3`` with the restart dim."""
    return {k: torch.complex(p[k + "r"], p[k + "i"]) for k in ("W1", "b1", "W2", "W3", "b3")}


def product_unit(z: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Complex product units, eq. 2: ``exp(log(z) @ w.T)``; z (N, h1), w (h2, h1) complex."""
    return torch.exp(torch.log(z) @ w.transpose(0, 1))


def forward_complex(c: dict[str, torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """Complex output (R, N) with complex tensors, written as in the paper.

    ``c`` holds complex ``W1 (R, h1, n_in)``, ``b1 (R, h1)``, ``W2 (R, h2, h1)``,
    ``W3 (R, h2)``, ``b3 (R,)``; ``x`` is real (N, n_in).
    """
    xc = x.to(c["W1"].dtype)
    outs = []
    for r in range(c["W1"].shape[0]):
        z = xc @ c["W1"][r].T + c["b1"][r]            # summation units
        y = product_unit(z, c["W2"][r])               # product units, eq. 2
        outs.append(y @ c["W3"][r] + c["b3"][r])      # output summation unit
    return torch.stack(outs)


def cmse(target: torch.Tensor, out_r: torch.Tensor, out_i: torch.Tensor) -> torch.Tensor:
    """Eq. 6 per restart: mean over points of (y - y_hat)(y - y_hat)^* for a real target y."""
    return ((target - out_r) ** 2 + out_i ** 2).mean(dim=-1)


def n_parameters(h1: int, h2: int, n_in: int = 2) -> int:
    """Real parameter count of one CPUN (each complex parameter counts twice)."""
    return 2 * (h1 * n_in + h1 + h2 * h1 + h2 + 1)



def loss_and_grad_pairs(p: dict[str, torch.Tensor], x: torch.Tensor, y: torch.Tensor
                        ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """CMSE per restart (R,) and its gradient for every parameter, derived by hand.

    The same numbers as autograd through :func:`forward_pairs` and :func:`cmse` (a test
    checks it), with about half the passes over the (R, N, h2) product-unit tensors,
    which dominate the cost: the fast engine's inner loop.
    """
    N = x.shape[0]
    W1r, W1i, W2r, W2i = p["W1r"], p["W1i"], p["W2r"], p["W2i"]
    W3r, W3i = p["W3r"], p["W3i"]
    zr = torch.einsum("rhi,ni->rnh", W1r, x) + p["b1r"][:, None, :]
    zi = torch.einsum("rhi,ni->rnh", W1i, x) + p["b1i"][:, None, :]
    m2 = torch.clamp(zr * zr + zi * zi, min=LOG_EPS)
    L = 0.5 * torch.log(m2)
    A = torch.atan2(zi, zr)
    W2rT, W2iT = W2r.transpose(1, 2), W2i.transpose(1, 2)
    sr = torch.baddbmm(torch.bmm(L, W2rT), A, W2iT, alpha=-1.0)
    si = torch.baddbmm(torch.bmm(L, W2iT), A, W2rT)
    e = torch.exp(sr)
    yr = torch.cos(si).mul_(e)
    yi = torch.sin(si).mul_(e)
    del sr, si, e
    o_r = (torch.bmm(yr, W3r[:, :, None]) - torch.bmm(yi, W3i[:, :, None])).squeeze(-1) \
        + p["b3r"][:, None]
    o_i = (torch.bmm(yr, W3i[:, :, None]) + torch.bmm(yi, W3r[:, :, None])).squeeze(-1) \
        + p["b3i"][:, None]
    d_r = o_r - y
    loss = (d_r * d_r + o_i * o_i).mean(dim=-1)
    g_or = d_r * (2.0 / N)                      # (R, N)
    g_oi = o_i * (2.0 / N)
    G = torch.stack([g_or, g_oi], dim=1)        # (R, 2, N)
    # output unit
    YrYi_r = torch.bmm(G, yr)                   # (R, 2, h2): [g_or.yr, g_oi.yr]
    YrYi_i = torch.bmm(G, yi)                   # [g_or.yi, g_oi.yi]
    g_W3r = YrYi_r[:, 0] + YrYi_i[:, 1]
    g_W3i = YrYi_r[:, 1] - YrYi_i[:, 0]
    g_b3r, g_b3i = g_or.sum(-1), g_oi.sum(-1)
    # d loss / d y:  g_yr = g_or W3r + g_oi W3i ; g_yi = g_oi W3r - g_or W3i
    gor, goi = g_or[:, :, None], g_oi[:, :, None]
    w3r, w3i = W3r[:, None, :], W3i[:, None, :]
    g_yr = torch.addcmul(gor * w3r, goi, w3i)
    g_yi = torch.addcmul(goi * w3r, gor, w3i, value=-1.0)
    # through y = exp(s): g_sr = g_yr yr + g_yi yi ; g_si = g_yi yr - g_yr yi
    g_sr = g_yr * yr
    g_sr.addcmul_(g_yi, yi)
    g_si = g_yi.mul_(yr)
    g_si.addcmul_(g_yr, yi, value=-1.0)
    del g_yr, yr, yi
    g_srT, g_siT = g_sr.transpose(1, 2), g_si.transpose(1, 2)
    g_W2r = torch.bmm(g_srT, L) + torch.bmm(g_siT, A)
    g_W2i = torch.bmm(g_siT, L) - torch.bmm(g_srT, A)
    g_L = torch.baddbmm(torch.bmm(g_sr, W2r), g_si, W2i)
    g_A = torch.baddbmm(torch.bmm(g_si, W2r), g_sr, W2i, alpha=-1.0)
    # through log|z| and arg z
    g_zr = (g_L * zr - g_A * zi) / m2
    g_zi = (g_L * zi + g_A * zr) / m2
    grads = {
        "W1r": torch.einsum("rnh,ni->rhi", g_zr, x), "W1i": torch.einsum("rnh,ni->rhi", g_zi, x),
        "b1r": g_zr.sum(1), "b1i": g_zi.sum(1), "W2r": g_W2r, "W2i": g_W2i,
        "W3r": g_W3r, "W3i": g_W3i, "b3r": g_b3r, "b3i": g_b3i,
    }
    return loss, grads
