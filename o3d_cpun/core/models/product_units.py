"""The complex-valued product-unit network of paper section 2.4 (Fig. 3a).

Architecture, for inputs x = (theta, phi):

* layer 1, ``h1`` complex summation units, linear:          z = W1 x + b1
* layer 2, ``h2`` complex product units (eq. 2):            y_k = exp(sum_j W2_kj log z_j)
  with the principal complex logarithm log z = log|z| + i arg z (so log x = log|x| + i pi
  for a negative real x);
* output, one complex summation unit, no activation:        o = W3 y + b3
* prediction r_hat = |o|; loss: the complex MSE of eq. 6, mean (r - o)(r - o)^*.

Three implementations of the same function share one parameter layout and one
initialiser:

* :func:`forward_complex` uses complex tensors, exactly as written above. It is the
  ``engine="reference"`` path and the obviously-correct version tests compare against.
* :func:`forward_pairs` computes the same numbers on (real, imaginary) pairs of real
  tensors with a leading "restart" dimension, differentiable by autograd: the held-out
  loss of the fast engine and the check of the hand-derived gradient.
* :func:`loss_and_grad_pairs` (training) and :func:`predict_radius` (prediction) run the
  pair arithmetic in NumPy, several initialisations as one batched program
  (``engine="fast"``), the backward pass derived by hand.

Parameters are a dict of real tensors with a leading restart dimension ``R``:
``W1r, W1i (R, h1, n_in)``, ``b1r, b1i (R, h1)``, ``W2r, W2i (R, h2, h1)``,
``W3r, W3i (R, h2)``, ``b3r, b3i (R,)``.
"""

from __future__ import annotations

import sys
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:                      # torch is needed by the torch paths only
    import torch

__all__ = ["init_params", "init_arrays", "forward_pairs", "forward_complex", "cmse", "complex_params",
           "product_unit", "n_parameters", "loss_and_grad_pairs", "PairsWorkspace",
           "predict_radius", "one_blas_thread", "modulus",
           "stencil_differences", "LOG_EPS"]

#: |z|^2 is floored here before the logarithm so that a unit exactly at z = 0 gives a large
#: negative log instead of -inf (whose gradient would poison training).
LOG_EPS = 1e-30


def init_params(generator: torch.Generator, restarts: int, n_in: int, h1: int, h2: int,
                dtype: "torch.dtype | None" = None) -> dict[str, torch.Tensor]:
    """Random initial weights for ``restarts`` independent networks.

    First-layer units start near z = 1 (b1 = 1 + noise, small W1), so log z starts near 0
    and the product units start as mild power laws y ~ prod z_j^{w} rather than
    overflowing; the exponents W2 and output weights W3 start small. Imaginary parts
    start at a tenth of the real parts' scale: the target is real and the paper observes
    the imaginary parts converging toward zero.
    """
    import torch
    dtype = torch.float64 if dtype is None else dtype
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


def init_arrays(rng: np.random.Generator, restarts: int, n_in: int, h1: int, h2: int,
                dtype=np.float64) -> dict[str, np.ndarray]:
    """:func:`init_params`' initialisation (the same scales) drawn with a NumPy generator, as
    arrays: the separable solver's start, which needs no torch."""
    R = restarts
    scales = {"W1r": (0.5, (R, h1, n_in)), "W1i": (0.05, (R, h1, n_in)),
              "b1r": (0.5, (R, h1)), "b1i": (0.05, (R, h1)),
              "W2r": (0.1, (R, h2, h1)), "W2i": (0.01, (R, h2, h1)),
              "W3r": (0.1, (R, h2)), "W3i": (0.01, (R, h2)),
              "b3r": (0.1, (R,)), "b3i": (0.01, (R,))}
    p = {k: s * rng.standard_normal(shape) for k, (s, shape) in scales.items()}
    p["b1r"] += 1.0
    return {k: v.astype(dtype) for k, v in p.items()}


def forward_pairs(p: dict[str, torch.Tensor], x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Real and imaginary part of the output, each (R, N), for real inputs ``x``: (N, n_in),
    the same for every restart, or (R, N, n_in), one set per restart."""
    import torch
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
    import torch
    return {k: torch.complex(p[k + "r"], p[k + "i"]) for k in ("W1", "b1", "W2", "W3", "b3")}


def product_unit(z: torch.Tensor, w: torch.Tensor) -> torch.Tensor:
    """Complex product units, eq. 2: ``exp(log(z) @ w.T)``; z (N, h1), w (h2, h1) complex."""
    import torch
    return torch.exp(torch.log(z) @ w.transpose(0, 1))


def forward_complex(c: dict[str, torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """Complex output (R, N) with complex tensors, written as in the paper.

    ``c`` holds complex ``W1 (R, h1, n_in)``, ``b1 (R, h1)``, ``W2 (R, h2, h1)``,
    ``W3 (R, h2)``, ``b3 (R,)``; ``x`` is real (N, n_in).
    """
    import torch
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
    import torch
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


class PairsWorkspace:
    """The inputs of :func:`loss_and_grad_pairs` laid out once, and its large buffers, for a
    training loop that calls it every epoch with the same inputs.

    ``x``: (N, n_in) or (R, N, n_in); ``bend_x``: the bending stencil's inputs, (5 M, n_in)
    or (R, 5 M, n_in), appended after the data's rows. Arrays or CPU tensors; the dtype is
    ``x``'s.
    """

    def __init__(self, x, restarts: int, h2: int, bend_x=None) -> None:
        x = _array(x)
        dt = x.dtype
        if x.ndim == 2:
            x = np.broadcast_to(x, (restarts,) + x.shape)
        if bend_x is not None:
            xb = _array(bend_x).astype(dt, copy=False)
            if xb.ndim == 2:
                xb = np.broadcast_to(xb, (restarts,) + xb.shape)
            x = np.concatenate([x, xb], axis=1)
        self.n_points = int(x.shape[1])
        #: [x, 1] per restart, (R, N + 5 M, n_in + 1)
        self.x1 = np.concatenate([x, np.ones(x.shape[:2] + (1,), dt)], axis=2)
        self.sr = np.empty((restarts, self.n_points, h2), dt)
        self.si = np.empty_like(self.sr)
        self.y = np.empty((restarts, 2 * self.n_points, h2), dt)   # [Re y ; Im y] by rows
        self.dtype = dt


_BLAS = None


def one_blas_thread():
    """A context in which NumPy's BLAS runs on one thread: a BLAS on more threads may split
    its sums differently, and the numbers would depend on the thread count (the fit's
    parallelism is its restart groups instead, :class:`.train.RestartGroups`)."""
    global _BLAS
    from threadpoolctl import ThreadpoolController
    if _BLAS is None:
        _BLAS = ThreadpoolController()          # finds the libraries once (about 1 ms)
    return _BLAS.limit(limits=1, user_api="blas")


def _array(t) -> np.ndarray:
    """A NumPy view of a CPU tensor (or the array itself); torch is not imported for it."""
    torch = sys.modules.get("torch")
    if torch is not None and isinstance(t, torch.Tensor):
        return t.detach().numpy()
    return np.asarray(t)


def _forward_arrays(a: dict, x1: np.ndarray, sr: np.ndarray, si: np.ndarray,
                    yy: np.ndarray) -> tuple:
    """The forward pass on arrays ``a`` (the pair layout) at inputs ``x1 = [x, 1]`` (R, N,
    n_in + 1), into the buffers ``sr`` (left holding exp(Re s)), ``si`` (R, N, h2) and ``yy``
    (R, 2 N, h2, [Re y ; Im y]); returns ``zr, zi, |z|^2, [log|z|, arg z], o_r, o_i``.
    Call under ``np.errstate`` that ignores overflow."""
    hidden = hidden_arrays(a, x1, sr, si, yy)
    return hidden + output_arrays(a, yy)


def hidden_arrays(a: dict, x1: np.ndarray, sr: np.ndarray, si: np.ndarray,
                  yy: np.ndarray) -> tuple:
    """The two hidden layers of :func:`_forward_arrays`: fills ``yy`` with the product
    units' values [Re y ; Im y] (R, 2 N, h2) and returns ``zr, zi, |z|^2, [log|z|, arg z]``."""
    W2r, W2i = a["W2r"], a["W2i"]
    R, h2, h1 = W2r.shape
    N, dt = x1.shape[1], x1.dtype
    # layer 1 for both parts in one product: [x, 1] @ [[W1r^T, W1i^T], [b1r, b1i]]
    w1 = np.empty((R, x1.shape[2], 2 * h1), dt)
    w1[:, :-1, :h1] = a["W1r"].transpose(0, 2, 1)
    w1[:, :-1, h1:] = a["W1i"].transpose(0, 2, 1)
    w1[:, -1, :h1], w1[:, -1, h1:] = a["b1r"], a["b1i"]
    z = np.matmul(x1, w1)                                       # [zr, zi] (R, N, 2 h1)
    zr, zi = z[..., :h1], z[..., h1:]
    m2 = np.maximum(zr * zr + zi * zi, LOG_EPS)
    L = np.empty((R, N, 2 * h1), dt)                            # [log|z|, arg z]
    np.log(m2, out=L[..., :h1])
    L[..., :h1] *= 0.5
    np.arctan2(zi, zr, out=L[..., h1:])
    # s = L W2^T on pairs, then y = exp(s)
    W2rT, W2iT = W2r.transpose(0, 2, 1), W2i.transpose(0, 2, 1)
    np.matmul(L, np.concatenate([W2rT, -W2iT], axis=1), out=sr)
    np.matmul(L, np.concatenate([W2iT, W2rT], axis=1), out=si)
    np.exp(sr, out=sr)
    yr, yi = yy[:, :N], yy[:, N:]
    np.cos(si, out=yr)
    yr *= sr
    np.sin(si, out=yi)
    yi *= sr
    return zr, zi, m2, L


def output_arrays(a: dict, yy: np.ndarray) -> tuple:
    """The output unit ``o = W3 y + b3`` (real and imaginary parts, each (R, N)) of the
    product units' values ``yy`` ([Re y ; Im y], (R, 2 N, h2))."""
    N = yy.shape[1] // 2
    # the rows of [yr ; yi] @ [W3r, W3i], recombined
    T = np.matmul(yy, np.stack([a["W3r"], a["W3i"]], axis=-1).astype(yy.dtype, copy=False))
    o_r = T[:, :N, 0] - T[:, N:, 1] + a["b3r"][:, None]
    o_i = T[:, :N, 1] + T[:, N:, 0] + a["b3i"][:, None]
    return o_r, o_i


#: Points per block of :func:`predict_radius` (its four buffers of 4 restarts x 8,192
#: points x 120 units take 63 MB in float32).
PREDICT_CHUNK = 8192


def predict_radius(p: dict, x) -> np.ndarray:
    """``|o|`` (R, N) as float64 at inputs ``x`` ((N, n_in) or (R, N, n_in)), with no
    gradient: the NumPy forward pass of :func:`loss_and_grad_pairs`, in blocks of
    ``PREDICT_CHUNK`` points; inf or NaN where a restart overflows."""
    a = {k: _array(v) for k, v in p.items()}
    R, h2 = a["W2r"].shape[:2]
    x = _array(x)
    n = x.shape[-2]
    out = np.empty((R, n))
    dt = a["W2r"].dtype
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"), \
            one_blas_thread():
        for s in range(0, n, PREDICT_CHUNK):
            xs = x[..., s:s + PREDICT_CHUNK, :].astype(dt, copy=False)
            if xs.ndim == 2:
                xs = np.broadcast_to(xs, (R,) + xs.shape)
            k = xs.shape[1]
            x1 = np.concatenate([xs, np.ones((R, k, 1), dt)], axis=2)
            sr, si = np.empty((R, k, h2), dt), np.empty((R, k, h2), dt)
            o_r, o_i = _forward_arrays(a, x1, sr, si, np.empty((R, 2 * k, h2), dt))[4:]
            out[:, s:s + k] = np.sqrt(o_r.astype(np.float64) ** 2 + o_i.astype(np.float64) ** 2)
    return out


def loss_and_grad_pairs(p: dict, x, y, bend: tuple | None = None,
                        work: PairsWorkspace | None = None):
    """CMSE per restart (R,) and its gradient for every parameter, derived by hand.

    ``p``: the pair-layout parameters (tensors or arrays, :func:`init_params`); ``x``:
    (N, n_in) or (R, N, n_in), ``y``: (N,). ``bend = (x_stencil, weight)`` adds ``weight``
    times the bending penalty of the stencil inputs (:func:`.train.bending_penalty`) to
    the objective whose gradient is returned; the stencil's points ride in the same
    forward and backward pass as the data's, their cotangent that of the penalty through
    ``r = |o|``. The returned loss is the CMSE alone. ``work``: the inputs laid out once
    (:class:`PairsWorkspace` of ``x`` and the stencil); then ``x`` and ``bend[0]`` are not
    read. Returns CPU tensors of the inputs' dtype.

    The same numbers as autograd through :func:`forward_pairs` and :func:`cmse` (a test
    checks it). Gradients are written in the pair convention ``g = dL/d re + i dL/d im``;
    for a holomorphic step ``w = f(u)`` that is ``g_u = g_w conj(f'(u))``. With
    ``y = exp(L W2^T)`` and ``o = y W3 + b3`` the chain rule gives, per restart,

    * ``g_W3 = conj(y^T conj(g_o))``,
    * ``g_W2 = conj(W3 * (y^T (conj(g_o) * L)))``  (W3 broadcast over the h1 columns),
    * ``g_L  = g_o * conj(y (W3 * W2))``,

    so the backward pass is matrix products over the (R, N, h2) product-unit values and
    no element-wise work on them: the forward pass's ``exp``, ``cos`` and ``sin`` are the
    only element-wise passes at that size. The real and imaginary parts of ``y`` are kept
    one above the other (rows), so that each product with them is one matrix product.
    This is the fast engine's inner loop; it runs in NumPy, whose matrix products and
    transcendental functions on these small shapes took under half torch's time
    (``python -m benchmarks.kernels``).
    """
    import torch
    a = {k: _array(v) for k, v in p.items()}
    R, h2 = a["W2r"].shape[:2]
    if work is None:
        work = PairsWorkspace(x, R, h2, None if bend is None else bend[0])
    yt = _array(y).astype(work.dtype, copy=False)
    x1 = work.x1
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        zr, zi, m2, L, o_r, o_i = _forward_arrays(a, x1, work.sr, work.si, work.y)
        loss, G = cmse_cotangent(o_r, o_i, yt, None if bend is None else float(bend[1]))
        grads = backward_arrays(a, x1, work.y, (zr, zi, m2, L), G)
    grads = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in grads.items()}
    return torch.from_numpy(np.asarray(loss)), grads


def cmse_cotangent(o_r: np.ndarray, o_i: np.ndarray, y: np.ndarray,
                   bend_weight: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """CMSE (R,) of the outputs' first ``N = len(y)`` rows and the cotangent ``G`` (R, 2,
    Nt) of the objective on the outputs ([d/d Re o ; d/d Im o]); rows past ``N`` are a
    bending stencil (five blocks of M) whose penalty, times ``bend_weight``, is in the
    objective (through ``r = |o|``) but not in the returned loss."""
    R, Nt = o_r.shape
    N = y.shape[-1]
    d_r = o_r[:, :N] - y
    loss = (d_r * d_r + o_i[:, :N] * o_i[:, :N]).mean(axis=-1)
    G = np.empty((R, 2, Nt), o_r.dtype)                         # [g_or ; g_oi]
    G[:, 0, :N] = d_r * (2.0 / N)
    G[:, 1, :N] = o_i[:, :N] * (2.0 / N)
    if bend_weight is None and Nt > N:
        G[:, :, N:] = 0.0                      # stencil rows without a penalty
    elif bend_weight is not None and Nt > N:
        # the penalty mean((r1 + r2 - 2 r0)^2 + (r3 + r4 - 2 r0)^2) over M centres, and
        # its cotangent on o through r = |o|: dP/dr * o / r
        br, bi = o_r[:, N:], o_i[:, N:]
        rb = np.sqrt(br * br + bi * bi + 1e-12)
        r5 = rb.reshape(R, 5, -1)
        d1 = r5[:, 1] + r5[:, 2] - 2.0 * r5[:, 0]
        d2 = r5[:, 3] + r5[:, 4] - 2.0 * r5[:, 0]
        c = 2.0 * bend_weight / d1.shape[1]
        g_r = np.concatenate([-2.0 * c * (d1 + d2), c * d1, c * d1, c * d2, c * d2],
                             axis=1) / rb
        G[:, 0, N:] = g_r * br
        G[:, 1, N:] = g_r * bi
    return loss, G


def backward_arrays(a: dict, x1: np.ndarray, yy: np.ndarray, hidden: tuple,
                    G: np.ndarray) -> dict:
    """Every parameter's gradient (arrays, the pair layout) from the cotangent ``G`` (R, 2,
    Nt) on the outputs, given the forward pass's inputs ``x1``, product units ``yy`` and
    ``hidden = (zr, zi, |z|^2, L)`` (:func:`hidden_arrays`); see :func:`loss_and_grad_pairs`."""
    W2r, W2i, W3r, W3i = a["W2r"], a["W2i"], a["W3r"], a["W3i"]
    R, h2, h1 = W2r.shape
    zr, zi, m2, L = hidden
    dt = x1.dtype
    Nt = x1.shape[1]
    Lr, Li = L[..., :h1], L[..., h1:]
    yr, yi = yy[:, :Nt], yy[:, Nt:]
    W3r = W3r.astype(dt, copy=False)
    W3i = W3i.astype(dt, copy=False)
    gr, gi = G[:, 0, :, None], G[:, 1, :, None]
    # output unit: g_W3 = conj(y^T conj(g_o))
    GYr, GYi = np.matmul(G, yr), np.matmul(G, yi)               # (R, 2, h2) each
    g_W3r = GYr[:, 0] + GYi[:, 1]
    g_W3i = GYr[:, 1] - GYi[:, 0]
    # exponents: P = y^T M with M = conj(g_o) * L, then g_W2 = conj(W3 * P);
    # [Pr, Pi] = [yr ; yi]^T @ [[Mr, Mi], [-Mi, Mr]]
    Mb = np.empty((R, 2 * Nt, 2 * h1), dt)
    Mr, Mi = Mb[:, :Nt, :h1], Mb[:, :Nt, h1:]
    np.multiply(gr, Lr, out=Mr)
    Mr += gi * Li
    np.multiply(gr, Li, out=Mi)
    Mi -= gi * Lr
    np.negative(Mi, out=Mb[:, Nt:, :h1])
    Mb[:, Nt:, h1:] = Mr
    P = np.matmul(yy.transpose(0, 2, 1), Mb)                    # (R, h2, 2 h1)
    Pr, Pi = P[..., :h1], P[..., h1:]
    w3r, w3i = W3r[:, :, None], W3i[:, :, None]
    g_W2r = w3r * Pr - w3i * Pi
    g_W2i = -(w3r * Pi + w3i * Pr)
    # logarithms: g_L = g_o * conj(y V) with V = W3 * W2
    V = np.concatenate([w3r * W2r - w3i * W2i, w3r * W2i + w3i * W2r], axis=2)
    Q = np.matmul(yy, V)                                        # rows: yr [Vr, Vi]; yi [..]
    Qr = Q[:, :Nt, :h1] - Q[:, Nt:, h1:]                        # Re(y V)
    Qi = -(Q[:, :Nt, h1:] + Q[:, Nt:, :h1])                     # Im of conj(y V)
    g_Lr = gr * Qr - gi * Qi
    g_Li = gr * Qi + gi * Qr
    # through log z (derivative 1/z): g_z = g_L z / |z|^2
    inv = 1.0 / m2
    g_z = np.empty((R, Nt, 2 * h1), dt)
    g_z[..., :h1] = (g_Lr * zr - g_Li * zi) * inv
    g_z[..., h1:] = (g_Lr * zi + g_Li * zr) * inv
    g_w1 = np.matmul(g_z.transpose(0, 2, 1), x1)                # (R, 2 h1, n_in + 1)
    g_b3 = G.sum(axis=-1)                                       # (R, 2)
    n_in = x1.shape[2] - 1
    return {"W1r": g_w1[:, :h1, :n_in], "W1i": g_w1[:, h1:, :n_in],
            "b1r": g_w1[:, :h1, n_in], "b1i": g_w1[:, h1:, n_in], "W2r": g_W2r,
            "W2i": g_W2i, "W3r": g_W3r, "W3i": g_W3i, "b3r": g_b3[:, 0], "b3i": g_b3[:, 1]}
