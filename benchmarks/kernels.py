"""Per-call timings behind the fast engine's design (docs/RESULTS.md, speed section).

On the product-unit tensors of a default fit (4 restarts, 1,080 points, 120 units,
float32) it times, best of several repeats, in one process:

* one loss-and-gradient call of the fast engine (``product_units.loss_and_grad_pairs``);
* one whole epoch at the defaults as a fit runs it (the call with the bending stencil's
  640 points, the restarts in ``--threads`` groups, ``train.RestartGroups``, then the flat
  Adam step; torch and the BLAS on one thread), its floating-point work counted from the layer sizes, a square
  single-precision matrix product of the same work on ``--threads`` threads (the
  machine's measured peak for it) and the ratio of the two times;
* the epoch's largest steps in torch and in NumPy (both on one thread): the exponents'
  batched matrix product (4 x 1,720 x 20 by 20 x 120) and ``sin`` and ``exp`` of the
  4 x 1,720 x 120 product-unit values, which is why the loss and gradient run in NumPy;
* ``exp`` of a real tensor against ``exp`` of a complex64 one, and ``torch.polar``;
* the thin-plate spline on directions (``spline.ThinPlateSpline``) against scipy's
  ``RBFInterpolator`` of the same function: 50,000 evaluations on a 2,000-point support
  (the residual spline's size in the fast preset), best of 3;
* the spherical-harmonics basis at degree 16 on 20,000 directions (``network="sh"``), by
  recurrence (``harmonics.real_sph_basis``) and by one
  ``scipy.special.sph_harm_y`` call per column (``real_sph_basis_reference``), best of 3;
* in a fresh interpreter that has imported torch, the time ``torch.optim.Adam``'s first use
  takes (it imports ``torch._dynamo``), which ``train.FlatAdam`` avoids.

Prints one line per measure (name and milliseconds, the last in seconds).

    python -m benchmarks.kernels [--threads 2] [--json out/kernels.json]
        [--calls 30] [--repeats 10]
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time

import numpy as np
import torch

from o3d_cpun.atomic import write_text
from o3d_cpun.core.models import product_units as pu

R, N, H1, H2 = 4, 1080, 10, 120
#: Points of the default bending stencil (``inputs.BENDING_POINTS`` centres, 5 each).
STENCIL = 640


def epoch_flop(points: int, restarts: int = R, h1: int = H1, h2: int = H2,
               n_in: int = 2) -> float:
    """Floating-point operations (2 per multiply-add) of one loss-and-gradient call of
    ``product_units.loss_and_grad_pairs`` on ``points`` points per restart: forward
    ``(n_in + 1) 2 h1`` (layer 1), ``2 (2 h1) h2`` (the exponents) and ``2 h2 2`` (the
    output) multiply-adds per point; backward ``2 h2 2`` (output weights), ``2 h2 (2 h1)``
    twice (exponents, logarithms) and ``2 h1 (n_in + 1)`` (layer 1). The element-wise
    steps are not counted."""
    forward = (n_in + 1) * 2 * h1 + 2 * (2 * h1) * h2 + 2 * h2 * 2
    backward = 2 * h2 * 2 + 2 * (2 * h2 * 2 * h1) + 2 * h1 * (n_in + 1)
    return 2.0 * (forward + backward) * points * restarts


def best_ms(f, calls: int = 30, repeats: int = 10) -> float:
    """Best mean time of ``calls`` calls over ``repeats`` repeats, in ms."""
    for _ in range(3):
        f()
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(calls):
            f()
        best = min(best, (time.perf_counter() - t) / calls)
    return 1e3 * best


def spline_eval_ms(support: int = 2000, points: int = 50000, repeats: int = 3) -> dict:
    """Best-of-``repeats`` milliseconds of ``points`` evaluations of the thin-plate spline
    on ``support`` directions: ``spline.ThinPlateSpline`` and scipy's RBFInterpolator."""
    from scipy.interpolate import RBFInterpolator

    from o3d_cpun.core.models.spline import SMOOTHING, ThinPlateSpline
    rng = np.random.default_rng(0)
    c = rng.standard_normal((support, 3))
    c /= np.linalg.norm(c, axis=1, keepdims=True)
    q = rng.standard_normal((points, 3))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    y = 1.0 + 0.1 * c[:, 0] ** 2
    out = {}
    for name, f in (("spline_eval_ms", ThinPlateSpline(c, y, SMOOTHING)),
                    ("spline_eval_scipy_ms", RBFInterpolator(
                        c, y, kernel="thin_plate_spline", smoothing=SMOOTHING, degree=1))):
        best = float("inf")
        for _ in range(repeats):
            t = time.perf_counter()
            f(q)
            best = min(best, time.perf_counter() - t)
        out[name] = 1e3 * best
    return out


def sh_basis_ms(points: int = 20000, degree: int = 16, repeats: int = 3) -> dict:
    """Best-of-``repeats`` milliseconds of the harmonics basis, recurrence and reference."""
    import numpy as np

    from o3d_cpun.core.models import harmonics
    rng = np.random.default_rng(0)
    th = np.arccos(rng.uniform(-1.0, 1.0, points))
    ph = rng.uniform(-np.pi, np.pi, points)
    out = {}
    for name, f in (("sh_basis_ms", harmonics.real_sph_basis),
                    ("sh_basis_reference_ms", harmonics.real_sph_basis_reference)):
        best = float("inf")
        for _ in range(repeats):
            t = time.perf_counter()
            f(th, ph, degree)
            best = min(best, time.perf_counter() - t)
        out[name] = 1e3 * best
    return out


FIRST_ADAM = """
import time, torch
t = time.perf_counter()
torch.optim.Adam([torch.zeros(1, requires_grad=True)])
print(time.perf_counter() - t)
"""


def first_adam_s() -> float:
    """Seconds of the first ``torch.optim.Adam(...)`` in a fresh process."""
    return float(subprocess.run([sys.executable, "-c", FIRST_ADAM], capture_output=True,
                                text=True, check=True).stdout.split()[-1])


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.kernels",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2,
                    help="threads of the epoch (restart groups) and of the matrix product")
    ap.add_argument("--calls", type=int, default=30, help="calls per timed repeat")
    ap.add_argument("--repeats", type=int, default=10, help="repeats; the best is kept")
    ap.add_argument("--json", default=None, help="write the timings here")
    args = ap.parse_args(argv)
    best = lambda f: best_ms(f, args.calls, args.repeats)  # noqa: E731
    torch.set_num_threads(args.threads)
    g = torch.Generator().manual_seed(0)
    p = pu.init_params(g, R, 2, H1, H2, dtype=torch.float32)
    x = torch.rand(N, 2, generator=g) * 2 - 1
    y = 1 + 0.2 * torch.rand(N, generator=g)
    s = torch.randn(R, N, H2, generator=g)
    sc = torch.complex(0.1 * s, s)
    from o3d_cpun.core.models.train import FlatAdam, RestartGroups
    # as a default fit sees them: each restart its own frame's inputs
    xr = torch.rand(R, N, 2, generator=g) * 2 - 1
    xb = torch.rand(R, STENCIL, 2, generator=g) * 2 - 1
    opt = FlatAdam(p)
    groups = RestartGroups(xr, y, (xb, 1e-3 / math.radians(3.0) ** 4), R, H2, args.threads)

    def epoch() -> None:
        _, grads = groups(opt.views)
        grad = opt.flatten(grads)
        grad.nan_to_num_(nan=0.0, posinf=0.0, neginf=0.0)
        opt.step(grad, 1e-6)
    flop = epoch_flop(N + STENCIL)
    side = max(1, round((flop / 2.0) ** (1.0 / 3.0)))       # side^3 multiply-adds
    a = torch.randn(side, side, generator=g)
    b = torch.randn(side, side, generator=g)
    sgemm_ms = best(lambda: torch.mm(a, b))
    # as a CPUN fit runs: torch on one thread beside the restart groups, the BLAS on one
    torch.set_num_threads(1)
    with pu.one_blas_thread():
        epoch_ms = best(epoch)
        loss_ms = best(lambda: pu.loss_and_grad_pairs(p, x, y))
        lt = torch.randn(R, N + STENCIL, 2 * H1, generator=g)
        wt = torch.randn(R, 2 * H1, H2, generator=g)
        st = torch.randn(R, N + STENCIL, H2, generator=g)
        ln, wn, sn = lt.numpy(), wt.numpy(), st.numpy()
        steps = {
            "exponents_bmm_torch_ms": best(lambda: torch.bmm(lt, wt)),
            "exponents_matmul_numpy_ms": best(lambda: np.matmul(ln, wn)),
            "sin_torch_ms": best(lambda: torch.sin(st)),
            "sin_numpy_ms": best(lambda: np.sin(sn)),
            "exp_torch_ms": best(lambda: torch.exp(st)),
            "exp_numpy_ms": best(lambda: np.exp(sn)),
        }
        torch.set_num_threads(args.threads)
    groups.close()
    out = {
        "threads": args.threads,
        "epoch_mflop": flop / 1e6,
        "epoch_ms": epoch_ms,
        "sgemm_same_work_ms": sgemm_ms,
        "epoch_over_sgemm": epoch_ms / sgemm_ms,
        "loss_and_grad_ms": loss_ms,
        **steps,
        "exp_real_ms": best(lambda: torch.exp(s)),
        "exp_complex64_ms": best(lambda: torch.exp(sc)),
        "polar_ms": best(lambda: torch.polar(s.abs(), s)),
        **spline_eval_ms(),
        **sh_basis_ms(),
        "first_torch_optim_adam_s": first_adam_s(),
    }
    for k, v in out.items():
        print(f"{k:22s} {v:.3f}" if isinstance(v, float) else f"{k:22s} {v}")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
