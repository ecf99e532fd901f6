"""Training as the paper trains (section 2.4): Adam on every weight, linear learning-rate
decay to 1 % (``solver="adam"``, ``preset="paper"``; the default CPUN fit is
:mod:`.varpro`). Needs torch (the ``[torch]`` extra).

Two engines:

``reference``
    The straightforward implementation: complex ``torch`` parameters, autograd through
    complex ``log`` and ``exp``, full batch, every epoch of ``epochs``, float64. It is
    kept as the slow, obviously-correct version the fast engine is checked against.

``fast``
    The same network on (real, imaginary) pairs of real numbers, several restarts as one
    batched program (the CPUN's loss and hand-derived gradient in NumPy, the restarts in
    groups on the fit's threads), a held-out share of the points for early stopping and
    for choosing the best restart. The caller subsamples the points (``max_fit_points``).
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import torch

from . import baselines, product_units
from .schedule import (LR_FINAL_FRACTION, BestTracker, TrainResult, linear_lr,
                       training_threads)

__all__ = ["FlatAdam", "RestartGroups", "TrainResult", "linear_lr", "train_fast",
           "train_reference", "forward_r", "network_loss", "bending_penalty",
           "training_threads"]


def forward_r(network: str, p: dict[str, torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """Predicted radius (R, N): |output| for the CPUN, the output for the ReLU networks."""
    if network == "cpun":
        o_r, o_i = product_units.forward_pairs(p, x)
        return torch.sqrt(o_r * o_r + o_i * o_i)
    return baselines.forward(p, x)


def network_loss(network: str, p: dict[str, torch.Tensor], x: torch.Tensor,
                 y: torch.Tensor) -> torch.Tensor:
    """Per-restart loss (R,): CMSE (eq. 6) for the CPUN, MSE (eq. 7) otherwise."""
    if network == "cpun":
        o_r, o_i = product_units.forward_pairs(p, x)
        return product_units.cmse(y, o_r, o_i)
    return baselines.mse(y, baselines.forward(p, x))


class FlatAdam:
    """Adam on one flat buffer that holds every parameter of every restart.

    The update is ``torch.optim.Adam``'s (betas 0.9 and 0.999, eps 1e-8, bias-corrected;
    a test checks the two agree), done as a few element-wise operations on one
    contiguous vector instead of a set per parameter tensor. It also keeps the fast
    engine off ``torch.optim``, whose first use in a process imports ``torch._dynamo``
    (1.9 s on a 2-core Xeon: ``python -m benchmarks.kernels``).

    ``views`` maps each parameter name to a view into the buffer, shaped as the parameter,
    so an update of the buffer is seen through them.
    """

    def __init__(self, params: dict[str, torch.Tensor], betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8):
        self.names = list(params)
        shapes = [params[k].shape for k in self.names]
        sizes = [params[k].numel() for k in self.names]
        self.flat = torch.cat([params[k].detach().reshape(-1) for k in self.names]).clone()
        self.views = {k: c.view(shape) for k, c, shape in
                      zip(self.names, self.flat.split(sizes), shapes)}
        self.m = torch.zeros_like(self.flat)
        self.v = torch.zeros_like(self.flat)
        self.betas = betas
        self.eps = eps
        self.t = 0

    def flatten(self, grads: dict[str, torch.Tensor]) -> torch.Tensor:
        """The gradients, one per parameter name, as one vector in the buffer's layout."""
        return torch.cat([grads[k].reshape(-1) for k in self.names])

    @torch.no_grad()
    def step(self, grad: torch.Tensor, lr: float) -> None:
        """One Adam update of the buffer with the flat gradient ``grad`` at rate ``lr``."""
        self.t += 1
        b1, b2 = self.betas
        self.m.lerp_(grad, 1.0 - b1)
        self.v.mul_(b2).addcmul_(grad, grad, value=1.0 - b2)
        denom = (self.v.sqrt() / math.sqrt(1.0 - b2 ** self.t)).add_(self.eps)
        self.flat.addcdiv_(self.m, denom, value=-lr / (1.0 - b1 ** self.t))


class RestartGroups:
    """The CPUN's loss and gradient (:func:`.product_units.loss_and_grad_pairs`) over the
    restarts, split into ``threads`` groups computed at the same time: NumPy releases the
    GIL in its matrix products and element-wise loops, and a restart's numbers do not
    depend on the others in its batch, so every thread count gives the same numbers (the
    BLAS itself runs on one thread: its own threads split the sums differently)."""

    def __init__(self, x: torch.Tensor, y: torch.Tensor, bend, restarts: int, h2: int,
                 threads: int = 1) -> None:
        n = max(1, min(int(threads), restarts))
        bounds = np.linspace(0, restarts, n + 1).round().astype(int)
        self.groups = [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        self.y, self.bend = y, bend

        def part(t, g):
            return t if t is None or t.dim() == 2 else t[g]

        bx = None if bend is None else bend[0]
        self.work = [product_units.PairsWorkspace(part(x, g), g.stop - g.start, h2,
                                                  part(bx, g)) for g in self.groups]
        self.pool = ThreadPoolExecutor(n) if n > 1 else None

    def __call__(self, p: dict[str, torch.Tensor]):
        """(loss (R,), gradients) at the parameters ``p``."""
        if self.pool is None:
            return product_units.loss_and_grad_pairs(p, None, self.y, self.bend, self.work[0])
        jobs = [self.pool.submit(product_units.loss_and_grad_pairs,
                                 {k: v[g] for k, v in p.items()}, None, self.y, self.bend, w)
                for g, w in zip(self.groups, self.work)]
        parts = [j.result() for j in jobs]
        return (torch.cat([q[0] for q in parts]),
                {k: torch.cat([q[1][k] for q in parts]) for k in parts[0][1]})

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


def train_fast(network: str, params: dict[str, torch.Tensor], x: torch.Tensor, y: torch.Tensor,
               x_val: torch.Tensor | None, y_val: torch.Tensor | None, *, epochs: int,
               lr0: float, patience: int, lr_final_fraction: float = LR_FINAL_FRACTION,
               eval_every: int = 10, progress=None,
               bend: tuple[torch.Tensor, float] | None = None, threads: int = 1) -> TrainResult:
    """Batched Adam over restarts on real tensors.

    Each restart keeps its weights at its best held-out loss; training stops when no
    restart improved for ``patience`` epochs.
    ``bend = (x_stencil, weight)`` adds :func:`bending_penalty` of the stencil inputs
    (``(5 M, d)`` or ``(R, 5 M, d)``: M centres, then their four neighbours, each block
    of M) times ``weight`` to the objective; the recorded losses exclude it too.
    ``threads``: the CPUN's restarts are computed in that many groups at once
    (:class:`RestartGroups`); the other networks run on torch's threads.
    """
    t0 = time.perf_counter()
    names = list(params)
    opt = FlatAdam(params)
    leaves = [opt.views[k] for k in names]
    R = leaves[0].shape[0]
    has_val = x_val is not None and x_val.shape[-2] > 0
    best = {k: v.detach().clone() for k, v in zip(names, leaves)}
    track = BestTracker(R, epochs)
    epoch = -1
    groups = None
    if network == "cpun":
        groups = RestartGroups(x, y, bend, R, opt.views["W2r"].shape[1], threads)
    try:
        for epoch in range(epochs):
            lr = linear_lr(epoch, epochs, lr0, lr_final_fraction)
            if network == "cpun":
                # hand-derived gradients (product_units.loss_and_grad_pairs): the backward
                # pass is three matrix products
                loss_r, grads = groups(opt.views)
            else:
                p = {k: t.detach().requires_grad_(True) for k, t in opt.views.items()}
                loss_r = network_loss(network, p, x, y)
                objective = loss_r if bend is None else \
                    loss_r + bend[1] * bending_penalty(network, p, bend[0])
                finite = torch.isfinite(objective)
                torch.where(finite, objective, torch.zeros_like(objective)).sum().backward()
                loss_r = loss_r.detach()
                grads = {k: t.grad for k, t in p.items()}
            grad = opt.flatten(grads)
            # a diverged restart must not stop the others: its gradients are zeroed
            grad.nan_to_num_(nan=0.0, posinf=0.0, neginf=0.0)
            opt.step(grad, lr)
            track.record(epoch, loss_r.detach().cpu().numpy().astype(np.float64))
            if epoch % eval_every == eval_every - 1 or epoch == epochs - 1:
                with torch.no_grad():
                    pe = dict(zip(names, leaves))
                    v = (network_loss(network, pe, x_val, y_val) if has_val
                         else network_loss(network, pe, x, y)).cpu().numpy().astype(np.float64)
                better = track.check(epoch, v)
                if better.any():
                    idx = torch.as_tensor(np.flatnonzero(better))
                    with torch.no_grad():
                        for k, t in zip(names, leaves):
                            best[k][idx] = t.detach()[idx]
                if progress is not None:
                    progress(epoch + 1, epochs, float(np.min(track.best_val)))
                if track.should_stop(epoch, patience, early=has_val):
                    break
    finally:
        if groups is not None:
            groups.close()
    return track.result(best, epoch + 1, time.perf_counter() - t0)


def bending_penalty(network: str, p: dict[str, torch.Tensor],
                    x_stencil: torch.Tensor) -> torch.Tensor:
    """Per restart (R,): the mean over M centres of the squared second differences of the
    radius along two tangent directions, ``(r+ + r- - 2 r0)^2`` summed over the two; the
    inputs are five blocks of M: the centres, then the neighbours +e1, -e1, +e2, -e2.
    Divided by the step to the fourth power it is the mean squared second derivative."""
    if network == "cpun":
        r = product_units.modulus(*product_units.forward_pairs(p, x_stencil))
    else:
        r = baselines.forward(p, x_stencil)
    return second_differences(r)


def second_differences(r: torch.Tensor) -> torch.Tensor:
    """:func:`bending_penalty` of the radii (R, 5 M) at the stencil's points."""
    d1, d2 = product_units.stencil_differences(r)
    return (d1 * d1 + d2 * d2).mean(-1)


def train_reference(network: str, params: dict[str, torch.Tensor], x: torch.Tensor,
                    y: torch.Tensor, *, epochs: int, lr0: float,
                    lr_final_fraction: float = LR_FINAL_FRACTION, progress=None,
                    bend: tuple[torch.Tensor, float] | None = None) -> TrainResult:
    """The straightforward implementation: full batch, every epoch, complex tensors for the
    CPUN (the paper's training)."""
    t0 = time.perf_counter()
    x = x.to(torch.float64)
    y = y.to(torch.float64)
    if network == "cpun":
        c = product_units.complex_params({k: v.to(torch.float64) for k, v in params.items()})
        leaves = {k: torch.nn.Parameter(v.clone()) for k, v in c.items()}
    else:
        leaves = {k: torch.nn.Parameter(v.to(torch.float64).clone()) for k, v in params.items()}
    opt = torch.optim.Adam(list(leaves.values()), lr=lr0)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda e: linear_lr(min(e, epochs - 1), epochs, 1.0, lr_final_fraction))
    R = next(iter(leaves.values())).shape[0]
    curve = np.empty((epochs, R))
    for epoch in range(epochs):
        opt.zero_grad(set_to_none=True)
        if network == "cpun":
            out = product_units.forward_complex(leaves, x)
            loss_r = ((y - out) * (y - out).conj()).real.mean(dim=-1)   # eq. 6
            objective = loss_r
            if bend is not None:
                ob = product_units.forward_complex(leaves, bend[0])
                objective = objective + bend[1] * second_differences(
                    product_units.modulus(ob.real, ob.imag))
        else:
            loss_r = baselines.mse(y, baselines.forward(leaves, x))     # eq. 7
            objective = loss_r if bend is None else \
                loss_r + bend[1] * bending_penalty(network, leaves, bend[0])
        objective.sum().backward()
        opt.step()
        sched.step()
        curve[epoch] = loss_r.detach().numpy()
        if progress is not None and (epoch % 10 == 9 or epoch == epochs - 1):
            progress(epoch + 1, epochs, float(curve[epoch].min()))
    if network == "cpun":
        out_p = {}
        for k, v in leaves.items():
            out_p[k + "r"] = v.detach().real.clone()
            out_p[k + "i"] = v.detach().imag.clone()
    else:
        out_p = {k: v.detach().clone() for k, v in leaves.items()}
    last = curve[-1].copy()
    diverged = ~np.isfinite(curve).all(axis=0)
    return TrainResult(params=out_p, train_curve=curve, val_curve=np.empty((0, R)),
                       val_epochs=np.empty(0, dtype=np.int64),
                       best_val=np.where(diverged, np.inf, last), diverged=diverged,
                       seconds=time.perf_counter() - t0, epochs_run=epochs)
