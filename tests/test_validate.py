"""Validation of input clouds (core/validate.py): one typed error naming the cause."""

import numpy as np
import pytest

from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.validate import check_degenerate, check_points
from o3d_cpun.errors import (CompletionError, DegenerateCloudError, InputError,
                             InvalidPointsError, TooFewPointsError)


def _with_invalid():
    p, _ = shapes.sphere(300, seed=0)
    bad = p.copy()
    bad[[5, 17]] = np.nan
    bad[40, 1] = np.inf
    return p, bad


def test_valid_points_come_back_as_a_view_of_the_input():
    p, _ = shapes.sphere(300, seed=1)
    chk = check_points(p, min_points=50)
    assert chk.points is p and chk.dropped.size == 0
    np.testing.assert_array_equal(chk.source_index, np.arange(300))
    assert chk.source_index.dtype == np.int64


def test_nan_and_inf_rows_raise_with_the_count_and_the_first_row():
    _, bad = _with_invalid()
    with pytest.raises(InvalidPointsError, match=r"3 of 300 point.*NaN or infinite.*row 5"
                       r".*on_invalid='drop'"):
        check_points(bad, min_points=50)


def test_nan_and_inf_rows_are_dropped_on_request_in_order():
    p, bad = _with_invalid()
    chk = check_points(bad, min_points=50, on_invalid="drop")
    keep = np.setdiff1d(np.arange(300), [5, 17, 40])
    assert chk.points.tobytes() == p[keep].tobytes()
    np.testing.assert_array_equal(chk.source_index, keep)
    assert chk.dropped.tolist() == [5, 17, 40]
    assert np.isnan(bad[5]).all()                     # the input is not modified


def test_too_few_valid_points_name_the_count():
    p, bad = _with_invalid()
    with pytest.raises(TooFewPointsError, match=r"297 valid point.*min_points=298.*3 dropped"):
        check_points(bad, min_points=298, on_invalid="drop")
    with pytest.raises(TooFewPointsError, match=r"empty \(0 points"):
        check_points(np.zeros((0, 3)), min_points=4)


@pytest.mark.parametrize("make, what", [
    (lambda: np.ones((200, 3)) * 3.0, "identical"),
    (lambda: np.outer(np.linspace(-1, 1, 200), [1.0, 2.0, 3.0]), "collinear"),
    (lambda: np.c_[np.random.default_rng(0).random((200, 2)), np.full(200, 0.5)], "coplanar"),
    (lambda: 1e6 + np.outer(np.linspace(-1, 1, 200), [1.0, 0.0, 0.0]), "collinear"),
])
def test_degenerate_clouds_say_which_degeneracy(make, what):
    with pytest.raises(DegenerateCloudError, match=what):
        check_points(make(), min_points=50)


def test_principal_extents_of_a_solid_cloud():
    p, _ = shapes.cuboid(4000, seed=2, size=(2.0, 1.0, 0.5))
    s = check_degenerate(p)
    assert s.shape == (3,) and s[0] > s[1] > s[2] > 0


@pytest.mark.parametrize("points, match", [
    (np.zeros((10, 2)), r"\(n, 3\) array, got shape \(10, 2\)"),
    (np.zeros(30), r"got shape \(30,\)"),
    (np.array([["a", "b", "c"]] * 60), "real numbers"),
    (np.zeros((60, 3), dtype=complex), "real numbers"),
])
def test_wrong_shapes_and_types_are_input_errors(points, match):
    with pytest.raises(InputError, match=match) as e:
        check_points(points, min_points=50)
    assert isinstance(e.value, CompletionError) and isinstance(e.value, ValueError)


def test_integer_coordinates_are_accepted_as_they_are():
    rng = np.random.default_rng(3)
    p = rng.integers(-100, 100, size=(500, 3))
    chk = check_points(p, min_points=50)
    assert chk.points.dtype == p.dtype and chk.points is p


def test_no_region_is_none():
    from o3d_cpun.core.validate import check_region
    p, _ = shapes.sphere(100, seed=4)
    assert check_region(None, p, 100, np.arange(100)) is None


def test_a_region_box_selects_the_points_inside_it():
    from o3d_cpun.core.validate import check_region
    p, _ = shapes.sphere(300, seed=5)
    reg = check_region(([0.0, -1, -1], [1, 1, 1]), p, 300, np.arange(300))
    assert reg.kind == "box" and reg.box.tolist() == [[0.0, -1, -1], [1, 1, 1]]
    np.testing.assert_array_equal(reg.selected, p[:, 0] >= 0)

    class Box:                                        # Open3D's AxisAlignedBoundingBox
        def get_min_bound(self):
            return np.array([0.0, -1, -1])

        def get_max_bound(self):
            return np.array([1.0, 1, 1])

    np.testing.assert_array_equal(check_region(Box(), p, 300, np.arange(300)).selected,
                                  reg.selected)


def test_a_region_mask_or_indices_are_over_the_input_rows():
    from o3d_cpun.core.validate import check_region
    p, bad = _with_invalid()                          # rows 5, 17 and 40 invalid
    chk = check_points(bad, min_points=50, on_invalid="drop")
    mask = np.zeros(300, dtype=bool)
    mask[[3, 5, 41]] = True
    reg = check_region(mask, chk.points, 300, chk.source_index)
    assert reg.kind == "mask" and reg.selected.shape == (297,)
    np.testing.assert_array_equal(chk.source_index[reg.selected], [3, 41])
    idx = check_region(np.array([3, 5, 41, 299]), chk.points, 300, chk.source_index)
    assert idx.kind == "indices"
    np.testing.assert_array_equal(chk.source_index[idx.selected], [3, 41, 299])
    with pytest.raises(InputError, match=r"must lie in \[0, 300\)"):
        check_region(np.array([3, -1]), chk.points, 300, chk.source_index)


@pytest.mark.parametrize("region, match", [
    (np.zeros(299, dtype=bool), r"one entry per input point \(300\)"),
    (np.array([0, 300]), r"lie in \[0, 300\)"),
    (([1.0, 0, 0], [0.0, 1, 1]), "min <= max"),
    (([0.0, 0, np.nan], [1.0, 1, 1]), "finite"),
    (np.zeros((3, 3)), r"shape \(3, 3\)"),
    ("all", "a box"),
])
def test_a_region_that_is_none_of_those_is_an_input_error(region, match):
    from o3d_cpun.core.validate import check_region
    p, _ = shapes.sphere(300, seed=6)
    with pytest.raises(InputError, match=match):
        check_region(region, p, 300, np.arange(300))
