"""Batch throughput: files per minute through ``o3d-cpun batch`` with --jobs 1, 2, ...

Generates ``--files`` clouds of ``--points`` points (ellipsoids and spheres, seeded, a
45-degree cap cut away), then runs the command line as a user would (a fresh process, so
start-up and worker spawning count) once per ``--jobs`` value, and prints files per minute
over the whole run and over the steady state (the summary's per-file seconds), one row
per --jobs value between the machine's description before and after.

    python -m benchmarks.throughput --files 8 --points 30000 --jobs 1 2 1:1 --epochs 30

A ``--jobs`` value ``J:T`` runs ``--jobs J --threads T`` (threads per worker pinned).

Extra arguments after ``--`` go to ``o3d-cpun batch`` unchanged (completion parameters).
"""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from o3d_cpun.core.evaluation import shapes
from o3d_cpun.optional import require

from benchmarks.common import machine

ROOT = Path(__file__).resolve().parents[1]


def make_inputs(folder: Path, files: int, points: int) -> list[Path]:
    """``files`` PLY clouds of about ``points`` points in ``folder`` (ellipsoids and
    spheres in turn, seeded, a 45-degree cap cut away, each from another side)."""
    o3d = require("open3d", "open3d", "open3d-cpu")
    out = []
    for i in range(files):
        p, _ = (shapes.ellipsoid if i % 2 == 0 else shapes.sphere)(points, seed=i)
        a = 0.7 * i
        keep = ~shapes.cut_cap(p, [np.cos(a), np.sin(a), 0.6], np.radians(45))
        path = folder / f"c{i:03d}.ply"
        pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p[keep]))
        if not o3d.io.write_point_cloud(str(path), pc):
            raise SystemExit(f"Open3D could not write {path}")
        out.append(path)
    return out


def run(inputs: Path, out: Path, spec: str, extra: list[str]) -> dict:
    """``o3d-cpun batch inputs --out out`` with the ``--jobs`` value ``spec`` (``J`` or
    ``J:T``) and the ``extra`` arguments, in a fresh process; its files per minute."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        p for p in (str(ROOT), os.environ.get("PYTHONPATH")) if p))
    jobs, _, threads = spec.partition(":")
    cmd = [sys.executable, "-m", "o3d_cpun", "batch", str(inputs), "--out", str(out),
           "--jobs", jobs, "--progress", "none", *extra]
    if threads:
        cmd += ["--threads", threads]
    jobs = int(jobs)
    t = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t
    if proc.returncode != 0:
        raise SystemExit(f"batch failed ({proc.returncode}):\n{proc.stderr}")
    with open(out / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    secs = np.array([float(r["seconds"]) for r in rows])
    added = np.array([int(r["points_added"]) for r in rows])
    return {"jobs": spec, "files": len(rows), "wall_s": wall,
            "files_per_min": 60 * len(rows) / wall,
            # steady state: every worker busy, no start-up (per-file seconds / workers;
            # --jobs 0 completes in the batch's own process, one at a time)
            "steady_files_per_min": 60 * max(jobs, 1) / float(np.median(secs)),
            "median_file_s": float(np.median(secs)), "median_added": int(np.median(added))}


def main(argv: list[str] | None = None) -> list[dict]:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.throughput",
                                 description=__doc__.splitlines()[0])
    ap.add_argument("--files", type=int, default=8, help="generated input clouds")
    ap.add_argument("--points", type=int, default=30000, help="points per cloud (before the cut)")
    ap.add_argument("--jobs", nargs="+", default=["1", "2"],
                    help="worker counts to compare; J:T pins T threads per worker")
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--restarts", type=int, default=2)
    args, extra = ap.parse_known_args(argv)
    extra = [a for a in extra if a != "--"]
    extra = ["--epochs", str(args.epochs), "--restarts", str(args.restarts), *extra]
    print(f"machine: {machine()}")
    print(f"inputs: {args.files} clouds of ~{args.points} points; parameters: {' '.join(extra)}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "in").mkdir()
        make_inputs(tmp / "in", args.files, args.points)
        rows = []
        print(f"{'jobs':>4} {'files':>5} {'wall s':>7} {'files/min':>9} "
              f"{'steady files/min':>16} {'median s/file':>13} {'median added':>12}")
        for j in args.jobs:
            r = run(tmp / "in", tmp / f"out{j.replace(':', '_')}", j, extra)
            rows.append(r)
            print(f"{r['jobs']:>4} {r['files']:>5} {r['wall_s']:>7.1f} {r['files_per_min']:>9.1f} "
                  f"{r['steady_files_per_min']:>16.1f} {r['median_file_s']:>13.2f} "
                  f"{r['median_added']:>12}")
    print(f"after: {machine()}")
    return rows


if __name__ == "__main__":
    main()
