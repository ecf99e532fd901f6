"""The mustard bottle with a box removed, on a short budget (skips without
../shared/data/scans).

The detection targets are asserted as they are (they do not depend on the fit): it finds
>= 90 % of the removed area and flags < 5 % of the observed surface. The fit is a test's
(100 epochs, 2 restarts, 600 fitting points, a 1,000-point rim spline, harmonics to degree
8): measured 0.87 % of the diagonal on average and 95 % of the truth covered within 2 %;
asserted at the targets of the default settings, 1 % and 90 %. The default settings
themselves are benchmarks/bottle_completion.py's (0.57 % on this box, docs/RESULTS.md).
"""

import numpy as np
import pytest

import o3d_cpun
from o3d_cpun.core.evaluation.metrics import completion_metrics, detection_metrics

from .conftest import require_scan

pytestmark = pytest.mark.slow

BUDGET = dict(epochs=100, restarts=2, max_fit_points=600, spline_points=1000,
              sh_max_degree=8, strict=True)


@pytest.fixture(scope="module")
def bottle():
    require_scan("ycb_mustard_bottle.ply")
    from benchmarks.common import incomplete_scan
    case = incomplete_scan("bottle", box=0)
    res = o3d_cpun.complete(case["observed"], **BUDGET)
    return case, res


def test_bottle_detection_meets_the_targets(bottle):
    case, res = bottle
    assert case["fraction"] >= 0.10
    d = detection_metrics(res, case["observed"], case["removed"])
    assert d["found"] >= 0.90 and d["false_flag"] < 0.05, d


def test_bottle_originals_bit_identical_and_completion_near_the_truth(bottle):
    case, res = bottle
    obs = case["observed"]
    assert res.points[:obs.shape[0]].tobytes() == obs.tobytes()
    m = completion_metrics(res.completed_points, case["truth"], case["diag"])
    # measured: 3,459 completed points for 7,059 sampled in the box (49 %; 79 % at the
    # default settings)
    assert res.n_completed > 0.4 * case["removed"].shape[0]
    assert m["accuracy_rel"] <= 0.01 and m["coverage_2pct"] >= 0.90, m
    assert np.isfinite(res.points).all()


def test_a_one_box_cut_is_reported_as_one_region_without_specks(bottle):
    # density dips finer than a grid cell elsewhere on the scan are no holes: not filled,
    # not reported (they were regions of a few points each)
    _, res = bottle
    assert len(res.report["regions"]) == 1, res.report["regions"]
    assert np.all(res.completed_mask[res.points.shape[0] - res.n_completed:])
