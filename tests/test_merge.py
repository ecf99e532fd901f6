"""The merge stage (core/merge.py): the completed points back in the input's frame after
the originals, and the strict check of every result's invariants."""

import dataclasses

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, CompletionError, complete_points
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.frame import Frame
from o3d_cpun.core.merge import check_result, merge
from o3d_cpun.core.geometry.spherical import random_rotation

from .conftest import QUICK


def _case(dtype=np.float64, m=40, seed=0):
    rng = np.random.default_rng(seed)
    originals = (rng.normal(size=(300, 3)) * 4 + 100).astype(dtype)
    mean, scale = originals.astype(np.float64).mean(axis=0), 3.0
    frame = Frame(centre=mean + 0.1, scale=scale, rotation=random_rotation(rng))
    new_in = rng.normal(size=(m, 3)) * 4 + 100          # where the new points belong
    new_q = ((new_in - mean) / scale) @ frame.rotation.T
    return originals, new_in, new_q, rng.random(m), frame, mean


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_originals_come_first_bit_identical_then_the_new_points_in_input_units(dtype):
    originals, new_in, new_q, conf, frame, mean = _case(dtype)
    points, mask, confidence, normals = merge(originals, new_q, conf, frame, mean)
    n = originals.shape[0]
    assert points.dtype == dtype and points[:n].tobytes() == originals.tobytes()
    tol = 1e-9 if dtype is np.float64 else 1e-4
    np.testing.assert_allclose(points[n:], new_in, rtol=0, atol=tol * 100)
    assert mask.shape == confidence.shape == (n + 40,) and mask.dtype == bool
    assert not mask[:n].any() and mask[n:].all()
    np.testing.assert_array_equal(confidence, np.r_[np.ones(n), conf])
    assert normals is None


def test_integer_input_gives_float64_points():
    originals, _, new_q, conf, frame, mean = _case()
    ints = np.round(originals).astype(np.int32)
    points, _, _, _ = merge(ints, new_q, conf, frame, ints.mean(axis=0))
    assert points.dtype == np.float64 and np.array_equal(points[:300], ints)


def test_normals_are_the_inputs_then_the_new_ones_turned_back():
    originals, _, new_q, conf, frame, mean = _case(m=5)
    rng = np.random.default_rng(9)
    n_in = rng.normal(size=(300, 3)).astype(np.float32)
    n_new_world = rng.normal(size=(5, 3))
    _, _, _, normals = merge(originals, new_q, conf, frame, mean, n_in,
                             n_new_world @ frame.rotation.T)
    assert normals.dtype == np.float64 and normals.shape == (305, 3)
    np.testing.assert_array_equal(normals[:300], n_in.astype(np.float64))
    np.testing.assert_allclose(normals[300:], n_new_world, atol=1e-12)
    _, _, _, zeros = merge(originals, new_q, conf, frame, mean, n_in, None)
    np.testing.assert_array_equal(zeros[300:], 0.0)


def test_nothing_new_returns_the_originals_alone():
    originals, _, _, _, frame, mean = _case()
    points, mask, confidence, _ = merge(originals, np.zeros((0, 3)), np.zeros(0), frame,
                                        mean)
    assert points.tobytes() == originals.tobytes() and not mask.any()
    np.testing.assert_array_equal(confidence, 1.0)


@pytest.fixture(scope="module")
def completed():
    p, _ = shapes.sphere(1500, seed=2)
    obs = p[~shapes.cut_cap(p, [0, 1, 0], np.radians(35))]
    res = complete_points(obs, CompletionConfig(**{**QUICK, "epochs": 10, "restarts": 1,
                                                   "strict": False}))
    assert res.n_completed > 0
    return res, obs


def test_strict_check_passes_a_completion(completed):
    res, obs = completed
    check_result(res, obs)


@pytest.mark.parametrize("change, problem", [
    (lambda r, n: {"points": np.where(np.arange(r.points.shape[0])[:, None] == n,
                                      np.nan, r.points)}, "non-finite coordinates"),
    (lambda r, n: {"confidence": r.confidence * 2}, "confidence outside"),
    (lambda r, n: {"completed_mask": np.roll(r.completed_mask, -1)}, "does not mark exactly"),
    (lambda r, n: {"completed_mask": r.completed_mask[:-1]}, "mask length"),
    (lambda r, n: {"points": np.vstack([r.points[1:n], r.points[:1], r.points[n:]])},
     "not bit-identical"),
    (lambda r, n: {"points": np.vstack([r.points[:n], -r.points[n:]])},
     "outside the detected regions"),
])
def test_strict_check_names_each_broken_invariant(completed, change, problem):
    res, obs = completed
    broken = dataclasses.replace(res, **change(res, obs.shape[0]))
    with pytest.raises(CompletionError, match=problem):
        check_result(broken, obs)
