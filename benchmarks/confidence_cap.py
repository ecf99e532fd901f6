"""The confidence on the test suite's ellipsoid caps, with the old and the new rim model.

The case of ``tests/test_pipeline.py::test_confidence_ranks_the_errors``: an ellipsoid of
8,000 points with a cap of 40 or 55 degrees removed, completed with the test's short fit
(150 epochs, 2 restarts, 1,500 fitting points). Per setting: the Spearman rho of the
confidence against the true error (distance to the removed points), and the rho of the
disagreement term against the error measured two ways: from the completed radius (the
default since session 14) and from the network's radius before the rim correction (the
term before it). docs/BENCHMARKS.md, "Confidence", first paragraph.

    python benchmarks/confidence_cap.py
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.stats import spearmanr

from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.core import shapes
from o3d_cpun.core.pipeline import _recovered, _second_opinion

#: the test suite's short fit (tests/conftest.py, FAST)
SHORT = dict(epochs=150, restarts=2, max_fit_points=1500, strict=True, patience=100)
SETTINGS = [(40, "nearest", 25.0), (40, "spline", 180.0), (55, "spline", 180.0)]


def main() -> None:
    p, _ = shapes.sample_shape("ellipsoid", 8000, 0)
    print("| cap | rim_model, rim_correction | completed | mean error [% diag] | rho "
          "confidence | rho disagreement, completed radius | rho disagreement, network "
          "radius |\n| --- | --- | --- | --- | --- | --- | --- |")
    diag = float(np.linalg.norm(p.max(0) - p.min(0)))
    for cap, rim_model, decay in SETTINGS:
        cut = shapes.cut_cap(p, [0.7, -0.5, 0.5], np.radians(cap))
        res = complete_points(p[~cut], CompletionConfig(**SHORT, rim_model=rim_model,
                                                        rim_correction=decay))
        err = cKDTree(p[cut]).query(res.completed_points)[0]
        sph, new, _, r_fit, _, _ = _recovered(res)
        cfg = CompletionConfig(**res.report["config"])
        r_sh = _second_opinion(res.model, sph, cfg).predict(new.theta, new.phi)

        def rho(x):
            return spearmanr(x, err).statistic

        print(f"| {cap} | {rim_model}, {decay:g} | {res.n_completed} | "
              f"{100 * err.mean() / diag:.2f} | "
              f"{rho(res.confidence[res.completed_mask]):+.2f} | "
              f"{rho(np.abs(new.r - r_sh)):+.2f} | {rho(np.abs(r_fit - r_sh)):+.2f} |",
              flush=True)


if __name__ == "__main__":
    main()
