"""Per-call timings behind the fast engine's design (docs/RESULTS.md, speed section).

On the product-unit tensors of a default fit (4 restarts, 1,080 points, 120 units,
float32) it times, best of several repeats, in one process:

* one loss-and-gradient call of the fast engine (``product_units.loss_and_grad_pairs``);
* ``exp`` of a real tensor against ``exp`` of a complex64 one, and ``torch.polar``;
* ``sin`` on a contiguous tensor against ``sin`` on one half of a stacked [re | im] tensor;
* in a fresh interpreter that has imported torch, the time ``torch.optim.Adam``'s first use
  takes (it imports ``torch._dynamo``), which ``train.FlatAdam`` avoids.

Prints one line per measure (name and milliseconds, the last in seconds).

    python -m benchmarks.kernels [--threads 2] [--json out/kernels.json]
        [--calls 30] [--repeats 10]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

import torch

from o3d_cpun.atomic import write_text
from o3d_cpun.core import product_units as pu

R, N, H1, H2 = 4, 1080, 10, 120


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
    ap.add_argument("--threads", type=int, default=2, help="torch threads")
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
    stacked = torch.randn(R, N, 2 * H2, generator=g)
    out = {
        "threads": args.threads,
        "loss_and_grad_ms": best(lambda: pu.loss_and_grad_pairs(p, x, y)),
        "exp_real_ms": best(lambda: torch.exp(s)),
        "exp_complex64_ms": best(lambda: torch.exp(sc)),
        "polar_ms": best(lambda: torch.polar(s.abs(), s)),
        "sin_contiguous_ms": best(lambda: torch.sin(s)),
        "sin_strided_half_ms": best(lambda: torch.sin(stacked[..., H2:])),
        "first_torch_optim_adam_s": first_adam_s(),
    }
    for k, v in out.items():
        print(f"{k:22s} {v:.3f}" if isinstance(v, float) else f"{k:22s} {v}")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))
    return out


if __name__ == "__main__":
    main()
