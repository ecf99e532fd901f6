"""The mustard bottle with a box removed (the completion issue's acceptance case).

Skips without ../shared/data/scans. Every target of the issue is asserted at the default
settings: detection finds >= 90 % of the removed area and flags < 5 % of the observed
surface, the completed points lie within 1 % of the diagonal of the truth on average and
cover >= 90 % of it within 2 %, the originals come back bit-identical.
benchmarks/bottle_completion.py measures 0.57 % and 99.7 % at the default seed
(rim_model="spline", the default since session 14; seeds 0-4: 0.57-0.91 %, coverage
89.5-99.7 %, docs/BENCHMARKS.md), so float32 training on another CPU has room.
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
    # measured: 5,563 completed points for 7,059 sampled in the box (79 %; 87 % before
    # session 17's defaults, which count them on the completed surface)
    assert res.n_completed > 0.7 * case["removed"].shape[0]
    assert m["accuracy_rel"] <= 0.01 and m["coverage_2pct"] >= 0.90, m
    assert np.isfinite(res.points).all()
