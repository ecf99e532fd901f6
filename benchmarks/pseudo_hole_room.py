"""Which detected holes get a pseudo-hole copy at a given ``shift``? Per case, the
detected regions' widths in grid columns, the grid's columns, and for each shift the
columns :func:`o3d_cpun.core.select.copy_step` moves the copy by ("-": no room, the
region gets no copy). No model is fitted: the detection is made as the completion makes
it (the unit frame, the pose with the seed's subsample, the grid), so a case's regions
are those of ``o3d_cpun.complete(cloud, seed=seed)`` with the defaults.

    python benchmarks/pseudo_hole_room.py [--cases bottle:0 bunny:h0 cone ...]
        [--seeds 0 1 2] [--shifts 1 2]

The cases are those of benchmarks/confidence.py (a real-scan box's cloud is sampled
with seed 0, as there; at seed 0 it is also scan_recipe.py's cloud). Default: the eleven
real-scan boxes, development then held out.
"""

from __future__ import annotations

import argparse

import numpy as np

from o3d_cpun.config import CompletionConfig
from o3d_cpun.core.detect import Detection, detect_missing, make_grid
from o3d_cpun.core.pipeline import _auto_pose, _unit_frame
from o3d_cpun.core.select import copy_step
from o3d_cpun.core.spherical import to_spherical

try:
    from benchmarks.confidence import loaded_cases
    from benchmarks.scans import box_names
except ImportError:  # run as a script from benchmarks/
    from confidence import loaded_cases
    from scans import box_names


def detection(points: np.ndarray, cfg: CompletionConfig) -> Detection:
    """The missing regions a completion with ``cfg`` detects in ``points`` (its first
    pass, about the mean)."""
    _, _, q = _unit_frame(points)
    if cfg.pose == "auto":
        q = q @ _auto_pose(q, cfg)[0].T
    sph = to_spherical(q, centre=np.zeros(3))
    grid = make_grid(len(sph), cfg.grid_theta, cfg.points_per_cell)
    return detect_missing(sph.theta, sph.phi, grid, cfg.density_threshold / 100.0,
                          cfg.min_region_cells)


def room(det: Detection, shifts: list[float]) -> list[tuple[int, list[int | None]]]:
    """Per region: its width in columns and :func:`copy_step` at each shift."""
    n_phi = det.grid.n_phi
    out = []
    for reg in det.regions:
        width = int(np.unique(reg.cells[:, 1]).shape[0])
        out.append((width, [copy_step(width, n_phi, s) for s in shifts]))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=None)
    ap.add_argument("--seeds", nargs="+", type=int, default=[0])
    ap.add_argument("--shifts", nargs="+", type=float, default=[1.0, 2.0])
    args = ap.parse_args()
    specs = args.cases or [f"{o}:{b}" for held in (False, True) for o, b in box_names(held)]
    print("| case | seed | columns | regions: width -> step at shift "
          + ", ".join(f"{s:g}" for s in args.shifts) + " |\n| --- | --- | --- | --- |")
    for spec, case in loaded_cases(specs):
        for seed in args.seeds:
            det = detection(case["observed"], CompletionConfig(seed=seed))
            regs = "; ".join(f"{w} -> " + ", ".join("-" if k is None else str(k) for k in ks)
                             for w, ks in room(det, args.shifts))
            print(f"| {spec} | {seed} | {det.grid.n_phi} | {regs or 'none'} |", flush=True)


if __name__ == "__main__":
    main()
