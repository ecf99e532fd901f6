"""A cloud of separate pieces, completed piece by piece (core/pieces.py)."""

import numpy as np
import pytest

from o3d_cpun.config import CompletionConfig
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.complete import complete_points
from o3d_cpun.errors import SeparatePiecesError

CFG = CompletionConfig(epochs=30, restarts=1, max_fit_points=300)
FAR = np.array([6.0, 0.0, 0.0])


def _two_holed_spheres():
    """Two spheres 6 apart (radius 1 at the origin, 0.6 at FAR), each with a cap cut
    away; float32, as a scanner writes them."""
    a, _ = shapes.sphere(2000, seed=1)
    b, _ = shapes.sphere(1200, seed=2, radius=0.6)
    a = a[~shapes.cut_cap(a, [1.0, 0.0, 0.3], 0.5)]
    b = b[~shapes.cut_cap(b, [0.0, 0.4, 1.0], 0.6)]
    return a, b + FAR


@pytest.fixture(scope="module")
def two_pieces():
    a, b = _two_holed_spheres()
    p = np.vstack([b, a]).astype(np.float32)        # the smaller piece first
    normals = p / np.linalg.norm(p - np.where(np.arange(len(p))[:, None] < len(b), FAR, 0),
                                 axis=1, keepdims=True)
    return p, len(b), complete_points(p, CFG, normals=normals)


def test_each_piece_is_completed_on_its_own_surface(two_pieces):
    p, nb, res = two_pieces
    new = res.completed_points.astype(np.float64)
    assert new.shape[0] > 20
    on_a = np.abs(np.linalg.norm(new, axis=1) - 1.0) < 0.05
    on_b = np.abs(np.linalg.norm(new - FAR, axis=1) - 0.6) < 0.05
    assert (on_a | on_b).all()                      # nothing between or around the pieces
    assert on_a.sum() > 10 and on_b.sum() > 10      # both holes filled
    # each piece's points lie in its own cap
    assert (new[on_a] @ np.array([1.0, 0.0, 0.3]) > 0.7).all()
    assert ((new[on_b] - FAR) @ np.array([0.0, 0.4, 1.0]) > 0.3).all()


def test_the_originals_come_back_bit_identical_and_in_order(two_pieces):
    p, _, res = two_pieces
    n = p.shape[0]
    assert res.points.dtype == np.float32
    assert res.points[:n].tobytes() == p.tobytes()
    assert not res.completed_mask[:n].any() and res.completed_mask[n:].all()
    assert (res.confidence[:n] == 1).all() and np.isfinite(res.confidence).all()
    assert res.normals.shape == res.points.shape and np.isfinite(res.normals).all()


def test_the_report_lists_each_piece(two_pieces):
    p, nb, res = two_pieces
    rep = res.report
    pieces = rep["pieces"]
    assert [s["piece"] for s in pieces] == [0, 1]
    assert sorted(s["points"] for s in pieces) == sorted([nb, p.shape[0] - nb])
    assert sum(s["points_added"] for s in pieces) == rep["points_added"] == res.n_completed
    assert all(s["points_added"] > 0 and s["regions"] for s in pieces)
    assert len(res.pieces) == 2 and res.model is None
    assert {r["piece"] for r in rep["regions"]} == {0, 1}
    # each piece's hole surfaces, as its regions
    assert {h["piece"] for h in rep["holes"]} == {0, 1}
    assert len(rep["holes"]) == len(rep["regions"])
    import json
    json.dumps(rep.to_dict())


def test_a_speck_stays_observed_and_uncompleted():
    a, b = _two_holed_spheres()
    speck = np.random.default_rng(3).normal(scale=0.01, size=(20, 3)) + [0.0, 9.0, 0.0]
    p = np.vstack([a, b, speck])
    res = complete_points(p, CFG)
    assert res.points[:p.shape[0]].tobytes() == p.tobytes()
    assert (np.linalg.norm(res.completed_points - [0.0, 9.0, 0.0], axis=1) > 1.0).all()
    assert res.report["pieces"][-1]["piece"] == -1
    assert res.report["pieces"][-1]["points"] == 20


def test_a_region_completes_only_the_pieces_it_touches():
    a, b = _two_holed_spheres()
    p = np.vstack([a, b])
    mask = np.zeros(p.shape[0], dtype=bool)
    mask[a.shape[0]:] = True                        # every point of the second piece
    res = complete_points(p, CFG, region=mask)
    new = res.completed_points
    assert new.shape[0] > 10
    assert (np.linalg.norm(new - FAR, axis=1) < 1.0).all()


def test_separate_pieces_are_refused_on_request():
    a, b = _two_holed_spheres()
    with pytest.raises(SeparatePiecesError, match="2 separate pieces.*on_not_star='raise'"):
        complete_points(np.vstack([a, b]), CFG.replace(on_not_star="raise"))
