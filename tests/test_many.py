"""``complete_many``: in-memory clouds through the batch's worker pool, results in input
order and equal to a plain completion, failures skipped or raised by their own type."""

from __future__ import annotations

import multiprocessing

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, CompletionResult, complete, complete_points
from o3d_cpun.errors import ConfigError, InputError, NotStarShapedWarning, TooFewPointsError
from o3d_cpun.batch.many import Failure, complete_many

from .test_cli import cloud, thick_shell

o3d = pytest.importorskip("open3d")

#: Tiny fits: 20 epochs, one restart, 300 points fitted, one torch thread (so that a
#: worker computes exactly what this process does).
TINY = CompletionConfig(epochs=20, restarts=1, max_fit_points=300, patience=100, threads=1)


def same(a, b) -> None:
    """Two results are the same bits: points, mask, confidence, report counts."""
    assert np.asarray(a.points).tobytes() == np.asarray(b.points).tobytes()
    assert np.array_equal(a.completed_mask, b.completed_mask)
    assert np.asarray(a.confidence).tobytes() == np.asarray(b.confidence).tobytes()
    assert a.report["points_added"] == b.report["points_added"]


@pytest.fixture(scope="module")
def clouds():
    return [cloud(1, 600), cloud(2, 600), cloud(3, 600)]


def test_results_equal_plain_completions_bit_for_bit_in_input_order_on_2_jobs(clouds):
    legacy = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(clouds[2]))
    legacy.colors = o3d.utility.Vector3dVector(np.full((len(clouds[2]), 3), 0.25))
    bad = np.zeros((40, 2))                                  # (n, 2): not a cloud
    inputs = [clouds[0], bad, clouds[1], legacy, thick_shell(600)]
    with pytest.warns(NotStarShapedWarning):                 # raised in a worker, issued here
        got = complete_many(inputs, TINY, jobs=2, on_error="skip")
    assert len(got) == 5 and isinstance(got[4], CompletionResult)
    same(got[0], complete_points(clouds[0], TINY))
    same(got[2], complete_points(clouds[1], TINY))
    assert isinstance(got[1], Failure) and got[1].index == 1
    assert got[1].error == "InputError" and "(40, 2)" in got[1].message
    # an Open3D cloud comes back as complete() gives it: its own type, colours kept
    ref = complete(legacy, TINY)
    same(got[3], ref)
    assert isinstance(got[3].cloud, o3d.geometry.PointCloud)
    assert np.asarray(got[3].cloud.points).tobytes() == np.asarray(ref.cloud.points).tobytes()
    assert np.asarray(got[3].cloud.colors).tobytes() == np.asarray(ref.cloud.colors).tobytes()
    assert np.asarray(legacy.points).tobytes() == clouds[2].tobytes()     # never modified
    assert multiprocessing.active_children() == []           # the workers are gone


def test_raise_stops_the_others_and_raises_the_first_failures_own_type(clouds):
    few = clouds[0][:5]
    with pytest.raises(TooFewPointsError, match=r"^clouds\[1\]: .*5") as e:
        complete_many([clouds[0], few, clouds[1], clouds[2]], TINY, jobs=2)
    assert "Traceback" in str(e.value.__cause__)            # the worker's own traceback
    assert multiprocessing.active_children() == []           # stopped, none left running


def test_in_this_process_skip_gives_failures_and_raise_the_typed_error(clouds, capsys):
    got = complete_many([clouds[0], 42, np.zeros((0, 3))], TINY, jobs=0,
                        on_error="skip", progress=True)
    same(got[0], complete_points(clouds[0], TINY))
    assert [type(g) for g in got[1:]] == [Failure, Failure]
    assert got[1].error == "InputError" and "int" in got[1].message
    assert got[2].index == 2 and got[2].error in ("TooFewPointsError", "InputError")
    err = capsys.readouterr().err
    assert "3/3" in err and "clouds[1]: InputError" in err       # a bar, failures above it
    with pytest.raises(InputError, match=r"^clouds\[0\]: expected an open3d"):
        complete_many([42, clouds[1]], TINY, jobs=0)


def test_settings_are_fields_and_bad_arguments_fail_before_any_work(clouds):
    got = complete_many([clouds[0]], TINY.replace(epochs=5), jobs=0, epochs=20)
    same(got[0], complete_points(clouds[0], TINY))             # fields go on top
    for kw, match in [({"on_error": "ignore"}, "on_error must be"),
                      ({"jobs": -1}, "jobs must be an int >= 0"),
                      ({"jobs": 1.5}, "jobs must be"),
                      ({"progress": "yes"}, "progress must be"),
                      ({"epochz": 3}, "epochz"),
                      ({"completed_color": (2, 0, 0)}, "completed_color")]:
        with pytest.raises(ConfigError, match=match):
            complete_many([clouds[0]], TINY, **kw)
    with pytest.raises(InputError, match=r"pass \[cloud\]"):
        complete_many(clouds[0], TINY)                      # one cloud, not a list of them
    assert complete_many([], TINY, jobs=2) == []
