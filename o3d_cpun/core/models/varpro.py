"""Separable training of the CPUN (variable projection; Golub and Pereyra 1973).

The output layer is one complex summation unit with no activation (paper sec. 2.4), so
CMSE (eq. 6) is a linear least-squares loss in its weights and bias: for any first- and
product-layer weights the best output weights are one small complex solve,

    (Y^H Y / N + w D^H D / M + lambda I) c = Y^H r / N,

with ``Y`` the product units' values at the N training points (and a column of ones for
the bias), ``D`` their second differences at the bending stencil's M centres (the penalty
of :func:`.train.bending_penalty`, on ``o`` instead of ``|o|``, which is linear in ``c``)
and a small ridge ``lambda``. Every step solves it and moves only the inner weights by
Adam along the gradient of CMSE plus the bending penalty on ``|o|`` at the solved ``c``.
Without the penalty that is the exact gradient of the loss with ``c`` projected out (the
envelope theorem: the gradient in ``c`` vanishes at the solution; Kaufman's
simplification); with it, an approximation: the solve's penalty acts on ``o``, the
gradient's on ``|o|``, which agree where ``o`` is nearly real. Each restart keeps the
weights of its best held-out loss; at the end its output layer is solved once more on
every fitting point, the held-out ones included.

NumPy only; the restarts run in groups on the fit's threads, each with its own numbers,
so the thread count changes the time and not the result.
"""

from __future__ import annotations

import math
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from . import product_units as pu
from .schedule import LR_FINAL_FRACTION, BestTracker, linear_lr

__all__ = ["train_varpro", "solve_output", "RIDGE", "INNER"]

#: The ridge on the output weights, relative to the mean diagonal of Y^H Y / N (a unit
#: whose values are all tiny is then not given a huge weight to matter).
RIDGE = 1e-6
#: The precision the normal equations are formed in.
GRAM_DTYPE = np.float64
#: The inner (first- and product-layer) parameters, the ones the optimiser moves.
INNER = ("W1r", "W1i", "b1r", "b1i", "W2r", "W2i")
#: Adam's constants (``torch.optim.Adam``'s defaults).
BETAS = (0.9, 0.999)
ADAM_EPS = 1e-8


def solve_output(yy: np.ndarray, n_data: int, y: np.ndarray, bend_weight: float = 0.0,
                 ridge: float | None = None) -> tuple[dict, np.ndarray]:
    """The output weights that minimise CMSE (plus the linearised bending penalty and the
    ridge) for the product units' values ``yy`` ([Re y ; Im y], (R, 2 Nt, h2)) whose first
    ``n_data`` rows are the data's (targets ``y``) and the rest a bending stencil (five
    blocks of M). Returns the pair-layout ``W3r, W3i, b3r, b3i`` (float64) and a mask (R,)
    of the restarts whose values were not finite (their weights are zero).

    The normal equations are formed in real float64 arithmetic: with ``A = Yr + i Yi``,
    ``A^H A = (Yr^T Yr + Yi^T Yi) + i (Yr^T Yi - Yi^T Yr)`` and ``A^H r = Yr^T r - i Yi^T r``.
    """
    ridge = RIDGE if ridge is None else ridge
    R, two_nt, h2 = yy.shape
    nt = two_nt // 2
    n = int(n_data)
    m = (nt - n) // 5 if bend_weight > 0 else 0
    k = n + 2 * m
    # [[Yr, 1], [s Dr, 0], [Yi, 0], [s Di, 0]]: the real parts' rows, then the imaginary
    # parts', each the data's and then the stencil's second differences scaled so that
    # the Gram matrix adds the penalty's weight
    B = np.empty((R, 2 * k, h2 + 1), GRAM_DTYPE)
    for part, lo in ((0, 0), (k, nt)):
        B[:, part:part + n, :h2] = yy[:, lo:lo + n]
        if m:
            s5 = yy[:, lo + n:lo + nt - n + n].reshape(R, 5, m, h2)
            w = math.sqrt(bend_weight * n / m)
            B[:, part + n:part + n + m, :h2] = w * (s5[:, 1] + s5[:, 2] - 2.0 * s5[:, 0])
            B[:, part + n + m:part + k, :h2] = w * (s5[:, 3] + s5[:, 4] - 2.0 * s5[:, 0])
    B[..., h2] = 0.0
    B[:, :n, h2] = 1.0
    bad = ~np.isfinite(B).all(axis=(1, 2))
    B[bad] = 0.0
    Re, Im = B[:, :k], B[:, k:]
    S = np.matmul(B.transpose(0, 2, 1), B)                # Re^T Re + Im^T Im
    P = np.matmul(Re.transpose(0, 2, 1), Im)              # Re^T Im
    G = np.empty((R, h2 + 1, h2 + 1), np.complex128)
    G.real = S
    G.imag = P - P.transpose(0, 2, 1)
    G /= n
    yv = np.asarray(y, GRAM_DTYPE)
    rhs = np.empty((R, h2 + 1), np.complex128)
    rhs.real = np.matmul(yv, Re[:, :n]) / n
    rhs.imag = -np.matmul(yv, Im[:, :n]) / n
    scale = np.einsum("rii->r", G[:, :h2, :h2]).real / h2
    idx = np.arange(h2)
    G[:, idx, idx] += (ridge * np.maximum(scale, 1e-300))[:, None]
    G[bad] = np.eye(h2 + 1)
    try:
        c = np.linalg.solve(G, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:          # one singular matrix: the others as they were
        c = np.stack([_solve_one(g, b) for g, b in zip(G, rhs)])
    bad |= ~np.isfinite(c).all(axis=1)
    c[bad] = 0.0
    return {"W3r": c[:, :h2].real.copy(), "W3i": c[:, :h2].imag.copy(),
            "b3r": c[:, h2].real.copy(), "b3i": c[:, h2].imag.copy()}, bad


def _solve_one(g: np.ndarray, b: np.ndarray) -> np.ndarray:
    """One restart's normal equations: solved, or least squares where singular."""
    try:
        return np.linalg.solve(g[None], b[None, :, None])[0, :, 0]
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(g, b, rcond=None)[0]


@dataclass
class _Group:
    """The restarts of one thread: their weights, Adam's moments and the laid-out inputs."""

    a: dict
    work: pu.PairsWorkspace
    val: pu.PairsWorkspace | None
    full: pu.PairsWorkspace | None
    m: dict
    v: dict
    best: dict
    best_val: np.ndarray
    diverged: np.ndarray
    t: int = 0


class _Trainer:
    """The restarts split into one group per thread (:class:`_Group`), stepped at the same
    time: each group's numbers depend on its own restarts only, and every matrix product
    runs on one BLAS thread (:func:`train_varpro` sets it for the whole run), so the
    thread count changes the time and not the result."""

    def __init__(self, a: dict, x, y, x_val, y_val, bend, threads: int):
        R, h2 = a["W2r"].shape[:2]
        self.dtype = a["W2r"].dtype
        self.y = np.asarray(y, self.dtype)
        self.y_val = None if y_val is None else np.asarray(y_val, self.dtype)
        self.bend_weight = 0.0 if bend is None else float(bend[1])
        n = max(1, min(int(threads), R))
        bounds = np.linspace(0, R, n + 1).round().astype(int)
        self.slices = [slice(int(s), int(e)) for s, e in zip(bounds[:-1], bounds[1:])]

        def part(t, g):
            t = pu._array(t)
            return t if t.ndim == 2 else t[g]

        self.has_val = x_val is not None and np.shape(x_val)[-2] > 0
        self.groups = []
        for g in self.slices:
            k = g.stop - g.start
            ag = {key: np.ascontiguousarray(val[g]) for key, val in a.items()}
            xb = None if bend is None else part(bend[0], g)
            work = pu.PairsWorkspace(part(x, g), k, h2, xb)
            val = full = None
            if self.has_val:
                xg, xv = part(x, g), part(x_val, g)
                if xg.ndim != xv.ndim:
                    xg, xv = (np.broadcast_to(t, (k,) + t.shape[-2:]) for t in (xg, xv))
                val = pu.PairsWorkspace(xv, k, h2)
                full = pu.PairsWorkspace(np.concatenate([xg, xv], axis=-2), k, h2, xb)
            self.groups.append(_Group(ag, work, val, full,
                                      {key: np.zeros_like(ag[key]) for key in INNER},
                                      {key: np.zeros_like(ag[key]) for key in INNER},
                                      {key: v.copy() for key, v in ag.items()},
                                      np.full(k, np.inf), np.zeros(k, dtype=bool)))
        self.pool = ThreadPoolExecutor(n) if n > 1 else None

    def map(self, fn, *args):
        if self.pool is None:
            return [fn(g, *args) for g in self.groups]
        return [f.result() for f in [self.pool.submit(fn, g, *args) for g in self.groups]]

    def _step(self, g: _Group, lr: float, check: bool) -> tuple[np.ndarray, np.ndarray]:
        """One step of group ``g``: solve the output layer; with ``check`` measure the
        held-out loss of these weights (inf without a held-out set); then Adam on the
        inner weights. Returns the training and held-out CMSE (R_g,) at the solved layer."""
        w = g.work
        with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
            hidden = pu.hidden_arrays(g.a, w.x1, w.sr, w.si, w.y)
            out, bad = solve_output(w.y, self.y.shape[0], self.y, self.bend_weight)
            g.a.update(out)
            o_r, o_i = pu.output_arrays(g.a, w.y)
            loss, G = pu.cmse_cotangent(o_r, o_i, self.y,
                                        self.bend_weight if self.bend_weight > 0 else None)
            loss = np.where(bad, np.inf, np.asarray(loss, np.float64))
            # a restart that once produced no finite loss is out for good (the tracker's
            # rule): it keeps the weights of its last finite best
            g.diverged |= ~np.isfinite(loss)
            val = np.full(loss.shape, np.inf)
            if check:
                val = self._loss_at(g, g.val, self.y_val) if g.val is not None else loss
                val = np.where(bad | g.diverged, np.inf, val)
                better = val < g.best_val
                if better.any():
                    for k in g.a:
                        g.best[k][better] = g.a[k][better]
                    g.best_val = np.where(better, val, g.best_val)
            grads = pu.backward_arrays(g.a, w.x1, w.y, hidden, G)
            g.t += 1
            b1, b2 = BETAS
            c1, c2 = 1.0 - b1 ** g.t, 1.0 - b2 ** g.t
            for k in INNER:
                gk = np.nan_to_num(grads[k], nan=0.0, posinf=0.0, neginf=0.0)
                g.m[k] += (1.0 - b1) * (gk - g.m[k])
                g.v[k] *= b2
                g.v[k] += (1.0 - b2) * gk * gk
                g.a[k] -= (lr / c1) * g.m[k] / (np.sqrt(g.v[k] / c2) + ADAM_EPS)
        return loss, val

    @staticmethod
    def _loss_at(g: _Group, work: pu.PairsWorkspace, y: np.ndarray) -> np.ndarray:
        """CMSE (R_g,) of group ``g``'s current weights at ``work``'s inputs."""
        pu.hidden_arrays(g.a, work.x1, work.sr, work.si, work.y)
        o_r, o_i = pu.output_arrays(g.a, work.y)
        loss = ((o_r - y) ** 2 + o_i ** 2).mean(axis=-1).astype(np.float64)
        return np.where(np.isfinite(loss), loss, np.inf)

    def _resolve_full(self, g: _Group, a: dict) -> dict:
        """``a`` with its output layer solved on every fitting point, the held-out ones
        included (the bending rows as in training); a restart whose values are not
        finite keeps its output layer."""
        if g.full is None:
            return a
        y = np.concatenate([self.y, self.y_val])
        work = g.full
        with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
            pu.hidden_arrays(a, work.x1, work.sr, work.si, work.y)
            out, bad = solve_output(work.y, y.shape[0], y, self.bend_weight)
        res = dict(a)
        for k, val in out.items():
            keep = ~bad if val.ndim == 1 else ~bad[:, None]
            res[k] = np.where(keep, val, a[k])
        return res

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown()


def train_varpro(params: dict, x, y, x_val=None, y_val=None, *, steps: int, lr0: float,
                 patience: int, lr_final_fraction: float = LR_FINAL_FRACTION, eval_every: int = 5,
                 progress=None, bend: tuple | None = None, threads: int = 1):
    """Separable training (module docstring) of the CPUN's restarts in ``params`` (the pair
    layout, arrays or tensors, (R, ...)); ``x`` (N, d) or (R, N, d), ``y`` (N,), a held-out
    set ``x_val, y_val`` (or None), ``bend = (x_stencil, weight)`` as in
    :func:`.train.train_fast`. Adam on the inner weights for at most ``steps`` steps at a
    learning rate decayed linearly from ``lr0`` to ``lr_final_fraction`` of it; each restart
    keeps its weights at its best held-out loss (checked every ``eval_every`` steps) and
    training stops when none improved for ``patience`` steps. Returns a
    :class:`.schedule.TrainResult` whose ``params`` are float arrays."""
    t0 = time.perf_counter()
    dt = pu._array(params["W2r"]).dtype
    a = {k: np.array(pu._array(v), dtype=dt) for k, v in params.items()}
    R = a["W2r"].shape[0]
    track = BestTracker(R, steps)
    # one BLAS setting for every thread, made before any starts
    with pu.one_blas_thread():
        final, n = _run(_Trainer(a, x, y, x_val, y_val, bend, threads), track, steps, lr0,
                        lr_final_fraction, eval_every, patience, progress)
    out = {k: np.concatenate([f[k] for f in final]).astype(dt) for k in a}
    return track.result(out, n, time.perf_counter() - t0)


def _run(tr: _Trainer, track: BestTracker, steps: int, lr0: float,
         lr_final_fraction: float, eval_every: int, patience: int, progress):
    """:func:`train_varpro`'s loop over the steps: the final weights per group and the
    steps run; closes ``tr``'s threads."""
    step = -1
    try:
        for step in range(steps):
            lr = linear_lr(step, steps, lr0, lr_final_fraction)
            check = step % eval_every == 0 or step == steps - 1
            parts = tr.map(tr._step, lr, check)
            track.record(step, np.concatenate([q[0] for q in parts]))
            if check:
                # each group kept its best weights itself (_Trainer._step)
                track.check(step, np.concatenate([q[1] for q in parts]))
                if progress is not None:
                    progress(step + 1, steps, float(np.min(track.best_val)))
                if track.should_stop(step, patience):
                    break
        final = [tr._resolve_full(g, g.best) for g in tr.groups]
    finally:
        tr.close()
    return final, step + 1
