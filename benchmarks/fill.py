"""Where the completion's point count goes: the bottle's boxes, completed at default
settings, with the count broken down.

- ``true``: points of the 50,000-point sample inside the removed box (the density the
  completion should match);
- ``expected``: what the density rule asks for, sum over the regions of the observed
  density next to the region (points per unit fitted area) times the region's fitted area;
- ``added``: what is left after dropping candidates within one point spacing of an
  observed direction (rim cells are partly observed);
- the fitted area of the detected regions against the true area of the removed surface
  (true count / the sample's density).

    python benchmarks/fill.py [--boxes 0 1 2 3] [--json out/fill.json]
"""

from __future__ import annotations

import argparse
import json

import o3d_cpun
from o3d_cpun.atomic import write_text
from o3d_cpun.core.generate import cell_areas

try:
    from benchmarks.scans import incomplete_scan, load_mesh
    from benchmarks.real_scans import mesh_area
except ImportError:
    from scans import incomplete_scan, load_mesh
    from real_scans import mesh_area


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--boxes", nargs="+", type=int, default=[0, 1, 2, 3])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    v, t = load_mesh("bottle")
    sample_density = 50000 / mesh_area(v, t)             # points per unit area (input units)
    rows = []
    for b in args.boxes:
        case = incomplete_scan("bottle", box=b)
        res = o3d_cpun.complete(case["observed"])
        det, model, scale = res.detection, res.model, res.report["scale"]
        expected, area = 0.0, 0.0
        for reg in det.regions:
            a = float(cell_areas(model.predict, det, reg.cells).sum()) * scale ** 2
            area += a
            expected += res.report["region_density"][str(reg.label)] * a
        true = int(case["removed"].shape[0])
        row = {"box": b, "true": true, "expected": expected, "added": res.n_completed,
               "fitted_area": area, "true_area": true / sample_density,
               "region_density_over_sample": [
                   d / sample_density for d in res.report["region_density"].values()]}
        rows.append(row)
        print(f"box {b}: true {true}, expected by the density rule {expected:.0f}, added "
              f"{res.n_completed}; fitted area of the regions / true removed area "
              f"{area / row['true_area']:.2f}; observed density next to the regions / "
              "sample density " + ", ".join(f"{x:.2f}" for x in
                                            row["region_density_over_sample"]), flush=True)
    if args.json:
        write_text(args.json, json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
