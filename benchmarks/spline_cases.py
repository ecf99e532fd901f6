"""Two generated cases for ``network="spline"`` (docs/BENCHMARKS.md, "A thin-plate spline").

1. A double wall: an ellipsoid (8,000 points) with a 30-degree cap removed around +z, and
   40 points added beside observed ones on the hole's rim (1e-4 rad apart, 5 % more
   radius), as a scanner's badly registered second view would give. Accuracy of the
   spline with ``spline_smoothing`` 0, 1e-4 and 1e-3, on the clean and the doubled cloud.
2. Caps cut from the ellipsoid's ends (35 degrees around x, z, y; 20 degrees around x):
   the harmonics against the spline with bands of 8, 16, 32 and 180 degrees.

Accuracy: mean distance of the completed points to the removed points, % of the
bounding-box diagonal; coverage: share of them within 2 % of a completed point.

    python benchmarks/spline_cases.py
"""

from __future__ import annotations

import numpy as np

from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.core import shapes
from o3d_cpun.core.metrics import completion_metrics


def score(cloud: np.ndarray, truth: np.ndarray, diag: float, **kw) -> str:
    res = complete_points(cloud, CompletionConfig(**kw))
    m = completion_metrics(res.completed_points, truth, diag)
    return f"{100 * m['accuracy_rel']:.2f} % / {100 * m['coverage_2pct']:.0f} %"


def main() -> None:
    p, _ = shapes.sample_shape("ellipsoid", 8000, 0)
    diag = float(np.linalg.norm(p.max(0) - p.min(0)))
    cut = shapes.cut_cap(p, [0, 0, 1], np.radians(30))
    clean, doubled = p[~cut], shapes.double_wall(p, cut)
    print("| spline_smoothing | clean: accuracy / coverage | double wall |")
    print("| --- | --- | --- |")
    for sm in (0.0, 1e-4, 1e-3):
        kw = {"network": "spline", "spline_smoothing": sm}
        print(f"| {sm:g} | {score(clean, p[cut], diag, **kw)} | "
              f"{score(doubled, p[cut], diag, **kw)} |", flush=True)
    print("\n| cap | sh | spline, band 8 | 16 | 32 | 180 |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, axis, deg in (("x 35", [1, 0, 0], 35), ("z 35", [0, 0, 1], 35),
                            ("y 35", [0, 1, 0], 35), ("x 20", [1, 0, 0], 20)):
        cut = shapes.cut_cap(p, axis, np.radians(deg))
        cells = [score(p[~cut], p[cut], diag, network="sh")]
        cells += [score(p[~cut], p[cut], diag, network="spline", spline_band=b)
                  for b in (8.0, 16.0, 32.0, 180.0)]
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
