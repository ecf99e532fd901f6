"""The result type and its report (core/result.py)."""

import dataclasses
import json
from collections.abc import Mapping

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, CompletionReport, CompletionResult, complete_points
from o3d_cpun.core.evaluation import shapes

from .conftest import QUICK


@pytest.fixture(scope="module")
def result():
    p, _ = shapes.sphere(1500, seed=5)
    obs = p[~shapes.cut_cap(p, [1, 0, 0], np.radians(35))]
    res = complete_points(obs, CompletionConfig(**{**QUICK, "epochs": 10, "restarts": 1}))
    assert res.n_completed > 0
    return res


def test_the_report_is_a_read_only_mapping_of_its_fields(result):
    rep = result.report
    assert isinstance(rep, CompletionReport) and isinstance(rep, Mapping)
    names = [f.name for f in dataclasses.fields(CompletionReport) if f.name != "_json"]
    assert list(rep) == names and len(rep) == len(names)
    for k in names:
        assert rep[k] is getattr(rep, k)
    assert rep["points_added"] == rep.points_added == result.n_completed
    with pytest.raises(TypeError):
        rep["points_added"] = 0                        # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        rep.points_added = 0                           # type: ignore[misc]
    with pytest.raises(KeyError):
        rep["no_such_field"]


def test_the_reports_dict_is_json_serialisable_and_a_copy(result):
    rep = result.report
    d = rep.to_dict()
    assert json.loads(json.dumps(d)) == d == json.loads(json.dumps(dict(rep)))
    d["regions"].append("changed")
    d["points_added"] = -1
    assert rep["points_added"] == result.n_completed and "changed" not in rep["regions"]


def test_the_result_counts_and_views_the_completed_points(result):
    res = result
    assert isinstance(res, CompletionResult)
    assert res.n_completed == int(res.completed_mask.sum()) > 0
    np.testing.assert_array_equal(res.completed_points, res.points[res.completed_mask])
    assert res.rotation is res.frame.rotation and res.cloud is res.points
    assert res.missing_regions and res.detection is not None
    assert res.report["regions"] == [r.to_dict() for r in res.missing_regions]
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.points = None                              # type: ignore[misc]
