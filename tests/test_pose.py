import numpy as np
import pytest

from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.core.geometry import pose
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.evaluation.metrics import detection_metrics
from o3d_cpun.core.geometry.spherical import random_rotation

from .conftest import QUICK


def _rotation(seed):
    return random_rotation(np.random.default_rng(seed))


def test_orientations_are_the_24_proper_signed_permutations():
    o = pose.orientations()
    assert o.shape == (24, 3, 3)
    np.testing.assert_array_equal(o[0], np.eye(3))
    assert np.allclose(np.linalg.det(o), 1.0)
    assert len({m.tobytes() for m in o}) == 24


def test_principal_frame_is_the_same_for_a_rotated_copy():
    p, _ = shapes.sample_shape("ellipsoid", 5000, 0)
    p = p[p[:, 0] < 0.4]                      # a cut, so the third moments are not zero
    a, w = pose.principal_frame(p)
    R = _rotation(5)
    b, w2 = pose.principal_frame(p @ R.T)
    np.testing.assert_allclose(w, w2, rtol=1e-9)
    np.testing.assert_allclose(b @ R, a, atol=1e-8)   # the same axes, carried along
    assert np.linalg.det(a) > 0 and w[0] >= w[1] >= w[2]


def test_seam_clearance_is_the_angle_to_the_nearer_pole_or_the_seam():
    u = np.array([[0, 0, 1.0], [1.0, 0, 0], [-1.0, 0, 0], [0, 1.0, 0], [-1, 1, 0.0]])
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    np.testing.assert_allclose(np.degrees(pose.seam_clearance(u)), [0, 90, 0, 90, 45],
                               atol=1e-9)


def test_choice_moves_a_polar_hole_to_the_equator_away_from_the_seam():
    dirs = np.array([[0.05, 0.0, 1.0], [-0.05, 0.02, 1.0]])
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    k, clear = pose.choose_orientation(dirs)
    assert clear[0] < 10 and clear[k] == pytest.approx(pose.SAFE_DEG)
    moved = dirs @ pose.orientations()[k].T
    assert np.all(np.degrees(pose.seam_clearance(moved)) > pose.SAFE_DEG)


def test_pose_auto_fills_a_polar_hole_and_keeps_the_originals():
    p, _ = shapes.sample_shape("ellipsoid", 5000, 1)
    cut = p[:, 2] > 0.22                       # the top of the ellipsoid: a hole at the pole
    obs = p[~cut] @ _rotation(3).T
    res = complete_points(obs, CompletionConfig(**QUICK, pose="auto"))
    assert res.points[:obs.shape[0]].tobytes() == obs.tobytes()
    assert res.report["pose"]["mode"] == "auto"
    R = res.rotation
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert res.report["pose"]["clearance_deg"] > res.report["pose"]["clearance_identity_deg"]
    d = detection_metrics(res, obs, p[cut] @ _rotation(3).T)
    assert d["found"] > 0.8 and d["false_flag"] < 0.05
    assert np.isfinite(res.points).all() and res.n_completed > 0


def test_pose_auto_completion_turns_with_the_cloud():
    """A rotated copy gets the same canonical frame (the quick fill that the principal axes
    include is fitted in the observed points' own principal frame), so the same completion,
    turned: benchmarks/rotation.py measured the same accuracy for every rotation."""
    p, _ = shapes.sample_shape("ellipsoid", 2000, 2)
    obs = p[p[:, 0] < 0.35]
    Q = _rotation(7)
    cfg = CompletionConfig(**{**QUICK, "epochs": 20, "restarts": 1})
    a = complete_points(obs, cfg)
    b = complete_points(obs @ Q.T, cfg)
    np.testing.assert_allclose(b.rotation, a.rotation @ Q.T, atol=1e-9)
    assert a.n_completed == b.n_completed > 0
    np.testing.assert_allclose(b.completed_points, a.completed_points @ Q.T, atol=1e-3)


def test_probes_find_what_one_look_misses_at_its_poles():
    calls = []

    def detect(frame):
        calls.append(frame)
        # pretend each look sees one hole along principal axis 0, in the principal frame
        return np.array([[1.0, 0.0, 0.0]])

    d = pose.probe_directions(detect)
    assert len(calls) == 3
    # the look with axis 0 on z has the hole at its pole and drops it; the others keep it
    assert d.shape == (2, 3)


def test_pose_none_is_the_identity():
    p, _ = shapes.sample_shape("sphere", 2000, 0)
    res = complete_points(p[p[:, 0] < 0.3], CompletionConfig(**{**QUICK, "epochs": 10},
                                                             pose="none"))
    np.testing.assert_array_equal(res.rotation, np.eye(3))
    assert res.report["pose"] == {"mode": "none", "rotation": np.eye(3).tolist()}


def test_pose_auto_is_the_default():
    assert CompletionConfig().pose == "auto"
