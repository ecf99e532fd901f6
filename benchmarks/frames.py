"""One radial fit per coordinate frame, and their median (why ``restart_frames="rotated"``).

The incomplete real-scan cloud (benchmarks/scans.py) is fitted ``--frames`` times with
the CPUN at default settings but ``restart_frames="same"``, each time in another frame:
the input's axes, then fixed random rotations (seeded, uniform on SO(3), the same as
benchmarks/rotation.py draws). Every fit predicts r along the same rays, from the observed
points' mean to a sample of the removed truth; the error of a prediction is the distance
of the point it gives to the true removed surface (% of the diagonal, mean over the rays).
Printed: each frame's error (the median of its restarts, and each restart alone), the
median over frames of the frames' predictions, and the median over groups of four frames
of one restart each, which costs one fit of four restarts: what ``restart_frames=
"rotated"`` does inside one fit.

    python benchmarks/frames.py [--object bottle] [--box 0] [--frames 8] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from scipy.spatial import cKDTree

from o3d_cpun import CompletionConfig, RadialRegressor
from o3d_cpun.atomic import write_text
from o3d_cpun.core.spherical import random_rotation, to_spherical

try:
    from benchmarks.scans import incomplete_scan
except ImportError:  # run as a script from benchmarks/
    from scans import incomplete_scan


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--object", default="bottle")
    ap.add_argument("--box", type=int, default=0)
    ap.add_argument("--frames", type=int, default=8)
    ap.add_argument("--rays", type=int, default=5000)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    case = incomplete_scan(args.object, box=args.box)
    obs, truth, diag = case["observed"], case["truth"], case["diag"]
    rng = np.random.default_rng(12345)
    rots = [np.eye(3)] + [random_rotation(rng) for _ in range(args.frames - 1)]
    c = obs.mean(axis=0)
    pick = np.random.default_rng(1).choice(truth.shape[0], min(args.rays, truth.shape[0]),
                                           replace=False)
    u = truth[pick] - c
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    tree = cKDTree(truth)

    def error(r: np.ndarray) -> float:
        return float(tree.query(c + u * r[:, None])[0].mean() / diag)

    cfg = CompletionConfig(restart_frames="same")
    per_restart, rows = [], []
    for k, R in enumerate(rots):
        t = time.perf_counter()
        s = to_spherical(obs @ R.T, centre=c @ R.T)
        m = RadialRegressor(cfg).fit(s.theta, s.phi, s.r)
        q = to_spherical((c + u) @ R.T, centre=c @ R.T)
        pr = np.clip(np.nan_to_num(m.predict_restarts(q.theta, q.phi), nan=0.0), 0.0,
                     4.0 * m.r_max_)
        per_restart.append(pr)
        row = {"frame": k, "median_of_restarts": error(m.predict(q.theta, q.phi)),
               "restarts": [error(p) for p in pr], "seconds": time.perf_counter() - t}
        rows.append(row)
        print(f"frame {k}: {100 * row['median_of_restarts']:5.2f} %  (restarts "
              + " ".join(f"{100 * e:5.2f}" for e in row["restarts"])
              + f")  {row['seconds']:4.1f} s", flush=True)
    A = np.stack(per_restart)                       # (frames, restarts, rays)
    single = np.array([r["median_of_restarts"] for r in rows])
    out = {"object": args.object, "box": args.box, "frames": rows,
           "mean_single_frame": float(single.mean()),
           "median_over_frames": error(np.median(np.median(A, axis=1), axis=0)),
           "groups_of_four": [error(np.median(A[g:g + 4, 0], axis=0))
                              for g in range(0, A.shape[0] - 3, 4)]}
    print(f"one frame, median of its restarts: mean {100 * single.mean():.2f} %, range "
          f"{100 * single.min():.2f}-{100 * single.max():.2f} %")
    print(f"median over the {A.shape[0]} frames: {100 * out['median_over_frames']:.2f} %")
    for g, e in enumerate(out["groups_of_four"]):
        print(f"frames {4 * g}-{4 * g + 3}, one restart each (the cost of one fit): "
              f"{100 * e:.2f} %")
    if args.json:
        write_text(args.json, json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
