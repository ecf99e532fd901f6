"""complete_points, end to end: what every completion promises (core/complete.py)."""

import json

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, CompletionError, CompletionWarning, complete_points
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.core.evaluation.metrics import detection_metrics

from .conftest import QUICK, capped


@pytest.fixture(scope="module")
def sphere_result():
    """A 2,000-point unit sphere with a 35-degree cap cut, completed with normals; the
    progress calls are recorded."""
    obs, removed, nrm = capped("sphere", 2000, seed=3)
    calls = []

    class Progress:                     # told each stage, and each evaluation of the fit
        def stage(self, name):
            calls.append(name)

        def __call__(self, *a):
            calls.append(a)

    res = complete_points(obs, CompletionConfig(**QUICK), normals=nrm, progress=Progress())
    return res, obs, removed, calls


def test_originals_come_back_bit_identical_and_in_order(sphere_result):
    res, obs, _, _ = sphere_result
    n = obs.shape[0]
    assert res.points[:n].tobytes() == obs.tobytes()
    assert res.source_index.tolist() == list(range(n))


def test_mask_confidence_and_counts_agree(sphere_result):
    res, obs, _, _ = sphere_result
    m = res.points.shape[0] - obs.shape[0]
    assert m > 0 and res.completed_mask.sum() == m == res.report["points_added"]
    assert res.report["points_out"] == res.points.shape[0]
    assert np.all(res.confidence[~res.completed_mask] == 1.0)
    c = res.confidence[res.completed_mask]
    # a completed point is never as sure as an observed one (the estimate's floor)
    assert np.all((c >= 0) & (c < 1))
    assert np.isfinite(res.points).all() and np.isfinite(res.normals).all()
    assert res.normals.shape == res.points.shape
    assert res.report["nothing_completed"] is None and res.report["warnings"] == []
    assert res.report["region"] is None


def test_the_cap_is_detected_and_filled_on_the_surface(sphere_result):
    res, obs, removed, _ = sphere_result
    d = detection_metrics(res, obs, removed)
    assert d["found"] > 0.7 and d["false_flag"] < 0.05, d
    r = np.linalg.norm(res.completed_points, axis=1)
    assert np.abs(r - 1).mean() < 0.03          # the unit sphere, after 40 epochs


def test_completed_points_lie_in_the_detected_cells(sphere_result):
    res, _, _, _ = sphere_result
    s = res.frame.angles(res.completed_points)
    i, j = res.detection.grid.cell_of(s.theta, s.phi)
    assert res.detection.missing[i, j].mean() > 0.98      # a float round trip may cross an edge


def test_completed_density_matches_the_observed_density(sphere_result):
    res, _, removed, _ = sphere_result
    # the sphere is sampled uniformly by area: the hole gets about as many points as
    # were removed, minus the part of its rim cells that stays observed
    ratio = res.n_completed / removed.shape[0]
    assert 0.5 < ratio < 1.4, ratio


def test_completed_normals_point_outwards(sphere_result):
    res, _, _, _ = sphere_result
    p = res.completed_points
    nrm = res.normals[res.completed_mask]
    cos = np.einsum("ij,ij->i", nrm, p / np.linalg.norm(p, axis=1, keepdims=True))
    assert np.all(cos > 0) and np.median(cos) > 0.95
    np.testing.assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, atol=1e-9)


def test_progress_hears_each_stage_in_order(sphere_result):
    from o3d_cpun.core.progress import STAGES
    _, _, _, calls = sphere_result
    assert [c for c in calls if isinstance(c, str)] == list(STAGES)
    first_fit = calls.index("fit")
    assert all(isinstance(c, tuple) == (first_fit < k < calls.index("generate"))
               for k, c in enumerate(calls))


def test_progress_is_called_with_epochs_up_to_the_budget(sphere_result):
    _, _, _, calls = sphere_result
    calls = [c for c in calls if isinstance(c, tuple)]
    assert calls and all(len(c) == 3 for c in calls)
    epochs = [c[0] for c in calls]
    assert epochs == sorted(epochs) and max(epochs) <= QUICK["epochs"]
    assert all(c[1] == QUICK["epochs"] and np.isfinite(c[2]) for c in calls)


def test_report_is_json_serialisable_and_names_the_stages(sphere_result):
    res, obs, _, _ = sphere_result
    rep = json.loads(json.dumps(dict(res.report)))
    for k in ("prepare", "pose", "detect", "fit", "generate", "rims", "confidence", "merge", "total"):
        assert k in rep["seconds"]
    assert rep["regions"][0]["cells"] >= 1 and rep["seed"] == 0
    assert rep["versions"]["torch"] and rep["config"]["epochs"] == QUICK["epochs"]
    assert rep["max_extrapolation_deg"] > 0
    assert rep["points_in"] == rep["points_valid"] == rep["points_observed"] == obs.shape[0]
    assert rep["fit"]["network"] == "cpun" and rep["fit"]["epochs_run"] <= QUICK["epochs"]
    assert CompletionConfig(**rep["config"]) == CompletionConfig(**QUICK)


def test_nothing_missing_returns_the_input_unchanged_and_says_why():
    p, _ = shapes.sphere(3000, seed=7)
    res = complete_points(p, CompletionConfig(**QUICK))
    assert res.n_completed == 0 and res.points.tobytes() == p.tobytes()
    assert res.model is None and res.missing_regions == [] and not res.report["fit"]
    assert "no missing region" in res.report["nothing_completed"]
    assert res.confidence.tolist() == [1.0] * p.shape[0]


def test_float32_input_keeps_its_dtype_and_bits():
    obs, _, _ = capped("sphere", 1500, seed=8, direction=(0, 1, 0), angle_deg=30)
    obs = obs.astype(np.float32)
    res = complete_points(obs, CompletionConfig(**{**QUICK, "epochs": 20}))
    assert res.points.dtype == np.float32
    assert res.points[:obs.shape[0]].tobytes() == obs.tobytes()
    assert res.n_completed > 0


def test_normals_of_another_shape_are_a_typed_error():
    obs, _, nrm = capped("sphere", 1000, seed=1)
    with pytest.raises(CompletionError, match="normals have shape"):
        complete_points(obs, CompletionConfig(**QUICK), normals=nrm[:-1])


@pytest.mark.slow
def test_same_seed_same_completion_in_this_and_another_process():
    """The same seed gives byte-identical points and confidences twice in this process and
    in a fresh interpreter (nothing depends on process state such as torch's first-use
    caches or hash seeds)."""
    import hashlib
    import os
    import subprocess
    import sys

    from .conftest import ROOT
    kw = dict(QUICK, epochs=20, restarts=1)
    code = (
        "import hashlib, numpy as np, torch\n"
        "torch.set_num_threads(1)\n"
        "from o3d_cpun import CompletionConfig, complete_points\n"
        "from o3d_cpun.core.evaluation import shapes\n"
        "p, _ = shapes.sphere(1500, seed=9)\n"
        "obs = p[~shapes.cut_cap(p, [1, 0, 0], np.radians(30))]\n"
        f"res = complete_points(obs, CompletionConfig(**{kw!r}))\n"
        "print(hashlib.sha256(res.points.tobytes() + res.confidence.tobytes()).hexdigest())\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "PYTHONHASHSEED": "random"}
    other = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                           text=True, timeout=300, check=True).stdout.split()[-1]
    p, _ = shapes.sphere(1500, seed=9)
    obs = p[~shapes.cut_cap(p, [1, 0, 0], np.radians(30))]
    a, b = (complete_points(obs, CompletionConfig(**kw)) for _ in range(2))
    assert a.n_completed > 0
    assert a.points.tobytes() == b.points.tobytes()
    here = hashlib.sha256(a.points.tobytes() + a.confidence.tobytes()).hexdigest()
    assert len(other) == 64 and other == here


@pytest.fixture(scope="module")
def hemisphere():
    """Half a 2,000-point sphere completed about its mean: the missing share it sees."""
    p, _ = shapes.sphere(2000, seed=12)
    half = p[p[:, 0] < 0.1]
    cfg = CompletionConfig(**QUICK)
    return half, cfg, complete_points(half, cfg)


def test_recentring_moves_the_centre_toward_the_true_one(hemisphere):
    half, cfg, plain = hemisphere
    assert plain.report["recenter_rounds_run"] == 0
    share = plain.report["missing_share"]
    rec = complete_points(half, cfg.replace(recenter_rounds=1,
                                            recenter_min_missing=100 * share - 5))
    assert rec.report["recenter_rounds_run"] == 1 and not rec.report["recenter_skipped"]
    assert len(rec.report["centre_shifts"]) == rec.report["recenter_rounds_run"]
    # the mean of a hemisphere sits at x ~ -0.45; the true centre is the origin
    assert abs(rec.report["centre"][0]) < abs(plain.report["centre"][0])
    assert rec.report["mean"] == plain.report["mean"]
    assert rec.points[:half.shape[0]].tobytes() == half.tobytes()


def test_recentring_runs_only_when_enough_is_missing(hemisphere):
    half, cfg, plain = hemisphere
    share = plain.report["missing_share"]
    # half the sphere is missing; seen from the mean, pulled toward the observed side,
    # the hole spans fewer directions (about a quarter)
    assert 0.15 < share < 0.6
    above = complete_points(half, cfg.replace(recenter_rounds=2,
                                              recenter_min_missing=100 * share + 5))
    assert above.report["recenter_rounds_run"] == 0 and above.report["recenter_skipped"]
    assert above.report["centre"] == above.report["mean"]
    # a skipped re-centring changes nothing
    assert above.points.tobytes() == plain.points.tobytes()


def test_two_runaway_restarts_do_not_carry_the_completion(monkeypatch):
    """Two of four restarts far out everywhere: the median of four would follow them
    half-way; plausible_radius leaves them out, and the confidence is the one the hole's
    rim band measures (the outvoted restarts do not lower it)."""
    from o3d_cpun.core.models.regressor import RadialRegressor

    real = RadialRegressor.predict_restarts

    def two_run_away(self, theta, phi):
        out = real(self, theta, phi)
        if out.shape[0] == 4:
            out[2:] *= 10.0
        return out

    monkeypatch.setattr(RadialRegressor, "predict_restarts", two_run_away)
    obs, _, _ = capped("ellipsoid", 2000, seed=0, direction=(0.7, -0.5, 0.5))
    cfg = CompletionConfig(**{**QUICK, "epochs": 20, "restarts": 4})
    on = complete_points(obs, cfg)
    off = complete_points(obs, cfg.replace(plausible_radius=0.0))
    r_obs = np.linalg.norm(obs - on.report["centre"], axis=1).max()

    def radii(res):
        return np.linalg.norm(res.completed_points - res.report["centre"], axis=1)

    assert on.n_completed > 20
    assert on.report["fit"]["implausible_predictions"] == on.n_completed
    assert off.report["fit"]["implausible_predictions"] == 0
    assert radii(on).max() <= cfg.plausible_radius * r_obs
    assert np.median(radii(off)) > 2.0 * np.median(radii(on))
    # the band is measured on a copy without the runaways: the same estimate as a fit
    # that never had them
    assert np.isfinite(on.estimated_error).all()
    assert np.median(on.confidence[on.completed_mask]) > 0.5


@pytest.fixture(scope="module")
def two_holes():
    """A sphere with caps cut around +x and -x (5,000 points: grid cells small enough that
    the +z pole lies more than two cells from either)."""
    p, _ = shapes.sphere(5000, seed=14)
    cut = (shapes.cut_cap(p, [1, 0, 0], np.radians(30))
           | shapes.cut_cap(p, [-1, 0, 0], np.radians(30)))
    return p[~cut]


def test_a_region_completes_only_the_holes_it_touches(two_holes):
    obs = two_holes
    rim = np.flatnonzero(obs[:, 0] > np.cos(np.radians(35)))       # the +x hole's rim
    res = complete_points(obs, CompletionConfig(**{**QUICK, "epochs": 20}), region=rim)
    assert res.n_completed > 20 and np.all(res.completed_points[:, 0] > 0.5)
    info = res.report["region"]
    assert info["kind"] == "indices" and info["selected_points"] == rim.size
    assert info["regions_found"] == 2 and len(info["regions_kept"]) == 1
    assert len(res.missing_regions) == 1
    assert res.points[:obs.shape[0]].tobytes() == obs.tobytes()


def test_a_region_away_from_every_hole_completes_nothing_and_says_why(two_holes):
    obs = two_holes
    box = ([-0.3, -0.3, 0.8], [0.3, 0.3, 1.1])                     # the +z pole
    res = complete_points(obs, CompletionConfig(**QUICK), region=box)
    assert res.n_completed == 0 and res.points.tobytes() == obs.tobytes()
    assert "no missing region touches the given region (2 found elsewhere" in \
        res.report["nothing_completed"]


def test_the_unseen_side_of_an_open_surface_is_left_open_and_said():
    """A range map (a quarter of a sphere's surface, seen from outside) is no object with a
    hole: the region behind it would take three times the observed points. It is left
    open with a warning that names viewpoint=; nothing is invented."""
    d = np.random.default_rng(3).normal(size=(20000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    sheet = d[d[:, 2] > 0.5][:2500]            # a 60-degree cap: 25 % of the sphere
    with pytest.warns(CompletionWarning, match="unseen side of an open surface"):
        res = complete_points(sheet, CompletionConfig(**QUICK))
    assert res.n_completed < 0.05 * len(sheet)
    assert res.report["regions_left_open"]
    assert res.points[:len(sheet)].tobytes() == sheet.tobytes()
