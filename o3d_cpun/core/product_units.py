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
           "product_unit", "n_parameters", "modulus", "stencil_differences", "LOG_EPS"]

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
    """Real and imaginary part of the output, each (R, N), for real inputs ``x``: (N, n_in),
    the same for every restart, or (R, N, n_in), one set per restart."""
    # layer 1: z = W1 x + b1 with real x
    spec = "rhi,ni->rnh" if x.dim() == 2 else "rhi,rni->rnh"
    zr = torch.einsum(spec, p["W1r"], x) + p["b1r"][:, None, :]
    zi = torch.einsum(spec, p["W1i"], x) + p["b1i"][:, None, :]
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


def modulus(o_r: torch.Tensor, o_i: torch.Tensor) -> torch.Tensor:
    """``|o|`` with a floor under the square root, so that its gradient stays finite at 0
    (the bending penalty differentiates the radius itself)."""
    return torch.sqrt(o_r * o_r + o_i * o_i + 1e-12)


def stencil_differences(r: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """The two second differences ``(r1 + r2 - 2 r0, r3 + r4 - 2 r0)``, each (R, M), of
    radii (R, 5 M) at a bending stencil: M centres, then their neighbours +e1, -e1, +e2,
    -e2, each block of M (``regressor.bending_stencil``)."""
    r = r.reshape(r.shape[0], 5, -1)
    return r[:, 1] + r[:, 2] - 2.0 * r[:, 0], r[:, 3] + r[:, 4] - 2.0 * r[:, 0]


def n_parameters(h1: int, h2: int, n_in: int = 2) -> int:
    """Real parameter count of one CPUN (each complex parameter counts twice)."""
    return 2 * (h1 * n_in + h1 + h2 * h1 + h2 + 1)


def _pair_columns(ar: torch.Tensor, ai: torch.Tensor,
                  dim: int) -> tuple[torch.Tensor, torch.Tensor]:
    """For a complex matrix ``a = ar + i ai``: the two real matrices ``[ar; -ai]`` and
    ``[ai; ar]`` stacked along ``dim``, so that ``[xr, xi] @ first`` and ``[xr, xi] @ second``
    are the real and imaginary parts of ``x @ a``."""
    return torch.cat([ar, -ai], dim=dim), torch.cat([ai, ar], dim=dim)


def loss_and_grad_pairs(p: dict[str, torch.Tensor], x: torch.Tensor, y: torch.Tensor,
                        bend: tuple[torch.Tensor, float] | None = None
                        ) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """CMSE per restart (R,) and its gradient for every parameter, derived by hand.

    ``bend = (x_stencil, weight)`` adds ``weight`` times the bending penalty of the
    stencil inputs (:func:`.train.bending_penalty`) to the objective whose gradient is
    returned; the stencil's points ride in the same forward and backward pass as the
    data's, their cotangent that of the penalty through ``r = |o|``. The returned loss
    is the CMSE alone.

    The same numbers as autograd through :func:`forward_pairs` and :func:`cmse` (a test
    checks it). Gradients are written in the pair convention ``g = dL/d re + i dL/d im``;
    for a holomorphic step ``w = f(u)`` that is ``g_u = g_w conj(f'(u))``. With
    ``y = exp(L W2^T)`` and ``o = y W3 + b3`` the chain rule gives, per restart,

    * ``g_W3 = conj(y^T conj(g_o))``,
    * ``g_W2 = conj(W3 * (y^T (conj(g_o) * L)))``  (W3 broadcast over the h1 columns),
    * ``g_L  = g_o * conj(y (W3 * W2))``,

    so the backward pass is three matrix products over the (R, N, h2) product-unit
    tensors and no element-wise work on them: the forward pass's ``exp``, ``cos`` and
    ``sin`` are the only element-wise passes at that size. This is the fast engine's inner
    loop.
    """
    N = x.shape[-2]          # x: (N, n_in), or (R, N, n_in) with inputs per restart
    if bend is not None:
        xb = bend[0]
        if x.dim() != xb.dim():
            R = p["W1r"].shape[0]
            x = x.expand(R, -1, -1) if x.dim() == 2 else x
            xb = xb.expand(R, -1, -1) if xb.dim() == 2 else xb
        x = torch.cat([x, xb], dim=-2)
    h1 = p["W2r"].shape[2]
    W2r, W2i = p["W2r"], p["W2i"]
    W3r, W3i = p["W3r"][:, :, None], p["W3i"][:, :, None]       # (R, h2, 1)
    # layer 1 for both parts in one product: [x, 1] @ [[W1r^T, W1i^T], [b1r, b1i]]
    x1 = torch.cat([x, torch.ones_like(x[..., :1])], dim=-1)   # ([R,] N, n_in + 1)
    w1 = torch.cat([torch.cat([p["W1r"], p["b1r"][:, :, None]], dim=2),
                    torch.cat([p["W1i"], p["b1i"][:, :, None]], dim=2)], dim=1)
    z = torch.matmul(x1, w1.transpose(1, 2))                   # [zr, zi] (R, N, 2 h1)
    zr, zi = z[..., :h1], z[..., h1:]
    m2 = torch.clamp(zr * zr + zi * zi, min=LOG_EPS)
    Lr = 0.5 * torch.log(m2)                                    # log|z|
    Li = torch.atan2(zi, zr)                                    # arg z
    Lp = torch.cat([Lr, Li], dim=2)                             # (R, N, 2 h1)
    # s = L W2^T on pairs, then y = exp(s)
    w2_re, w2_im = _pair_columns(W2r.transpose(1, 2), W2i.transpose(1, 2), dim=1)
    sr = torch.bmm(Lp, w2_re)                                   # (R, N, h2)
    si = torch.bmm(Lp, w2_im)
    e = torch.exp(sr)
    del sr
    yr = torch.cos(si).mul_(e)
    yi = torch.sin(si).mul_(e)
    del si, e
    # o = y W3 + b3: [o_r, o_i] = yr [W3r, W3i] + yi [-W3i, W3r]
    out = torch.baddbmm(torch.bmm(yr, torch.cat([W3r, W3i], dim=2)), yi,
                      torch.cat([-W3i, W3r], dim=2))            # (R, N, 2)
    o_r = out[..., 0] + p["b3r"][:, None]
    o_i = out[..., 1] + p["b3i"][:, None]
    d_r = o_r[:, :N] - y
    loss = (d_r * d_r + o_i[:, :N] * o_i[:, :N]).mean(dim=-1)
    g_or = d_r * (2.0 / N)                                      # (R, N)
    g_oi = o_i[:, :N] * (2.0 / N)
    if bend is not None:
        # the penalty mean((r1 + r2 - 2 r0)^2 + (r3 + r4 - 2 r0)^2) over M centres, and
        # its cotangent on o through r = |o|: dP/dr * o / r
        sr_, si_ = o_r[:, N:], o_i[:, N:]
        rb = modulus(sr_, si_)
        d1, d2 = stencil_differences(rb)
        c = 2.0 * bend[1] / d1.shape[1]
        g_r = torch.cat([-2.0 * c * (d1 + d2), c * d1, c * d1, c * d2, c * d2], dim=1)
        g_r = g_r / rb
        g_or = torch.cat([g_or, g_r * sr_], dim=1)
        g_oi = torch.cat([g_oi, g_r * si_], dim=1)
    # output unit: g_W3 = conj(y^T conj(g_o))
    G = torch.stack([g_or, g_oi], dim=1)                        # (R, 2, N)
    GYr = torch.bmm(G, yr)                                      # [g_or.yr ; g_oi.yr]
    GYi = torch.bmm(G, yi)                                      # [g_or.yi ; g_oi.yi]
    g_W3r = GYr[:, 0] + GYi[:, 1]
    g_W3i = GYr[:, 1] - GYi[:, 0]
    # exponents: P = y^T M with M = conj(g_o) * L, then g_W2 = conj(W3 * P)
    gr, gi = g_or[:, :, None], g_oi[:, :, None]
    Mp = torch.addcmul(gr * Lp, gi, torch.cat([Li, -Lr], dim=2))   # [Mr, Mi] (R, N, 2 h1)
    Br = torch.bmm(yr.transpose(1, 2), Mp)                      # (R, h2, 2 h1)
    Bi = torch.bmm(yi.transpose(1, 2), Mp)
    Pr = Br[..., :h1] - Bi[..., h1:]
    Pi = Br[..., h1:] + Bi[..., :h1]
    g_W2r = W3r * Pr - W3i * Pi
    g_W2i = -(W3r * Pi + W3i * Pr)
    # logarithms: g_L = g_o * conj(y V) with V = W3 * W2
    Vr = W3r * W2r - W3i * W2i
    Vi = W3r * W2i + W3i * W2r
    Q = torch.baddbmm(torch.bmm(yr, torch.cat([Vr, Vi], dim=2)), yi,
                      torch.cat([-Vi, Vr], dim=2))              # [Re, Im] of y V
    Qr, Qi = Q[..., :h1], -Q[..., h1:]                          # conj(y V)
    g_Lr = gr * Qr - gi * Qi
    g_Li = gr * Qi + gi * Qr
    # through log z (derivative 1/z): g_z = g_L z / |z|^2
    inv = 1.0 / m2
    g_z = torch.cat([(g_Lr * zr - g_Li * zi) * inv, (g_Lr * zi + g_Li * zr) * inv], dim=2)
    g_w1 = torch.matmul(g_z.transpose(1, 2), x1)               # (R, 2 h1, n_in + 1)
    n_in = x.shape[-1]
    grads = {
        "W1r": g_w1[:, :h1, :n_in], "W1i": g_w1[:, h1:, :n_in],
        "b1r": g_w1[:, :h1, n_in], "b1i": g_w1[:, h1:, n_in], "W2r": g_W2r, "W2i": g_W2i,
        "W3r": g_W3r, "W3i": g_W3i, "b3r": g_or.sum(-1), "b3i": g_oi.sum(-1),
    }
    return loss, grads
