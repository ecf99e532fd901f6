"""How long the command line takes to answer before any work: ``o3d-cpun --help``,
``o3d-cpun --version`` and ``o3d-cpun complete --help``, each in a fresh process (the
console script of the running environment), with the modules ``import o3d_cpun`` loads.

Prints the median and range of ``--runs`` wall times per command, and whether torch and
the completion's modules were loaded by ``import o3d_cpun`` and the parser (they should
not be: they load on first use).

    python -m benchmarks.startup [--runs 7]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.common import cpu_model

COMMANDS = (["--help"], ["--version"], ["complete", "--help"])


def _script() -> list[str]:
    """The ``o3d-cpun`` script beside this interpreter, else ``python -m o3d_cpun``."""
    here = Path(sys.executable).with_name("o3d-cpun")
    if here.exists():
        return [str(here)]
    found = shutil.which("o3d-cpun")
    return [found] if found else [sys.executable, "-m", "o3d_cpun"]


def _loaded() -> list[str]:
    code = ("import sys, o3d_cpun, o3d_cpun.cli; o3d_cpun.cli.build_parser(show_all=True); "
            "print(' '.join(m for m in ('torch', 'scipy', 'open3d', 'o3d_cpun.core.complete')"
            " if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=120)
    return out.stdout.split()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.startup",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=7, help="fresh processes per command")
    args = ap.parse_args(argv)
    script = _script()
    print(f"{cpu_model()}; {' '.join(script)}; {args.runs} runs each")
    for cmd in COMMANDS:
        times = []
        for _ in range(args.runs):
            t = time.perf_counter()
            subprocess.run(script + cmd, capture_output=True, check=True, timeout=120)
            times.append(time.perf_counter() - t)
        print(f"o3d-cpun {' '.join(cmd):<16} median {statistics.median(times):.2f} s "
              f"({min(times):.2f}-{max(times):.2f})")
    print(f"loaded by import o3d_cpun and the parser: {' '.join(_loaded()) or 'none of'} "
          "(torch, scipy, open3d, the completion)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
