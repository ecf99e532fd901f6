"""The mustard bottle with a box removed (the completion issue's acceptance case).

Skips without ../shared/data/scans. Detection and bit-identity are asserted at the issue's
targets; the distance to the truth at a regression bound, because the issue's 1 % target
is not met yet (measured 2.2-2.6 % of the diagonal; docs/BENCHMARKS.md says why).
"""

import numpy as np
import pytest

import o3d_cpun
from o3d_cpun.core.metrics import completion_metrics, detection_metrics

from .conftest import require_scan


@pytest.fixture(scope="module")
def bottle():
    require_scan("ycb_mustard_bottle.ply")
    from benchmarks.scans import incomplete_scan
    case = incomplete_scan("bottle", box=0)
    res = o3d_cpun.complete(case["observed"], strict=True)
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
    # the completion under-fills: 49 % of the true count with pose="auto", 70 % with
    # "none", mostly because the fitted area is 59 % of the true one (benchmarks/fill.py)
    assert res.n_completed > 0.4 * case["removed"].shape[0]
    assert m["accuracy_rel"] < 0.05, m
    assert np.isfinite(res.points).all()
