"""Time and peak resident memory of one completion at 10k, 100k and 1M points.

Each size runs in a fresh subprocess (an ellipsoid with a 35-degree cap removed, default
settings), so the peak RSS is that of one completion, interpreter and libraries included.

    python benchmarks/scale.py [--sizes 10000 100000 1000000] [--set network=spline]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

try:
    from benchmarks.protocol import parse_set
except ImportError:  # run as a script from benchmarks/
    from protocol import parse_set

CHILD = r"""
import json, resource, sys, time
import numpy as np
import o3d_cpun
from o3d_cpun.core import shapes
n = int(sys.argv[1])
overrides = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
p, _ = shapes.ellipsoid(n, seed=0)
obs = p[~shapes.cut_cap(p, [0.6, -0.5, 0.6], np.radians(35))]
t = time.perf_counter()
res = o3d_cpun.complete(obs, **overrides)
secs = time.perf_counter() - t
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps({"points": int(obs.shape[0]), "added": res.n_completed, "seconds": secs,
                  "peak_rss_mb": rss, "stages": res.report["seconds"]}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10000, 100000, 1000000])
    ap.add_argument("--set", nargs="*", default=[], metavar="FIELD=VALUE",
                    help="CompletionConfig overrides for every size")
    args = ap.parse_args()
    overrides = json.dumps(parse_set(args.set))
    print("| points in | points added | seconds | peak RSS [MB] |")
    print("| --- | --- | --- | --- |")
    for n in args.sizes:
        out = subprocess.run([sys.executable, "-c", CHILD, str(n), overrides],
                             capture_output=True, text=True, check=True)
        r = json.loads(out.stdout.strip().splitlines()[-1])
        print(f"| {r['points']:,} | {r['added']:,} | {r['seconds']:.1f} | {r['peak_rss_mb']:.0f} |",
              flush=True)


if __name__ == "__main__":
    main()
