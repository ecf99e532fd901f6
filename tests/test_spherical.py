import numpy as np
import pytest

from o3d_cpun.core.spherical import from_spherical, to_spherical


def test_round_trip_float64_within_1e12():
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
