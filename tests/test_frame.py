"""The working frame (core/frame.py): centre, scale and pose, and its inverse."""

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.frame import Frame, auto_pose, unit_frame
from o3d_cpun.core.geometry.spherical import random_rotation, to_spherical

from .conftest import QUICK


def test_unit_frame_is_centred_on_the_mean_and_divided_by_the_rms_radius():
    p = np.random.default_rng(0).normal(size=(1000, 3)) * [3.0, 2.0, 1.0] + [1e6, -5.0, 2.0]
    centre, scale, q = unit_frame(p)
    np.testing.assert_allclose(centre, p.mean(axis=0), rtol=1e-15)
    assert scale == pytest.approx(np.sqrt(np.mean(np.sum((p - centre) ** 2, axis=1))))
    np.testing.assert_allclose(q.mean(axis=0), 0.0, atol=1e-9)
    assert np.mean(np.sum(q * q, axis=1)) == pytest.approx(1.0)
    assert q.dtype == np.float64


def test_unit_frame_does_not_depend_on_the_memory_layout():
    p = np.random.default_rng(1).normal(size=(777, 3)).astype(np.float32)
    a = unit_frame(p)
    b = unit_frame(np.asfortranarray(p))
    assert a[0].tobytes() == b[0].tobytes() and a[1] == b[1] and a[2].tobytes() == b[2].tobytes()


def test_to_frame_and_angles_invert_the_unit_frame_and_the_rotation():
    rng = np.random.default_rng(2)
    q = rng.normal(size=(500, 3))
    rot = random_rotation(rng)
    centre, scale = np.array([10.0, -3.0, 0.5]), 2.5
    frame = Frame(centre=centre, scale=scale, rotation=rot)
    points = centre + (q @ rot) * scale                 # q = ((p - c) / s) @ R.T
    np.testing.assert_allclose(frame.to_frame(points), q, atol=1e-12)
    s = frame.angles(points)
    ref = to_spherical(q, centre=np.zeros(3))
    np.testing.assert_allclose(s.r, ref.r, rtol=1e-12)
    np.testing.assert_allclose(np.cos(s.theta), np.cos(ref.theta), atol=1e-12)
    np.testing.assert_allclose(np.cos(s.phi - ref.phi), 1.0, atol=1e-12)


def test_a_results_frame_is_the_unit_frame_turned_by_the_pose():
    p, _ = shapes.sphere(2000, seed=3)
    p = p * 2.5 + [3.0, -2.0, 1.0]                   # nothing missing: no fit
    res = complete_points(p, CompletionConfig(**QUICK))
    assert res.model is None
    mean, scale, q = unit_frame(p)
    f = res.frame
    np.testing.assert_array_equal(f.centre, mean)
    assert f.scale == scale and res.report["scale"] == scale
    np.testing.assert_allclose(f.rotation @ f.rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(f.rotation) == pytest.approx(1.0)
    np.testing.assert_allclose(f.to_frame(p), q @ f.rotation.T, atol=1e-12)
    assert res.rotation is f.rotation


def test_auto_pose_turns_with_the_cloud():
    """A rotated copy gets the same canonical frame, carried along: the quick fill that
    the principal axes include is fitted in the observed points' own principal frame."""
    from o3d_cpun.core.complete import _quick_fill
    p, _ = shapes.sample_shape("ellipsoid", 2000, 2)
    _, _, q = unit_frame(p[p[:, 0] < 0.35])
    cfg = CompletionConfig(**QUICK)
    Q = random_rotation(np.random.default_rng(7))
    a, info_a = auto_pose(q, cfg, _quick_fill)
    b, info_b = auto_pose(q @ Q.T, cfg, _quick_fill)
    np.testing.assert_allclose(b, a @ Q.T, atol=1e-9)
    assert info_a["orientation"] == info_b["orientation"] and info_a["fill_points"] > 0
    np.testing.assert_allclose(a @ a.T, np.eye(3), atol=1e-12)
