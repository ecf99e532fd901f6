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
