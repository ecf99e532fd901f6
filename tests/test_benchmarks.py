"""The benchmarks' own measures (benchmarks/ is not installed; the tests import it from
the repository root, as the scripts are run)."""

import numpy as np
import pytest

from benchmarks.confidence import generated_case, true_error


def test_true_error_to_the_removed_part_or_the_whole_surface():
    case = generated_case("sphere")
    # a point of the observed surface, far from the removed cap: on the surface, but as
    # far from the hole as the sphere allows
    far = case["observed"][np.argmin(case["observed"] @ np.array([0.7, -0.5, 0.5]))]
    near = case["truth"][:5] * 1.01            # just outside the removed cap
    pts = np.vstack([far[None], near])
    removed, whole = true_error(case, pts), true_error(case, pts, "surface")
    assert removed[0] > 0.5 and whole[0] < 0.02
    assert np.all(whole <= removed + 1e-12)
    np.testing.assert_allclose(removed[1:], whole[1:], atol=2e-3)
    with pytest.raises(ValueError, match="error_to"):
        true_error(case, pts, "mesh")


def test_true_error_to_a_mesh_is_the_exact_distance():
    """With a mesh the whole-surface error is the point-to-triangle distance (Open3D's
    raycasting scene), not a distance to samples."""
    pytest.importorskip("open3d")
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    case = {"mesh": (v, np.array([[0, 1, 2]])), "truth": v}
    pts = np.array([[0.2, 0.2, 0.3], [2.0, 0.0, 0.0], [0.25, 0.25, 0.0]])
    np.testing.assert_allclose(true_error(case, pts, "surface"), [0.3, 1.0, 0.0], atol=1e-6)
    # the samples' distance is larger away from the vertices
    assert true_error(case, pts)[0] > 0.3


def test_mesh_normals_are_the_nearest_triangles_unit_normals():
    """completed_surface.py scores completed normals against the nearest triangle's."""
    pytest.importorskip("open3d")
    from benchmarks.completed_surface import mesh_normals
    from benchmarks.scans import mesh_scene
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0],        # z = 0
                  [3.0, 0.0, 0.0], [3.0, 1.0, 0.0], [3.0, 0.0, 1.0]])        # x = 3
    t = np.array([[0, 1, 2], [3, 4, 5]])
    pts = np.array([[0.2, 0.2, 0.4], [2.9, 0.2, 0.2], [0.1, 0.1, -0.3]])
    n = mesh_normals(mesh_scene((v, t)), pts)
    np.testing.assert_allclose(np.abs(n), [[0, 0, 1], [1, 0, 0], [0, 0, 1]], atol=1e-6)


def test_observed_gap_is_relative_to_the_working_frames_diagonal():
    """The gap is in the units of ``error_terms`` (relative to a diagonal): it does not
    change with the cloud's units, it is about the arc term where the completion meets the
    observed surface (session 20: it was first saved in the cloud's units), and it is
    finite and at least 0 for every completed point."""
    import dataclasses

    from benchmarks.confidence import observed_gap
    from o3d_cpun import CompletionConfig, complete_points

    from .conftest import FAST
    case = generated_case("sphere")
    res = complete_points(case["observed"][::6], CompletionConfig(**FAST))
    gap = observed_gap(res)
    assert gap.shape == (res.n_completed,) and np.isfinite(gap).all() and (gap >= 0).all()
    report = {**res.report, "centre": list(1000.0 * np.asarray(res.report["centre"])),
              "scale": 1000.0 * res.report["scale"]}
    mm = dataclasses.replace(res, points=1000.0 * res.points, report=report)
    np.testing.assert_allclose(observed_gap(mm), gap, rtol=1e-9)
    # the middle of the 40-degree cap lies about 0.7 radii (0.2 diagonals) from its rim
    assert 0.1 < gap.max() < 0.4
    from o3d_cpun.core.pipeline import error_terms
    assert 0.7 < np.median(gap / error_terms(res)["arc"]) < 1.6


def test_cloud_quality_joins_the_same_completions_only(tmp_path):
    """cloud_quality.py joins a confidence.py file and a confidence_pseudo.py file by case
    and seed, and refuses two different completions of one case (their point counts)."""
    import json

    from benchmarks.cloud_quality import join, load_confidence, load_pseudo
    conf = {"cases": {"cone": {"estimate": {
        "0": {"points": 10, "spearman": -0.6, "mean_error_rel": 0.02,
              "mean_confidence": 0.3},
        "1": {"points": 12, "spearman": None}}}}}
    pseudo = {"runs": [{"case": "cone", "seed": 0, "points": 10,
                        "pseudo_mean_error_rel": 0.01},
                       {"case": "cone", "seed": 1, "points": 12,
                        "pseudo_mean_error_rel": 0.05}]}
    a, b = tmp_path / "c.json", tmp_path / "p.json"
    a.write_text(json.dumps(conf))
    b.write_text(json.dumps(pseudo))
    rows = join(load_confidence(str(a)), load_pseudo(str(b)))
    assert rows == [{"case": "cone", "seed": 0, "error": 0.02, "confidence": 0.3,
                     "pseudo_error": 0.01}]          # seed 1 has no rho (too few points)
    pseudo["runs"][0]["points"] = 11
    b.write_text(json.dumps(pseudo))
    with pytest.raises(SystemExit, match="not the same completion"):
        join(load_confidence(str(a)), load_pseudo(str(b)))


def test_pseudo_hole_room_detects_what_the_completion_detects():
    """pseudo_hole_room.py makes the detection without fitting; it must be the
    completion's own (the same missing cells), or its table describes other holes."""
    from benchmarks.pseudo_hole_room import detection, room
    from o3d_cpun import CompletionConfig, complete_points
    from o3d_cpun.core.select import copy_step

    from .conftest import FAST
    obs = generated_case("sphere")["observed"][::6]
    cfg = CompletionConfig(**FAST)
    det = detection(obs, cfg)
    res = complete_points(obs, cfg)
    np.testing.assert_array_equal(det.missing, res.detection.missing)
    n_phi = det.grid.n_phi
    assert [w for w, _ in room(det, [1.0])] == [
        int(np.unique(r.cells[:, 1]).shape[0]) for r in res.detection.regions]
    # no room: half the columns, or a copy that would come round to the hole
    assert copy_step(n_phi // 2, n_phi) is None and copy_step(3, n_phi, 1.0) == 3
    assert copy_step(n_phi // 3 + 1, n_phi, 2.0) is None
