"""What the networks see of a direction (core/models/inputs.py): the restarts' frames, the input
encodings, the rim hold-out and the bending stencil."""

import math

import numpy as np
import pytest

from o3d_cpun import CompletionConfig
from o3d_cpun.core.models.inputs import (BENDING_GAP_DEG, BENDING_POINTS, BENDING_STEP_DEG,
                                         INPUT_DIMS, bending_stencil, frame_inputs,
                                         restart_frames, rim_holdout, scale_inputs)
from o3d_cpun.core.geometry.spherical import to_spherical, unit_directions


def _dirs(n=400, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(0.3, 2.8, n), rng.uniform(-np.pi, np.pi, n)


def test_restart_frames_are_fixed_rotations_starting_with_the_identity():
    f = restart_frames(5)
    assert f.shape == (5, 3, 3) and np.array_equal(f[0], np.eye(3))
    assert np.array_equal(restart_frames(3), f[:3])          # independent of the count
    assert np.allclose(f @ f.transpose(0, 2, 1), np.eye(3)) and np.allclose(np.linalg.det(f), 1)
    assert len({m.tobytes() for m in f}) == 5


@pytest.mark.parametrize("kind", ["angles", "periodic", "directions"])
def test_each_frame_sees_the_directions_turned_by_it(kind):
    th, ph = _dirs()
    f = restart_frames(3)
    x = frame_inputs(th, ph, f, kind)
    assert x.shape == (3, 400, INPUT_DIMS[kind])
    assert np.array_equal(x[0], scale_inputs(th, ph, kind))      # the identity: exactly
    assert np.array_equal(frame_inputs(th, ph, None, kind), scale_inputs(th, ph, kind))
    s2 = to_spherical(unit_directions(th, ph) @ f[2].T, centre=np.zeros(3))
    np.testing.assert_allclose(x[2], scale_inputs(s2.theta, s2.phi, kind), atol=1e-12)


def test_the_encodings_and_which_of_them_have_a_seam():
    th, ph = _dirs()
    np.testing.assert_array_equal(scale_inputs(th, ph), np.stack([th / np.pi, ph / np.pi], 1))
    np.testing.assert_allclose(scale_inputs(th, ph, "periodic"),
                               np.stack([th / np.pi, np.cos(ph), np.sin(ph)], 1))
    np.testing.assert_allclose(scale_inputs(th, ph, "directions"), unit_directions(th, ph))
    t = np.linspace(0.2, 3.0, 7)
    for kind in ("periodic", "directions"):          # no seam: phi = -pi and pi are one input
        np.testing.assert_allclose(scale_inputs(t, np.full(7, np.pi), kind),
                                   scale_inputs(t, np.full(7, -np.pi), kind), atol=1e-15)
    assert not np.allclose(scale_inputs(t, np.full(7, np.pi)),
                           scale_inputs(t, np.full(7, -np.pi)))


def test_the_rim_holdout_is_the_band_nearest_the_edge_of_the_observed_directions():
    v = np.random.default_rng(1).normal(size=(6000, 3))
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    u = u[u[:, 0] < 0.5]                                     # a 60-degree cap is empty
    th, ph = np.arccos(u[:, 2]), np.arctan2(u[:, 1], u[:, 0])
    mask = rim_holdout(th, ph, 0.1)
    assert 0.1 <= mask.mean() <= 0.5
    # held out: the points next to the empty cap, not the far side
    assert np.median(u[mask, 0]) > np.quantile(u[~mask, 0], 0.8)
    full = np.random.default_rng(2).normal(size=(6000, 3))
    full /= np.linalg.norm(full, axis=1, keepdims=True)
    assert not rim_holdout(np.arccos(full[:, 2]), np.arctan2(full[:, 1], full[:, 0]),
                           0.1).any()                        # a whole sphere has no rim


def test_the_bending_stencil_lies_in_the_empty_directions_with_its_fixed_step():
    rng = np.random.default_rng(1)
    u = rng.standard_normal((20000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    keep = u[:, 2] < np.cos(np.radians(40))                  # a 40-degree cap is empty
    th = np.arccos(u[keep, 2])
    ph = np.arctan2(u[keep, 1], u[keep, 0])
    cfg = CompletionConfig(bending=1e-3)
    st_th, st_ph = bending_stencil(th, ph, cfg)
    v = unit_directions(st_th, st_ph).reshape(5, BENDING_POINTS, 3)
    centres = v[0]
    # every centre is farther than the gap from every observed direction, so in the cap
    nearest = np.degrees(np.arccos(np.clip((centres @ u[keep].T).max(axis=1), -1, 1)))
    assert nearest.min() > BENDING_GAP_DEG and np.degrees(np.arccos(centres[:, 2])).max() < 40
    # the neighbours: atan of the step away, in two perpendicular directions
    for j in range(1, 5):
        ang = np.degrees(np.arccos(np.clip(np.sum(v[j] * centres, axis=1), -1, 1)))
        np.testing.assert_allclose(ang, np.degrees(math.atan(math.radians(BENDING_STEP_DEG))),
                                   atol=1e-6)
    assert np.abs(np.sum((v[1] - v[2]) * (v[3] - v[4]), axis=1)).max() < 1e-9
    # the same seed draws the same directions, another seed others
    assert np.array_equal(bending_stencil(th, ph, cfg)[0], st_th)
    assert not np.array_equal(bending_stencil(th, ph, cfg.replace(seed=1))[0], st_th)


def test_no_bending_stencil_where_nothing_is_empty():
    u = np.random.default_rng(3).standard_normal((40000, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    assert bending_stencil(np.arccos(u[:, 2]), np.arctan2(u[:, 1], u[:, 0]),
                           CompletionConfig()) is None
