import numpy as np
import pytest

from o3d_cpun.core.geometry.spherical import (from_spherical, nearest_angle_to,
                                              random_rotation, to_spherical,
                                              unit_directions)


def test_the_round_trip_is_exact_to_1e12_in_float64():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(5000, 3)) * 3.0 + np.array([10.0, -4.0, 2.0])
    s = to_spherical(p)
    back = from_spherical(s.theta, s.phi, s.r, s.centre)
    assert np.max(np.abs(back - p)) < 1e-12
    assert np.allclose(s.centre, p.mean(axis=0))


def test_ranges_follow_eq_3_to_5():
    p = np.array([[1.0, 0, 0], [0, 1.0, 0], [0, 0, 1.0], [0, 0, -1.0], [-1.0, -0.0, 0],
                  [-1.0, 1e-300, 0]])
    s = to_spherical(p, centre=np.zeros(3))
    assert np.all((s.theta >= 0) & (s.theta <= np.pi))
    assert np.all((s.phi > -np.pi) & (s.phi <= np.pi))
    assert s.theta[2] == 0.0 and s.theta[3] == np.pi
    assert s.phi[1] == pytest.approx(np.pi / 2)
    # the negative x axis is phi = +pi, never -pi
    assert s.phi[4] == np.pi and s.phi[5] == pytest.approx(np.pi)


def test_point_at_centre_is_excluded_and_counted_not_nan():
    p = np.array([[1.0, 0, 0], [0, 0, 0], [0, 2.0, 0], [0, 0, 0]])
    s = to_spherical(p, centre=np.zeros(3))
    assert s.at_centre.tolist() == [1, 3]
    assert s.index.tolist() == [0, 2]
    assert np.isfinite(s.theta).all() and np.isfinite(s.phi).all()
    assert len(s) == 2


def test_unit_directions_and_from_spherical_are_the_inverse():
    rng = np.random.default_rng(1)
    th, ph = np.arccos(rng.uniform(-1, 1, 300)), rng.uniform(-np.pi, np.pi, 300)
    u = unit_directions(th, ph)
    np.testing.assert_allclose(np.linalg.norm(u, axis=1), 1.0)
    s = to_spherical(u * 2.0 + [1.0, 2.0, 3.0], centre=[1.0, 2.0, 3.0])
    np.testing.assert_allclose(s.theta, th, atol=1e-12)
    np.testing.assert_allclose(s.r, 2.0)
    np.testing.assert_allclose(from_spherical(s.theta, s.phi, s.r), 2.0 * u, atol=1e-12)


def test_random_rotations_are_proper_and_seeded():
    a = [random_rotation(np.random.default_rng(3)) for _ in range(2)]
    np.testing.assert_array_equal(a[0], a[1])
    rs = np.stack([random_rotation(np.random.default_rng(s)) for s in range(200)])
    np.testing.assert_allclose(rs @ rs.transpose(0, 2, 1), np.broadcast_to(np.eye(3), rs.shape),
                               atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(rs), 1.0)
    # uniform on SO(3): the image of a fixed axis has no preferred direction
    assert np.abs((rs @ [0.0, 0.0, 1.0]).mean(axis=0)).max() < 0.15


def test_nearest_angle_is_the_arc_to_the_nearest_direction():
    ref_th = np.array([0.0, np.pi / 2])
    ref_ph = np.array([0.0, 0.0])
    got = nearest_angle_to(ref_th, ref_ph, np.array([0.3, np.pi / 2, np.pi]),
                           np.array([0.0, 0.2, 0.0]))
    np.testing.assert_allclose(got, [0.3, 0.2, np.pi / 2], atol=1e-12)
