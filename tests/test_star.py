"""How far a cloud is from star-shaped about its centre (core/geometry/star.py)."""

import numpy as np

from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.geometry.spherical import to_spherical
from o3d_cpun.core.geometry.star import non_star_share, piece_labels, separate_pieces


def _share(points, **kw):
    s = to_spherical(points, centre=np.zeros(3))
    return non_star_share(s.theta, s.phi, s.r, **kw)


def test_a_sphere_is_star_shaped():
    p, _ = shapes.sphere(5000, seed=0)
    assert _share(p) == 0.0


def test_a_convex_box_seen_at_grazing_angles_is_star_shaped():
    p, _ = shapes.cuboid(8000, seed=1)
    assert _share(p) < 0.02


def test_two_nested_spheres_are_not_star_shaped():
    a, _ = shapes.sphere(4000, seed=2)
    b, _ = shapes.sphere(4000, seed=3, radius=0.4)
    assert _share(np.vstack([a, b])) > 0.9         # every direction sees two surfaces


def test_the_share_counts_only_the_directions_that_see_two_surfaces():
    a, _ = shapes.sphere(6000, seed=4)
    b, _ = shapes.sphere(6000, seed=5, radius=0.5)
    inner = b[b[:, 2] > 0.25]                       # a second wall over a quarter of the sky
    share = _share(np.vstack([a, inner]))
    assert 0.15 < share < 0.4, share


def test_a_gap_below_the_threshold_is_one_surface():
    a, _ = shapes.sphere(4000, seed=6)
    b, _ = shapes.sphere(4000, seed=7, radius=0.9)
    both = np.vstack([a, b])
    assert _share(both, gap=0.2) < 0.05             # 10 % apart: one thick surface
    assert _share(both, gap=0.05) > 0.9


def test_an_empty_or_sparse_cloud_has_no_share():
    assert non_star_share(np.zeros(0), np.zeros(0), np.zeros(0)) == 0.0
    p, _ = shapes.sphere(30, seed=8)
    assert _share(p, points_per_cell=2.0) == 0.0    # no cell with min_count points


def test_one_object_is_one_piece():
    p, _ = shapes.cuboid(3000, seed=9)
    assert separate_pieces(p) == [3000]


def test_two_objects_apart_are_two_pieces_and_a_speck_is_none():
    a, _ = shapes.sphere(2000, seed=10)
    b, _ = shapes.sphere(1000, seed=11, radius=0.5)
    speck = np.random.default_rng(12).normal(scale=0.01, size=(20, 3)) + [0.0, 0.0, 9.0]
    assert separate_pieces(np.vstack([a, b + [4.0, 0.0, 0.0]])) == [2000, 1000]
    assert separate_pieces(np.vstack([a, speck])) == [2000]        # 1 % is no piece


def test_large_clouds_are_judged_on_a_seeded_subsample():
    from o3d_cpun.core.geometry.star import PIECES_SAMPLE
    a, _ = shapes.sphere(30000, seed=13)
    b, _ = shapes.sphere(10000, seed=14)
    sizes = separate_pieces(np.vstack([a, b + [5.0, 0.0, 0.0]]), seed=1)
    assert len(sizes) == 2 and sum(sizes) == PIECES_SAMPLE
    assert sizes == separate_pieces(np.vstack([a, b + [5.0, 0.0, 0.0]]), seed=1)


def test_every_point_gets_its_piece_and_specks_none():
    a, _ = shapes.sphere(2000, seed=15)
    b, _ = shapes.sphere(1000, seed=16, radius=0.5)
    speck = np.random.default_rng(17).normal(scale=0.01, size=(20, 3)) + [0.0, 0.0, 9.0]
    labels = piece_labels(np.vstack([b + [4.0, 0.0, 0.0], a, speck]))
    assert (labels[:1000] == 1).all() and (labels[1000:3000] == 0).all()   # largest is 0
    assert (labels[3000:] == -1).all()


def test_every_point_of_a_large_cloud_gets_the_piece_of_its_subsample_neighbour():
    a, _ = shapes.sphere(30000, seed=18)
    b, _ = shapes.sphere(10000, seed=19)
    labels = piece_labels(np.vstack([a, b + [5.0, 0.0, 0.0]]), seed=2)
    assert (labels[:30000] == 0).all() and (labels[30000:] == 1).all()
