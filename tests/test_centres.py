"""Holes the global centre cannot see, completed about local centres (core/centres.py)."""

import numpy as np
import pytest
from scipy.spatial import cKDTree

from o3d_cpun.config import CompletionConfig
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.geometry.rims import boundary_points, find_rims
from o3d_cpun.core.complete import complete_points

CFG = CompletionConfig(epochs=30, restarts=1, max_fit_points=300)


def _torus(n: int, seed: int = 0, major: float = 1.0, minor: float = 0.35) -> np.ndarray:
    """``n`` points uniform by area on a torus about z (rejection on the tube angle)."""
    rng = np.random.default_rng(seed)
    out, got = [], 0
    while got < n:
        u, v = rng.uniform(-np.pi, np.pi, (2, 2 * n))
        keep = rng.random(2 * n) < (major + minor * np.cos(v)) / (major + minor)
        u, v = u[keep], v[keep]
        ring = major + minor * np.cos(v)
        out.append(np.stack([ring * np.cos(u), ring * np.sin(u), minor * np.sin(v)], axis=1))
        got += out[-1].shape[0]
    return np.vstack(out)[:n]


@pytest.fixture(scope="module")
def hidden_hole():
    """A torus with a hole in its outer wall: from the centre, the hole's directions see
    the inner wall first, so the density on the global grid shows no hole there."""
    p = _torus(6000, seed=1)
    cut = np.linalg.norm(p - [1.35, 0.0, 0.0], axis=1) < 0.25
    res = complete_points(p[~cut], CFG.replace(strict=True))    # the invariants checked
    return p[~cut], p[cut], res


def test_a_hole_hidden_from_the_centre_is_completed_about_a_local_centre(hidden_hole):
    obs, removed, res = hidden_hole
    local = [e for e in res.report["centres"] if e["centre"] == "local"]
    assert len(local) == 1, res.report["centres"]
    assert "hidden" in local[0]["why"] and "behind" in local[0]["why"]
    k = local[0]["points_added"]
    assert k > 10
    new = res.completed_points[-k:]          # the local passes' points come last
    d, _ = cKDTree(removed).query(new)
    assert np.median(d) < 0.05, np.median(d)   # on the removed outer wall (tube radius 0.35)
    # the local centre lies inside the tube, behind the hole
    c = np.asarray(local[0]["local_centre"])
    assert abs(np.hypot(c[0], c[1]) - 1.0) < 0.35 and abs(c[2]) < 0.35


def test_the_global_pass_alone_leaves_the_hidden_hole_open(hidden_hole):
    obs, removed, _ = hidden_hole
    res = complete_points(obs, CFG.replace(local_centres=False))
    assert res.report["centres"] == []
    new = res.completed_points
    near = cKDTree(removed).query(new)[0] < 0.05 if new.shape[0] else np.zeros(0, bool)
    assert near.sum() < 5


def test_local_completion_keeps_the_originals_bit_identical_and_in_order(hidden_hole):
    obs, _, res = hidden_hole
    n = obs.shape[0]
    assert res.points[:n].tobytes() == obs.tobytes()
    assert not res.completed_mask[:n].any() and res.completed_mask[n:].all()
    assert np.isfinite(res.points).all() and np.isfinite(res.confidence).all()
    assert ((res.confidence >= 0) & (res.confidence <= 1)).all()


def test_a_star_shaped_cloud_never_switches():
    p, _ = shapes.sphere(4000, seed=2)
    obs = p[~shapes.cut_cap(p, [1.0, 0.2, 0.1], 0.6)]
    res = complete_points(obs, CFG)
    entries = res.report["centres"]
    assert len(entries) == 1 and entries[0]["centre"] == "global"
    assert "in view of the global centre" in entries[0]["why"]
    off = complete_points(obs, CFG.replace(local_centres=False))
    assert res.points.tobytes() == off.points.tobytes()


def test_the_rim_of_a_cut_cap_is_found_with_its_hole_side():
    p, _ = shapes.sphere(5000, seed=3)
    axis = np.array([0.0, 0.6, 0.8])
    obs = p[~shapes.cut_cap(p, axis, 0.5)]
    rims, _ = find_rims(obs)
    assert len(rims) == 1
    rim = rims[0]
    # the rim is the circle at 0.5 rad about the axis; the hole lies along +axis
    assert np.linalg.norm(rim.centroid - np.cos(0.5) * axis) < 0.1
    assert rim.normal @ axis > 0.95
    assert abs(rim.radius - np.sin(0.5)) < 0.1


def test_a_closed_surface_has_no_rim():
    p, _ = shapes.ellipsoid(5000, seed=4)
    assert find_rims(p)[0] == []
    edge, spacing = boundary_points(p)
    assert spacing > 0 and edge.mean() < 0.02


def test_boundary_points_in_chunks_give_the_answer_of_one_piece(monkeypatch):
    from o3d_cpun.core.geometry import rims
    p, _ = shapes.ellipsoid(6000, seed=1)
    p = p[~shapes.cut_cap(p, [0.6, -0.5, 0.6], np.radians(35))]
    whole = boundary_points(p)
    monkeypatch.setattr(rims, "BOUNDARY_CHUNK", 1000)
    chunked = boundary_points(p)
    assert whole[0].any()
    assert np.array_equal(whole[0], chunked[0]) and whole[1] == chunked[1]
