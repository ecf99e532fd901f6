"""The seeded synthetic surfaces with exact ground truth (core/evaluation/shapes.py)."""

import numpy as np
import pytest

from o3d_cpun.core.evaluation import shapes


def _on_surface(name, p):
    """Distance of each point to the named default surface (0 on it)."""
    x, y, z = p.T
    if name == "sphere":
        return np.abs(np.linalg.norm(p, axis=1) - 1.0)
    if name == "ellipsoid":
        return np.abs((x / 0.6) ** 2 + (y / 0.4) ** 2 + (z / 0.3) ** 2 - 1.0)
    if name == "cylinder":
        side = np.abs(np.hypot(x, y) - 0.5)
        cap = np.minimum(np.abs(z), np.abs(z - 1.0))
        return np.minimum(side, cap)
    if name == "cone":
        side = np.abs(np.hypot(x, y) - 0.5 * (1.0 - z))
        return np.minimum(side, np.abs(z))
    if name == "cuboid":
        h = np.array([0.5, 0.35, 0.25])
        return np.min(np.abs(np.abs(p) - h), axis=1)
    raise AssertionError(name)


@pytest.mark.parametrize("name", sorted(shapes.SHAPES))
def test_every_shape_samples_its_surface_with_outward_unit_normals(name):
    p, n = shapes.sample_shape(name, 3000, seed=1)
    assert p.shape == n.shape == (3000, 3)
    assert _on_surface(name, p).max() < 1e-9
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", n, p - p.mean(axis=0)) > -1e-9)
    q, _ = shapes.sample_shape(name, 3000, seed=1)
    np.testing.assert_array_equal(p, q)                   # seeded
    assert not np.array_equal(p, shapes.sample_shape(name, 3000, seed=2)[0])


def test_sampling_is_uniform_by_area():
    p, _ = shapes.cuboid(60000, seed=0, size=(1.0, 0.7, 0.5))
    top = np.abs(p[:, 2] - 0.25) < 1e-12                  # a 1 x 0.7 face of 3.1 in all
    assert top.mean() == pytest.approx(0.7 / (2 * (0.7 + 0.5 + 0.35)), rel=0.03)


def test_unknown_shape_is_refused():
    with pytest.raises(ValueError, match="unknown shape 'torus'"):
        shapes.sample_shape("torus", 10)


def test_cuts_select_a_box_and_a_cap():
    p, _ = shapes.sphere(5000, seed=3)
    box = shapes.cut_box(p, [0.5, -1, -1], [1, 1, 1])
    np.testing.assert_array_equal(box, p[:, 0] >= 0.5)
    cap = shapes.cut_cap(p, [0, 0, 2.0], np.radians(60))
    np.testing.assert_array_equal(cap, (p - p.mean(0))[:, 2] / np.linalg.norm(
        p - p.mean(0), axis=1) >= 0.5)


def test_a_double_wall_adds_points_just_outside_the_rim():
    p, _ = shapes.sphere(5000, seed=4)
    cut = shapes.cut_cap(p, [0, 0, 1], np.radians(30))
    doubled = shapes.double_wall(p, cut, n=40)
    assert doubled.shape[0] == (~cut).sum() + 40
    np.testing.assert_array_equal(doubled[:-40], p[~cut])
    r = np.linalg.norm(doubled[-40:] - p[~cut].mean(0), axis=1)
    assert r.min() > 1.0                                   # 5 % farther out


def test_mesh_sampling_stays_on_the_triangles():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    t = np.array([[0, 1, 2], [0, 1, 3]])                  # two faces of equal area
    s = shapes.sample_mesh(v, t, 4000, seed=0)
    on_xy, on_xz = np.abs(s[:, 2]) < 1e-12, np.abs(s[:, 1]) < 1e-12
    assert np.all(on_xy | on_xz) and on_xy.mean() == pytest.approx(0.5, abs=0.05)
    assert np.all(s[on_xy, 0] + s[on_xy, 1] <= 1 + 1e-12)
    with pytest.raises(ValueError, match="no triangle"):
        shapes.sample_mesh(v, np.zeros((0, 3), int), 10)
