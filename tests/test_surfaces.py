"""Each hole's surface, chosen by how well it predicts the hole's rim band
(core/surfaces.py, core/models/patches.py)."""

import numpy as np
import pytest

import o3d_cpun
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.models.patches import fit_planes, fit_quadric
from o3d_cpun.core.surfaces import band_width

from .conftest import QUICK


def _corner_cut(p: np.ndarray, lo_frac=(0.0, 0.0, 0.65), hi_frac=(0.45, 0.5, 1.0)):
    lo, hi = p.min(0), p.max(0)
    return shapes.cut_box(p, lo + np.array(lo_frac) * (hi - lo),
                          lo + np.array(hi_frac) * (hi - lo))


def test_the_planes_around_a_box_corner_rebuild_its_missing_faces_and_edges():
    p, _ = shapes.cuboid(20000, seed=3, size=(1.0, 0.7, 0.5))
    cut = _corner_cut(p)
    rng = np.random.default_rng(0)
    kept = p[~cut]
    # the points within 0.15 of the removed corner: parts of three faces
    lo, hi = p[cut].min(0) - 0.15, p[cut].max(0) + 0.15
    around = kept[np.all((kept >= lo) & (kept <= hi), axis=1)]
    planes = fit_planes(around, 1e-3, rng)
    assert planes is not None and planes.normals.shape[0] == 3
    # the rays to the removed points meet the planes on the removed surface itself,
    # the edges where two faces meet included
    gone = p[cut]
    r_true = np.linalg.norm(gone, axis=1)
    r, nrm = planes.radius(gone / r_true[:, None])
    np.testing.assert_allclose(r, r_true, atol=1e-9)
    assert np.all(np.abs(np.abs(nrm).max(axis=1) - 1) < 1e-9)        # face normals


def test_a_quadric_patch_meets_the_rays_on_the_surface_it_was_fitted_to():
    rng = np.random.default_rng(1)
    xy = rng.uniform(-0.3, 0.3, size=(500, 2))
    z = 1.0 - 0.4 * xy[:, 0] ** 2 - 0.2 * xy[:, 1] ** 2 + 0.1 * xy[:, 0] * xy[:, 1]
    p = np.c_[xy, z]
    patch = fit_quadric(p)
    q = np.c_[rng.uniform(-0.45, 0.45, size=(50, 2)), np.zeros(50)]
    q[:, 2] = 1.0 - 0.4 * q[:, 0] ** 2 - 0.2 * q[:, 1] ** 2 + 0.1 * q[:, 0] * q[:, 1]
    r_true = np.linalg.norm(q, axis=1)
    r, nrm = patch.radius(q / r_true[:, None], r_ref=r_true * 1.1)
    # the patch's frame is the points' principal axes, tilted slightly from z by the
    # sample: a quadric there matches the surface to second order (measured 1e-4 at
    # 1.5 times the fitted extent)
    np.testing.assert_allclose(r, r_true, atol=5e-4)
    g = np.c_[0.8 * q[:, 0] - 0.1 * q[:, 1], 0.4 * q[:, 1] - 0.1 * q[:, 0], np.ones(50)]
    np.testing.assert_allclose(nrm, g / np.linalg.norm(g, axis=1, keepdims=True), atol=5e-3)


def test_no_plane_is_found_on_a_sphere_and_the_band_widens_with_the_hole():
    p, _ = shapes.sphere(3000, seed=0)
    around = p[p[:, 2] > 0.6]
    assert fit_planes(around, 1e-3, np.random.default_rng(0)) is None
    assert band_width(4) == 1 and band_width(60) == 2 and band_width(2000) == 3


@pytest.fixture(scope="module")
def box_and_ellipsoid():
    box, _ = shapes.cuboid(12000, seed=0, size=(1.0, 0.6, 0.4))
    ell, _ = shapes.ellipsoid(12000, seed=0)
    out = {}
    for name, p in (("box", box), ("ellipsoid", ell)):
        cut = _corner_cut(p)
        obs = p[~cut]
        out[name] = (obs, p[cut], o3d_cpun.complete(obs, **QUICK))
    return out


def test_the_selection_takes_the_planes_for_a_box_and_the_radial_surface_for_an_ellipsoid(
        box_and_ellipsoid):
    box = box_and_ellipsoid["box"][2].report["holes"]
    ell = box_and_ellipsoid["ellipsoid"][2].report["holes"]
    assert [h["surface"] for h in box] == ["plane"], box
    assert [h["surface"] for h in ell] == ["radial"], ell
    for h in box + ell:
        assert set(h["band_error"]) == {"radial", "plane", "quadric"}
        assert h["band_points"] > 0 and h["ring_points"] > 0


def test_the_planes_fill_the_box_corner_closer_than_the_radial_surface(box_and_ellipsoid):
    obs, gone, res = box_and_ellipsoid["box"]
    assert res.points[:obs.shape[0]].tobytes() == obs.tobytes()      # originals untouched
    radial = o3d_cpun.complete(obs, **QUICK, hole_surfaces="radial")
    assert {h["surface"] for h in radial.report["holes"]} == {"radial"}

    def on_box(q):   # distance to the box surface, for points near it
        h = np.array([0.5, 0.3, 0.2])
        d = np.abs(q) - h
        outside = np.linalg.norm(np.maximum(d, 0), axis=1)
        return np.where(np.all(d <= 0, axis=1), -d.max(axis=1), outside)

    assert np.median(on_box(res.completed_points)) < 1e-3
    assert np.median(on_box(res.completed_points)) < 0.2 * np.median(
        on_box(radial.completed_points))


def test_the_paper_preset_keeps_the_radial_surface_only():
    from o3d_cpun.presets import apply_preset
    assert apply_preset("paper").hole_surfaces == "radial"
    assert o3d_cpun.CompletionConfig().hole_surfaces == "select"


def test_the_choice_reaches_the_review_page_and_the_command_lines_summary(box_and_ellipsoid):
    from o3d_cpun.batch.jobs import hole_surfaces
    from o3d_cpun.review.page import _report_rows
    rep = box_and_ellipsoid["box"][2].report
    assert hole_surfaces(rep) == "plane 1"
    assert hole_surfaces({"holes": []}) == ""
    rows = dict(_report_rows(rep))
    assert "filled by the plane surface" in rows["Missing regions"]
    left = {**dict(rep), "holes": [{**rep["holes"][0], "surface": "open"}]}
    assert "left open" in dict(_report_rows(left))["Missing regions"]


def test_a_hole_whose_surface_runs_away_is_left_open_and_said(monkeypatch):
    # a surface asking for far more points than the rim's density gives over the hole
    # (as a shape no radial function fits does): no points there, a warning, the report
    import o3d_cpun.core.generate as gen
    monkeypatch.setattr(gen, "SHARE_LIMIT", 0.01)
    p, _ = shapes.sphere(4000, seed=1)
    obs = p[~shapes.cut_cap(p, [0.3, 1.0, 0.2], np.radians(30))]
    with pytest.warns(o3d_cpun.CompletionWarning, match="left open"):
        res = o3d_cpun.complete(obs, **{**QUICK, "strict": False})
    assert res.n_completed == 0 and res.report["regions_left_open"] == [1]
    assert [h["surface"] for h in res.report["holes"]] == ["open"]
    assert res.points.tobytes() == obs.tobytes()


def test_a_validation_fit_that_fails_leaves_every_hole_radial(monkeypatch):
    from o3d_cpun.core import surfaces
    from o3d_cpun.errors import TooFewPointsError

    class Failing:
        def __init__(self, cfg):
            pass

        def fit(self, *a, **k):
            raise TooFewPointsError("too few points beyond the bands")

    monkeypatch.setattr(surfaces, "RadialRegressor", Failing)
    box, _ = shapes.cuboid(6000, seed=0, size=(1.0, 0.6, 0.4))
    obs = box[~_corner_cut(box)]
    res = o3d_cpun.complete(obs, **QUICK)
    assert res.n_completed > 0
    assert [h["surface"] for h in res.report["holes"]] == ["radial"]
    assert all(h["band_error"] == {} for h in res.report["holes"])


def test_the_median_estimated_error_reaches_the_summary_in_percent_of_the_diagonal():
    from o3d_cpun.batch.jobs import median_error
    assert median_error({"fit": {"error_estimate": {"median": 0.0123}}}) == 1.23
    # separate pieces: the largest of theirs; nothing completed: none
    pieces = {"fit": {"pieces": [{"error_estimate": {"median": 0.002}}, {}, None,
                                 {"error_estimate": {"median": 0.01}}]}}
    assert median_error(pieces) == 1.0
    assert median_error({"fit": {}}) is None and median_error({}) is None
