"""complete(..., viewpoint=...): one camera's view of an object (core/geometry/view.py)."""

import numpy as np
import pytest

import o3d_cpun
from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.detect import detect_missing
from o3d_cpun.core.geometry.grid import make_grid
from o3d_cpun.core.geometry.spherical import to_spherical
from o3d_cpun.core.geometry.view import camera_centre, estimate_centre, unseen_cells
from o3d_cpun.errors import ConfigError, InputError

from .conftest import QUICK

#: The camera of the half-sphere view: on +x, three radii from the sphere's centre.
CAMERA = np.array([3.0, 0.0, 0.0])
FAST = dict(QUICK, epochs=30, restarts=1)


def sphere_view(n: int = 4000, seed: int = 0, centre=(0.0, 0.0, 0.0)):
    """What a camera at ``centre + CAMERA`` sees of a unit sphere about ``centre``: the
    cap ``x > 1/3`` (its silhouette), and the hidden rest."""
    p, _ = shapes.sphere(n, seed)
    seen = p[:, 0] > 1.0 / 3.0
    c = np.asarray(centre)
    return p[seen] + c, p[~seen] + c


def extrinsic_at(eye: np.ndarray) -> np.ndarray:
    """An Open3D world -> camera extrinsic of a camera at ``eye`` looking along -x (z
    forward, y down), exact in floating point: R is a signed permutation."""
    rot = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])
    ext = np.eye(4)
    ext[:3, :3], ext[:3, 3] = rot, -rot @ eye
    return ext


@pytest.fixture(scope="module")
def half_view():
    """The half-sphere view (offset, so that the camera is not at a round position)
    completed with the viewpoint, as a vector."""
    c = np.array([0.5, -0.25, 2.0])
    vis, hidden = sphere_view(centre=c)
    res = complete_points(vis, CompletionConfig(**FAST), viewpoint=c + CAMERA)
    return res, vis, hidden, c


def test_camera_centre_of_an_extrinsic_is_minus_r_transpose_t():
    rng = np.random.default_rng(1)
    q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    q *= np.sign(np.linalg.det(q))
    eye = np.array([0.3, -2.0, 5.0])
    ext = np.eye(4)
    ext[:3, :3], ext[:3, 3] = q, -q @ eye
    assert np.allclose(camera_centre(ext), eye, atol=1e-12)
    assert camera_centre([1, 2, 3]).tolist() == [1.0, 2.0, 3.0]


@pytest.mark.parametrize("bad, match", [
    ([1.0, 2.0], "shape"),
    (np.zeros((3, 4)), "shape"),
    ([0.0, np.nan, 1.0], "non-finite"),
    ("camera", "3 numbers"),
    (np.diag([2.0, 1.0, 1.0, 1.0]), "not a rotation"),
    (np.diag([-1.0, 1.0, 1.0, 1.0]), "not a rotation"),
    (np.vstack([np.eye(4)[:3], [[0.0, 0.0, 1.0, 1.0]]]), "last row"),
])
def test_a_bad_viewpoint_raises_a_config_error_naming_it(bad, match):
    vis, _ = sphere_view(500)
    with pytest.raises(ConfigError, match=match):
        complete_points(vis, CompletionConfig(**FAST), viewpoint=bad)


def test_a_viewpoint_inside_the_cloud_is_refused():
    vis, _ = sphere_view(500)
    with pytest.raises(InputError, match="inside the cloud"):
        complete_points(vis, CompletionConfig(**FAST), viewpoint=vis.mean(axis=0))


def test_viewpoint_as_vector_and_as_extrinsic_give_the_same_completion(half_view):
    res, vis, _, c = half_view
    again = o3d_cpun.complete(vis, CompletionConfig(**FAST),
                              viewpoint=extrinsic_at(c + CAMERA))
    assert again.points.tobytes() == res.points.tobytes()
    assert again.report["view"]["camera"] == res.report["view"]["camera"]


def test_the_centre_is_estimated_behind_the_visible_side(half_view):
    res, vis, _, c = half_view
    # the visible cap's mean lies 0.67 radii toward the camera; the estimate near 0
    assert np.linalg.norm(vis.mean(0) - c) > 0.6
    assert np.linalg.norm(np.asarray(res.report["centre"]) - c) < 0.1
    assert res.report["view"]["centre_method"] == "extent"


def test_the_unseen_side_is_detected_missing_and_completed_away_from_the_camera(half_view):
    res, vis, hidden, c = half_view
    # the hidden part is 2/3 of the sphere; nearly all of it is detected
    assert res.report["missing_share"] > 0.6
    assert res.report["view"]["unseen_share"] > 0.4       # whole cells beyond the rim
    new = res.completed_points - c
    assert new.shape[0] > 0.5 * hidden.shape[0]            # at about the observed density
    assert np.mean(new[:, 0] < 1.0 / 3.0) > 0.97          # beyond the silhouette
    assert np.mean(new[:, 0] < 0.0) > 0.6                  # most on the far side
    r = np.linalg.norm(new, axis=1)
    assert np.median(np.abs(r - 1.0)) < 0.1


def test_originals_come_back_bit_identical_and_in_order_with_a_viewpoint(half_view):
    res, vis, _, _ = half_view
    n = vis.shape[0]
    assert res.points[:n].tobytes() == vis.tobytes()
    assert res.source_index.tolist() == list(range(n))
    assert np.isfinite(res.points).all()


def test_without_a_viewpoint_the_report_has_no_view():
    vis, _ = sphere_view(800)
    res = complete_points(vis, CompletionConfig(**FAST))
    assert res.report["view"] is None


def test_normal_lines_find_the_centre_of_a_sphere_view_the_centroid_does_not():
    vis, _ = sphere_view(3000)
    c_n, _ = estimate_centre(vis, CAMERA, "normals")
    c_m, _ = estimate_centre(vis, CAMERA, "centroid")
    assert np.linalg.norm(c_n) < 0.05
    assert np.linalg.norm(c_m) > 0.6


def test_unseen_cells_face_away_from_the_camera():
    vis, hidden = sphere_view(6000)
    grid = make_grid(vis.shape[0])
    s = to_spherical(vis, centre=np.zeros(3))
    unseen = unseen_cells(grid, s.theta, s.phi, np.zeros(3), CAMERA)
    h = to_spherical(hidden, centre=np.zeros(3))
    i, j = grid.cell_of(h.theta, h.phi)
    # every cell of the far half is unseen; no cell holding a visible point is
    assert unseen[i[hidden[:, 0] < 0], j[hidden[:, 0] < 0]].all()
    iv, jv = grid.cell_of(s.theta, s.phi)
    assert not unseen[iv, jv].any()


def test_unobserved_cells_are_missing_even_where_the_density_rule_would_not_find_them():
    # a sparse but even scatter (a sixth of the density) over the cells facing -x: the
    # density rule compares them with their sparse neighbours and sees no hole there
    p, _ = shapes.sphere(6000, 2)
    grid = make_grid(3750)
    ct = 0.5 * (grid.cos_edges[:-1] + grid.cos_edges[1:])
    pc = 0.5 * (grid.phi_edges[:-1] + grid.phi_edges[1:])
    far = (np.sqrt(1 - ct ** 2)[:, None] * np.cos(pc)[None, :]) < -0.2
    s = to_spherical(p, centre=np.zeros(3))
    i, j = grid.cell_of(s.theta, s.phi)
    keep = ~far[i, j] | (np.arange(p.shape[0]) % 6 == 0)
    plain = detect_missing(s.theta[keep], s.phi[keep], grid, 0.3)
    told = detect_missing(s.theta[keep], s.phi[keep], grid, 0.3, unobserved=far)
    assert told.missing[far].mean() > 0.9
    assert plain.missing[far].mean() < 0.5
    assert not told.missing[~far].any() or told.missing[~far].mean() < 0.05


def test_the_command_line_viewpoint_reaches_the_report(tmp_path):
    import json

    from o3d_cpun.cli.commands import main
    from o3d_cpun.io import write_cloud
    c = np.array([0.5, -0.25, 2.0])
    vis, _ = sphere_view(1500, centre=c)
    src = write_cloud(tmp_path / "view.ply", vis)
    out, rep = tmp_path / "done.ply", tmp_path / "r.json"
    eye = (c + CAMERA).tolist()
    assert main(["complete", str(src), "-o", str(out), "--report", str(rep), "-q",
                 "--viewpoint", *map(str, eye), "--epochs", "30", "--restarts", "1",
                 "--max-fit-points", "300", "--sh-max-degree", "8"]) == 0
    view = json.loads(rep.read_text())["view"]
    assert np.allclose(view["camera"], eye)
    assert main(["complete", str(src), "-o", str(tmp_path / "bad.ply"), "-q",
                 "--viewpoint", "nan", "0", "0"]) == 2


def test_a_view_completed_with_low_confidence_says_so_as_a_warning(half_view):
    res = half_view[0]
    view = res.report["view"]
    said = [w for w in res.report["warnings"] if "completed with low confidence" in w]
    assert bool(said) == view["low_confidence"]
    if said:
        assert view["low_confidence_reason"] in said[0]


def test_one_cameras_view_keeps_the_radial_surface_on_its_unseen_side():
    # the hole-surface selection lost on the development views: a view does not run it
    vis, _ = sphere_view(3000, seed=4)
    with pytest.warns(o3d_cpun.CompletionWarning):
        res = complete_points(vis, CompletionConfig(**FAST), viewpoint=CAMERA)
    assert res.n_completed > 0 and res.report["holes"]
    assert all(h["surface"] == "radial" and set(h["band_error"]) <= {"radial"}
               for h in res.report["holes"])
