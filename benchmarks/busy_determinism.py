"""Same seed, same result on a busy machine?

Completes one cloud in fresh interpreters: once on the machine as it is (the reference),
then with ``--busy`` CPU-bound processes beside it, ``--repeats`` times for each thread
setting: MKL's and OpenMP's dynamic threading as the environment leaves them (MKL's is on
by default), forced off, and forced on. Prints, per run, the number of completed points
and whether the points are byte-identical to the reference.

    python benchmarks/busy_determinism.py [--case bottle:0 | --case ellipsoid] [--busy 2]
        [--repeats 1] [--json out/busy.json]

``--case`` as in benchmarks/confidence.py: ``bottle:K`` needs ../shared, a generated
shape does not.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import subprocess
import sys
from pathlib import Path

from o3d_cpun.atomic import write_text

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import hashlib, sys
import o3d_cpun
sys.path.insert(0, {bench!r})
from confidence import load_case
res = o3d_cpun.complete(load_case({case!r})["observed"])
print(res.n_completed, hashlib.sha256(res.points.tobytes()).hexdigest())
"""


def _spin(stop) -> None:
    while not stop.is_set():
        pass


def run_child(case: str, env_extra: dict) -> tuple[int, str]:
    env = dict(os.environ)
    env.update(env_extra, PYTHONPATH=str(ROOT))
    code = CHILD.format(bench=str(ROOT / "benchmarks"), case=case)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True).stdout.split()
    return int(out[-2]), out[-1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", default="bottle:0")
    ap.add_argument("--busy", type=int, default=2, help="CPU-bound processes beside the run")
    ap.add_argument("--repeats", type=int, default=1, help="busy runs of each setting")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    runs = []
    n0, h0 = run_child(args.case, {})
    runs.append({"setting": "inherited", "busy": 0, "points": n0, "identical": True})
    print(f"{'inherited':34s} busy 0: {n0} points (reference)", flush=True)
    settings = [("inherited", {}),
                ("MKL_DYNAMIC=FALSE OMP_DYNAMIC=FALSE", {"MKL_DYNAMIC": "FALSE",
                                                         "OMP_DYNAMIC": "FALSE"}),
                ("MKL_DYNAMIC=TRUE OMP_DYNAMIC=TRUE", {"MKL_DYNAMIC": "TRUE",
                                                       "OMP_DYNAMIC": "TRUE"})]
    for name, extra in settings:
        for _ in range(args.repeats):
            stop = mp.Event()
            spinners = [mp.Process(target=_spin, args=(stop,)) for _ in range(args.busy)]
            for p in spinners:
                p.start()
            try:
                n, h = run_child(args.case, extra)
            finally:
                stop.set()
                for p in spinners:
                    p.join()
            runs.append({"setting": name, "busy": args.busy, "points": n,
                         "identical": h == h0})
            print(f"{name:34s} busy {args.busy}: {n} points, identical to the reference: "
                  f"{h == h0}", flush=True)
    if args.json:
        write_text(args.json, json.dumps({"case": args.case, "runs": runs,
                                          "sha256_reference": h0}, indent=1))


if __name__ == "__main__":
    main()
