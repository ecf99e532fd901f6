"""The readers' fuzz run, longer than the test suite's: seeded PLY (ascii, binary little-
and big-endian), PCD (ascii, binary, binary_compressed) and text files, valid and with
mutated headers and bodies, each read by :func:`o3d_cpun.io.read_arrays` and compared with
the independent reference parse of ``tests/test_io_fuzz.py``. Prints how many files were
read exactly (accepted), refused with CloudFileError (refused) and anything else
(failures: a disagreement with the reference, or another exception), with the first
failures' case numbers; exits 1 when there are failures.

    python -m benchmarks.fuzz_readers [--cases 20000] [--seed 0] [--start 0]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from tests.test_io_fuzz import KINDS, make_case, run


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.fuzz_readers",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=20000, help="how many files to generate")
    ap.add_argument("--seed", type=int, default=0, help="the run's seed")
    ap.add_argument("--start", type=int, default=0, help="the first case number")
    ap.add_argument("--show", type=int, default=10, help="failures to print")
    args = ap.parse_args(argv)
    t = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="fuzz_readers.") as d:
        counts, failures = run(args.seed, args.cases, Path(d), args.start)
    wall = time.perf_counter() - t
    print(f"{args.cases} cases (seed {args.seed}, from {args.start}, {len(KINDS)} kinds) in "
          f"{wall:.1f} s: accepted {counts['accepted']}, refused {counts['refused']}, "
          f"failures {counts['failures']}")
    for i, suffix, msg in failures[:args.show]:
        size = len(make_case(args.seed, i)[1])
        print(f"  case {i} ({suffix}, {size} bytes): {msg}")
    return {**counts, "seconds": wall, "failures_list": failures}


if __name__ == "__main__":
    sys.exit(1 if main()["failures"] else 0)
