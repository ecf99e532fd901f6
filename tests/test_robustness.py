"""The robustness cases: every bad input gets a clear, typed answer; nothing is lost."""

import functools
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import o3d_cpun
from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.core.models import regressor as regressor_mod
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.errors import (DegenerateCloudError, InvalidPointsError, NotStarShapedError,
                             SeparatePiecesError, TooFewPointsError, TrainingDivergedError)

from .conftest import QUICK

CFG = CompletionConfig(**QUICK)


def _holed(n=2000, seed=0, angle=35):
    p, nrm = shapes.sphere(n, seed=seed)
    cut = shapes.cut_cap(p, [0.2, 0.9, -0.3], np.radians(angle))
    return p[~cut], nrm[~cut]


def test_empty_cloud_and_too_few_points_name_the_count():
    with pytest.raises(TooFewPointsError, match=r"empty \(0 points"):
        complete_points(np.zeros((0, 3)), CFG)
    p, _ = shapes.sphere(30, seed=0)
    with pytest.raises(TooFewPointsError, match="30 valid point.*min_points=50"):
        complete_points(p, CFG)


def _with_invalid():
    """A holed sphere and a copy with NaN in rows 5 and 17 and an inf in row 40."""
    p, _ = _holed()
    bad = p.copy()
    bad[[5, 17]] = np.nan
    bad[40, 1] = np.inf
    return p, bad


def test_nan_and_inf_raise_with_the_count_by_default():
    _, bad = _with_invalid()
    with pytest.raises(InvalidPointsError, match="3 of .* NaN or infinite .*row 5"):
        complete_points(bad, CFG)


def test_nan_and_inf_dropped_on_request_keep_order_and_mapping():
    p, bad = _with_invalid()
    res = complete_points(bad, CFG.replace(on_invalid="drop", epochs=20, restarts=1))
    keep = np.setdiff1d(np.arange(p.shape[0]), [5, 17, 40])
    n = keep.size
    assert res.points[:n].tobytes() == p[keep].tobytes()
    assert np.array_equal(res.source_index, keep)
    assert res.report["points_dropped_invalid"] == 3 and res.report["dropped_rows"] == [5, 17, 40]
    assert np.isfinite(res.points).all()


@pytest.mark.parametrize("make, what", [
    (lambda: np.ones((200, 3)) * 3.0, "identical"),
    (lambda: np.outer(np.linspace(-1, 1, 200), [1.0, 2.0, 3.0]), "collinear"),
    (lambda: np.c_[np.random.default_rng(0).random((200, 2)), np.full(200, 0.5)], "coplanar"),
])
def test_degenerate_clouds_say_so(make, what):
    with pytest.raises(DegenerateCloudError, match=what):
        complete_points(make(), CFG)


def test_points_at_the_centre_are_excluded_and_counted():
    p, _ = shapes.sphere(1000, seed=1)
    p = np.round(p * 4096) / 4096               # dyadic coordinates: sums are exact
    p = np.vstack([p, -p])                      # antipodal pairs: the mean is exactly 0
    cut = (shapes.cut_cap(p, [1, 0, 0], np.radians(30))
           | shapes.cut_cap(p, [-1, 0, 0], np.radians(30)))
    q = np.vstack([p[~cut], np.zeros((3, 3))])  # three points exactly at the centre
    assert np.all(q.mean(axis=0) == 0)
    res = complete_points(q, CFG.replace(epochs=20, restarts=1))
    n = q.shape[0]
    assert res.report["points_at_centre"] == 3
    assert res.report["at_centre_rows"] == [n - 3, n - 2, n - 1]
    assert res.report["points_observed"] == n - 3
    assert res.points[:n].tobytes() == q.tobytes() and np.isfinite(res.points).all()


def _two_shells():
    """A sphere inside a sphere, joined by a tube along +z: one piece, and every direction
    from the centre sees two surfaces."""
    a, _ = shapes.sphere(2000, seed=2)
    b, _ = shapes.sphere(600, seed=3, radius=0.5)
    rng = np.random.default_rng(4)
    ang, z = rng.uniform(-np.pi, np.pi, 300), rng.uniform(0.48, 1.0, 300)
    tube = np.c_[0.1 * np.cos(ang), 0.1 * np.sin(ang), z]
    return np.vstack([a, b, tube])


def test_not_star_shaped_is_measured_and_warned():
    with pytest.warns(o3d_cpun.NotStarShapedWarning, match="not star-shaped"):
        res = complete_points(_two_shells(), CFG.replace(epochs=10, restarts=1))
    assert res.report["non_star_share"] > 0.5
    assert any("not star-shaped" in w for w in res.report["warnings"])


def test_not_star_shaped_raises_on_request():
    with pytest.raises(NotStarShapedError, match="star_tolerance=10.0"):
        complete_points(_two_shells(), CFG.replace(on_not_star="raise"))


def test_separate_pieces_are_refused_on_request_with_their_count():
    a, _ = shapes.sphere(1000, seed=5)
    b, _ = shapes.sphere(1000, seed=6)
    with pytest.raises(SeparatePiecesError, match="2 separate pieces.*cluster_dbscan"):
        complete_points(np.vstack([a, b + [5.0, 0.0, 0.0]]), CFG.replace(on_not_star="raise"))


@pytest.fixture(scope="module")
def holed_result():
    p, _ = _holed()
    return p, complete_points(p, CFG)


def test_a_star_shaped_cloud_reports_a_small_share_and_no_warning(holed_result):
    _, res = holed_result
    assert res.report["non_star_share"] < 0.02 and res.report["warnings"] == []


def test_divergence_is_retried_with_a_new_seed_and_a_smaller_lr(monkeypatch):
    real = regressor_mod.train_varpro
    calls = []

    def flaky(*args, **kw):
        res = real(*args, **kw)
        calls.append(kw["lr0"])
        if len(calls) == 1:                      # the first attempt "diverges"
            res.best_val[:] = np.inf
            res.diverged[:] = True
        return res

    monkeypatch.setattr(regressor_mod, "train_varpro", flaky)
    p, _ = _holed()
    res = complete_points(p, CFG.replace(epochs=10, hole_surfaces="radial"))
    assert res.report["fit"]["retries"] == 1
    # the model, retried at half the rate; then the copy without the rim bands that the
    # confidence is measured on, at the configured rate
    assert calls == [0.01, 0.005, 0.01]
    assert np.isfinite(res.points).all()


def test_divergence_on_every_attempt_is_a_typed_error(monkeypatch):
    real = regressor_mod.train_varpro

    def always(*args, **kw):
        res = real(*args, **kw)
        res.best_val[:] = np.inf
        return res

    monkeypatch.setattr(regressor_mod, "train_varpro", always)
    p, _ = _holed()
    attempts = regressor_mod.MAX_RETRIES + 1
    with pytest.raises(TrainingDivergedError,
                       match=f"diverged .* on all {attempts} attempt.*lr=0.00125"):
        complete_points(p, CFG.replace(epochs=5))


def test_a_huge_learning_rate_never_yields_nan():
    p, _ = _holed()
    # pose="none": in this frame some restarts survive lr=10 (the path under test); in
    # others all four attempts diverge and TrainingDivergedError is the answer
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = complete_points(p, CFG.replace(lr=10.0, epochs=30, pose="none"))
    assert np.isfinite(res.points).all() and np.isfinite(res.confidence).all()
    # what survives lr=10 runs away: its points beyond the plausible radius are not added
    far = res.report["fit"]["beyond_plausible_radius"]
    assert res.n_completed > 0 or (far > 0 and "plausible radius" in
                                   res.report["nothing_completed"])


def test_half_the_object_missing_completes_and_reports_the_extrapolation():
    p, _ = shapes.sphere(2000, seed=4)
    half = p[p[:, 0] < 0.05]
    res = complete_points(half, CFG)
    # the mean of a hemisphere lies inside the observed side, so the missing half is seen
    # under a smaller solid angle and gets fewer points than it had; the defaults do not
    # re-centre (recenter_rounds=0: measured worse on real scans seen from one side)
    assert res.report["recenter_rounds_run"] == 0
    assert res.n_completed > 0.3 * half.shape[0]
    assert res.report["max_extrapolation_deg"] > 30


@functools.lru_cache(maxsize=1)
def _unmoved():
    """The reference completion the moved copies are compared with (computed once)."""
    p, _ = _holed(1500, seed=5)
    return p, complete_points(p, _MOVED_CFG)


_MOVED_CFG = CFG.replace(epochs=10, restarts=1)


@pytest.mark.slow
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                             HealthCheck.filter_too_much])
@given(scale=st.sampled_from([1e-6, 1e-3, 1.0, 1e3, 1e6]),
       offset=st.sampled_from([0.0, -3.0, 1e6]),
       dtype=st.sampled_from([np.float64, np.float32]))
def test_offset_and_scale_do_not_change_the_completion(scale, offset, dtype):
    # a cloud of size `scale` at distance `offset` is representable only while the
    # coordinates' resolution (offset * eps) is far below its size
    assume(abs(offset) / scale <= (1e6 if dtype is np.float64 else 1.0))
    p, ref = _unmoved()
    moved = (p * scale + offset).astype(dtype)
    res = complete_points(moved, _MOVED_CFG)
    assert res.points.dtype == dtype
    assert res.points[:p.shape[0]].tobytes() == moved.tobytes()
    assert res.n_completed == ref.n_completed > 0
    back = (res.completed_points.astype(np.float64) - offset) / scale
    tol = 1e-3 if dtype is np.float64 else 5e-3
    assert np.abs(back - ref.completed_points).max() < tol


def test_clouds_far_from_unit_size_complete():
    p, _ = _holed(1500, seed=5)
    for scale in (1e-200, 1e200):
        res = complete_points(p * scale, _MOVED_CFG)
        assert res.n_completed > 0 and np.isfinite(res.points).all()
        assert res.points[:p.shape[0]].tobytes() == (p * scale).tobytes()
        assert res.report["scale"] == pytest.approx(np.sqrt(np.mean(np.sum(
            (p - p.mean(0)) ** 2, 1))) * scale, rel=1e-9)


@pytest.mark.slow
def test_large_input_fits_a_subsample():
    """Memory stays bounded: the fit uses max_fit_points of 20,000 points (the pose and the
    spline support their own bounded subsamples; benchmarks/scale.py measures the peak
    memory at 1M points)."""
    p, _ = shapes.ellipsoid(20_000, seed=6)
    cut = shapes.cut_cap(p, [1, 0, 0.3], np.radians(30))
    cfg = CFG.replace(epochs=30, restarts=1, spline_points=500)
    res = complete_points(p[~cut], cfg)
    assert res.report["fit"]["fit_points"] == cfg.max_fit_points
    assert res.model.n_fit_ == cfg.max_fit_points
    assert 0.5 * cut.sum() < res.n_completed < 2 * cut.sum()
    assert np.isfinite(res.points).all()


def test_atomic_write_text_replaces_whole_or_not_at_all(tmp_path, monkeypatch):
    from o3d_cpun import atomic

    path = tmp_path / "sub" / "out.json"
    atomic.write_text(path, "first\n")                   # makes the folder
    assert path.read_text() == "first\n"
    assert path.stat().st_mode & 0o777 == 0o666 & ~atomic._umask()

    def no_rename(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", no_rename)
    with pytest.raises(OSError, match="disk full"):
        atomic.write_text(path, "second, cut short")
    assert path.read_text() == "first\n"                 # the old file, untouched
    assert [p.name for p in path.parent.iterdir()] == ["out.json"]   # no temporary left


# --- one stray point never becomes a shell ------------------------------------------------

@pytest.mark.parametrize("far", [1e5, 1e3])
def test_a_stray_point_is_kept_but_changes_nothing_that_is_completed(far):
    from o3d_cpun.errors import CompletionWarning
    p, _ = shapes.sphere(3000, seed=0)
    obs = p[~shapes.cut_cap(p, [0, 0, 1], 0.6)]
    clean = complete_points(obs, CFG)
    q = np.vstack([obs[:1000], [[far, 0.0, 0.0]], obs[1000:]])
    with pytest.warns(CompletionWarning, match=r"1 point\(s\) far from the rest of the "
                                               r"cloud \(rows 1000\)"):
        res = complete_points(q, CFG)
    assert res.points[:q.shape[0]].tobytes() == q.tobytes()          # kept, in place
    assert not res.completed_mask[:q.shape[0]].any() and res.confidence[1000] == 1.0
    np.testing.assert_array_equal(res.completed_points, clean.completed_points)
    assert res.report["stray_points"] == 1 and res.report["stray_rows"] == [1000]
    assert res.report["points_in"] == res.report["points_valid"] == q.shape[0]
    assert res.report["points_out"] == q.shape[0] + clean.n_completed
    assert np.linalg.norm(res.completed_points, axis=1).max() < 1.1


def test_a_clean_cloud_has_no_stray_point():
    from o3d_cpun.core.geometry.strays import stray_points
    for make in (shapes.sphere, shapes.ellipsoid, shapes.cylinder, shapes.cone,
                 shapes.cuboid):
        p, _ = make(4000, seed=3)
        assert not stray_points(p).any(), make.__name__
        assert not stray_points(p[~shapes.cut_cap(p, [1, 0, 0], 0.7)]).any(), make.__name__


def test_a_small_group_far_from_the_cloud_is_stray_as_a_whole():
    from o3d_cpun.core.geometry.strays import STRAY_NEIGHBOURS, stray_points
    p, _ = shapes.sphere(3000, seed=1)
    group = np.random.default_rng(0).normal([50.0, 0, 0], 0.01, (STRAY_NEIGHBOURS, 3))
    flags = stray_points(np.vstack([p, group]))
    assert flags[p.shape[0]:].all() and not flags[:p.shape[0]].any()


def test_no_point_is_generated_beyond_the_plausible_radius():
    p, _ = shapes.sphere(3000, seed=2)
    obs = p[~shapes.cut_cap(p, [1, 0, 0], 0.7)]
    cfg = CFG.replace(local_centres=False, pose="none")
    res = complete_points(obs, cfg.replace(plausible_radius=1.0))
    r_obs = np.linalg.norm(obs - res.frame.centre, axis=1).max()
    r_new = np.linalg.norm(res.completed_points - res.frame.centre, axis=1)
    assert res.report["fit"]["beyond_plausible_radius"] > 0
    assert r_new.size and r_new.max() <= r_obs * (1 + 1e-9)
    assert complete_points(obs, cfg).report["fit"]["beyond_plausible_radius"] == 0


# --- every failure is the library's own, typed ---------------------------------------------

def test_a_tiny_cloud_at_min_points_4_completes_or_says_why():
    p, _ = shapes.sphere(3000, seed=0)
    for n in (4, 5, 6, 10):
        try:
            res = complete_points(p[:n], CFG.replace(min_points=4))
        except o3d_cpun.CompletionError:
            continue
        assert res.points[:n].tobytes() == p[:n].tobytes()


@pytest.mark.parametrize("viewpoint, match", [
    ([1e300, 0.0, 0.0], "times the cloud's RMS radius from its centre"),
    ([1e154, 0.0, 0.0], "times the cloud's RMS radius from its centre"),
])
def test_a_camera_too_far_away_is_a_config_error(viewpoint, match):
    from o3d_cpun.errors import ConfigError
    p, _ = _holed()
    with pytest.raises(ConfigError, match=match):
        complete_points(p, CFG, viewpoint=viewpoint)


def test_a_camera_on_an_observed_point_is_a_config_error():
    from o3d_cpun.errors import ConfigError
    p, _ = _holed()
    with pytest.raises(ConfigError, match="lies on an observed point"):
        complete_points(p, CFG, viewpoint=p[7])


@pytest.mark.parametrize("config, match", [
    ("fast", r"for a preset pass preset='fast'"),
    ({"epochs": 20}, r"pass the fields as keywords"),
    (20, r"got int"),
])
def test_a_config_that_is_not_a_config_says_what_to_pass(config, match):
    from o3d_cpun.errors import ConfigError
    p, _ = _holed()
    for call in (o3d_cpun.complete, complete_points):
        with pytest.raises(ConfigError, match=match):
            call(p, config)


def test_complete_points_takes_a_preset_and_fields_as_complete_does():
    from o3d_cpun.errors import ConfigError
    p, _ = _holed()
    a = complete_points(p, preset="fast", epochs=20, max_fit_points=300)
    b = o3d_cpun.complete(p, preset="fast", epochs=20, max_fit_points=300)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.report["config"]["restarts"] == 2 and a.report["config"]["epochs"] == 20
    with pytest.raises(ConfigError, match="a config or a preset, not both"):
        complete_points(p, CFG, preset="fast")


def test_positions_of_sixteen_bits_are_written_widened_and_wider_ones_refused(tmp_path):
    import dataclasses
    from o3d_cpun.errors import InputError
    from o3d_cpun.io import read_arrays
    p, _ = _holed()
    res = complete_points(p.astype(np.float16), CFG)
    assert res.points.dtype == np.float16
    o3d_cpun.write_completed(tmp_path / "half.ply", res)
    back = read_arrays(tmp_path / "half.ply").positions
    assert back.dtype == np.float32 and np.array_equal(back, res.points.astype(np.float32))
    wide = dataclasses.replace(res, points=res.points.astype(np.longdouble),
                               cloud=res.points.astype(np.longdouble))
    if np.dtype(np.longdouble).itemsize > 8:
        with pytest.raises(InputError, match="without losing digits"):
            o3d_cpun.write_completed(tmp_path / "wide.ply", wide)
        assert not (tmp_path / "wide.ply").exists()


def test_a_ply_list_longer_than_the_file_is_a_truncated_file(tmp_path):
    import struct
    from o3d_cpun.errors import CloudFileError
    from o3d_cpun.io import read_arrays
    hdr = (b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\n"
           b"property float y\nproperty float z\nelement face 1\n"
           b"property list uint int vertex_indices\nend_header\n")
    body = (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0]], "<f4").tobytes()
            + struct.pack("<I", 2 ** 31 + 5) + struct.pack("<3i", 0, 1, 2))
    (tmp_path / "big.ply").write_bytes(hdr + body)
    with pytest.raises(CloudFileError, match="truncated"):
        read_arrays(tmp_path / "big.ply")


def test_region_indices_are_checked_and_an_int_mask_is_refused_as_ambiguous():
    from o3d_cpun.errors import InputError
    p, _ = _holed()
    with pytest.raises(InputError, match=r"must lie in \[0, "):
        complete_points(p, CFG, region=np.array([-1, 3]))
    with pytest.raises(InputError, match=r"must lie in \[0, "):
        complete_points(p, CFG, region=np.array([2 ** 64 - 1], dtype=np.uint64))
    ones = np.zeros(p.shape[0], dtype=np.int64)
    ones[:10] = 1
    with pytest.raises(InputError, match="a mask or row indices"):
        complete_points(p, CFG, region=ones)


@pytest.mark.parametrize("layers, match", [({10, 120}, "a set has no order"),
                                           ((10, 100_000), "above 4096 units")])
def test_layers_are_an_ordered_pair_of_bounded_sizes(layers, match):
    from o3d_cpun.errors import ConfigError
    with pytest.raises(ConfigError, match=match):
        CompletionConfig(layers=layers)


def test_a_review_page_or_preview_given_a_folder_says_so(tmp_path):
    from o3d_cpun.errors import ConfigError
    res = complete_points(_holed()[0], CFG)
    with pytest.raises(ConfigError, match="is a folder: a review page is written to a file"):
        o3d_cpun.review_html(res, tmp_path)
    with pytest.raises(ConfigError, match="is a folder: a preview is written to a file"):
        o3d_cpun.save_preview(res, tmp_path)


def test_a_box_far_out_along_a_holes_direction_does_not_touch_it():
    p, _ = shapes.sphere(3000, seed=5)
    obs = p[~shapes.cut_cap(p, [1, 0, 0], 0.5)]
    near = complete_points(obs, CFG, region=([0.8, -0.3, -0.3], [1.2, 0.3, 0.3]))
    far = complete_points(obs, CFG, region=([50.0, -0.3, -0.3], [51.0, 0.3, 0.3]))
    big = complete_points(obs, CFG, region=([0.9, -5.0, -5.0], [1.1, 5.0, 5.0]))
    assert near.n_completed > 0 and far.n_completed == 0
    assert not far.report["region"]["regions_kept"]
    assert big.n_completed > 0          # corners far away, a face through the hole
