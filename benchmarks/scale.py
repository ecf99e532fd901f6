"""Time and peak resident memory of one completion at 100k, 1M, 3M and 10M points.

Each size runs in a fresh subprocess (an ellipsoid with a 35-degree cap removed, default
settings), so the peak RSS is that of one completion, interpreter, libraries and the
input cloud included. Prints the machine (CPU model, cores, load) and a markdown table:
points in, points added, seconds, seconds per million points in, peak RSS [MB], and the
stages' seconds (fit, generation, confidence, the rest).

    python -m benchmarks.scale [--sizes 100000 1000000 3000000 10000000]
        [--set network=spline] [--json out/scale.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

from o3d_cpun import CompletionConfig
from o3d_cpun.atomic import write_text

from benchmarks.common import machine, parse_set

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, resource, sys, time
import numpy as np
import o3d_cpun
from o3d_cpun.core.evaluation import shapes
n = int(sys.argv[1])
overrides = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
p, _ = shapes.ellipsoid(n, seed=0)
obs = p[~shapes.cut_cap(p, [0.6, -0.5, 0.6], np.radians(35))]
del p                       # the sampled surface is no part of the completion's memory
t = time.perf_counter()
res = o3d_cpun.complete(obs, **overrides)
secs = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({"points": int(obs.shape[0]), "added": res.n_completed, "seconds": secs,
                  "peak_rss_mb": rss, "stages": res.report["seconds"]}))
"""


def run_size(n: int, overrides: dict) -> dict:
    """One completion of about ``n`` points in a fresh interpreter: ``points``, ``added``,
    ``seconds``, ``peak_rss_mb`` and the report's ``stages`` seconds."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p))
    proc = subprocess.run([sys.executable, "-c", CHILD, str(n), json.dumps(overrides)],
                          capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise SystemExit(f"the completion of {n} points failed ({proc.returncode}):\n"
                         f"{proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.scale",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+",
                    default=[100000, 1000000, 3000000, 10000000],
                    help="points sampled per run (the cap removes about 9 %%)")
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides for every size")
    ap.add_argument("--json", default=None, help="write the rows here")
    args = ap.parse_args(argv)
    overrides = parse_set(args.set)
    CompletionConfig(**overrides)           # a bad value fails here, not in each child
    print(f"machine: {machine()}")
    print("| points in | points added | seconds | s per M points | peak RSS [MB] | fit | "
          "generate | confidence | other |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for n in args.sizes:
        r = run_size(n, overrides)
        rows.append(r)
        st = r["stages"]
        other = st["total"] - sum(st.get(k, 0.0) for k in ("fit", "generate", "confidence"))
        print(f"| {r['points']:,} | {r['added']:,} | {r['seconds']:.1f} | "
              f"{1e6 * r['seconds'] / r['points']:.1f} | {r['peak_rss_mb']:.0f} | "
              f"{st.get('fit', 0.0):.1f} | {st.get('generate', 0.0):.1f} | "
              f"{st.get('confidence', 0.0):.1f} | {other:.1f} |", flush=True)
    if args.json:
        write_text(args.json, json.dumps({"machine": machine(), "overrides": overrides,
                                          "rows": rows}, indent=1))
    return rows


if __name__ == "__main__":
    main()
