"""The Open3D adapter: legacy, tensor and array clouds in and out, colours as arguments,
attributes kept (renamed where they clash, refused before the fit where they cannot be
written), the written file, and ``show`` on a machine without a display."""

import warnings

import numpy as np
import pytest

o3d = pytest.importorskip("open3d")

import o3d_cpun  # noqa: E402
import o3d_cpun.adapter.clouds as adapter  # noqa: E402
from o3d_cpun import CompletionConfig  # noqa: E402
from o3d_cpun.adapter.colors import COMPLETED_COLOR, OBSERVED_COLOR  # noqa: E402
from o3d_cpun.core.evaluation import shapes  # noqa: E402
from o3d_cpun.adapter.clouds import AttributeRenamedWarning, DisplayError  # noqa: E402

#: A small budget that still completes the cap (these tests are about data, not the fit).
QUICK = dict(epochs=30, restarts=1, max_fit_points=300, strict=True)
ORANGE_U8 = np.round(np.asarray(COMPLETED_COLOR) * 255).astype(np.uint8)


@pytest.fixture(scope="module")
def incomplete():
    p, n = shapes.sphere(1500, seed=11)
    cut = shapes.cut_cap(p, [0.3, -0.9, 0.2], np.radians(35))
    return p[~cut], n[~cut]


@pytest.fixture(scope="module")
def small():
    p, n = shapes.sphere(1200, seed=3)
    cut = shapes.cut_cap(p, [0.0, 0.0, 1.0], np.radians(40))
    return p[~cut], n[~cut]


@pytest.fixture(scope="module")
def small_result(small):
    """The core's completion of ``small``, computed once."""
    return o3d_cpun.complete_points(small[0], CompletionConfig(**QUICK))


@pytest.fixture
def fast_core(monkeypatch, small_result):
    """The adapter's core call answered with ``small_result``: the tests of what the
    adapter does with a result need no fit of their own."""
    monkeypatch.setattr(adapter, "complete_points", lambda *a, **k: small_result)
    return small_result


def _legacy(p):
    return o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))


def test_legacy_cloud_without_colours_gets_the_default_colours(incomplete):
    p, _ = incomplete
    pcd = _legacy(p)
    before = np.asarray(pcd.points).copy()
    res = o3d_cpun.complete(pcd, CompletionConfig(**QUICK))
    assert isinstance(res.cloud, o3d.geometry.PointCloud)
    out = np.asarray(res.cloud.points)
    n = p.shape[0]
    assert out[:n].tobytes() == p.tobytes() and out.shape[0] == n + res.n_completed
    assert res.n_completed > 0
    col = np.asarray(res.cloud.colors)
    assert np.allclose(col[:n], OBSERVED_COLOR) and np.allclose(col[n:], COMPLETED_COLOR)
    assert not res.cloud.has_normals()
    # the input is never modified
    assert np.asarray(pcd.points).tobytes() == before.tobytes() and not pcd.has_colors()


def test_legacy_cloud_keeps_colours_and_gets_normals(incomplete):
    p, nrm = incomplete
    rng = np.random.default_rng(0)
    pcd = _legacy(p)
    cols = rng.random((p.shape[0], 3))
    pcd.colors = o3d.utility.Vector3dVector(cols)
    pcd.normals = o3d.utility.Vector3dVector(nrm)
    res = o3d_cpun.complete(pcd, CompletionConfig(**QUICK))
    n = p.shape[0]
    assert np.array_equal(np.asarray(res.cloud.colors)[:n], np.asarray(pcd.colors))
    outn = np.asarray(res.cloud.normals)
    assert np.array_equal(outn[:n], np.asarray(pcd.normals))
    newp = np.asarray(res.cloud.points)[n:]
    assert np.all(np.einsum("ij,ij->i", outn[n:], newp) > 0)      # outward


def test_tensor_cloud_float32_with_extra_attribute(incomplete):
    p, _ = incomplete
    t = o3d.t.geometry.PointCloud(o3d.core.Tensor(p.astype(np.float32)))
    inten = np.arange(p.shape[0], dtype=np.float32)[:, None]
    t.point["intensity"] = o3d.core.Tensor(inten)
    before = t.point.positions.numpy().copy()
    res = o3d_cpun.complete(t, CompletionConfig(**QUICK))
    out = res.cloud
    assert isinstance(out, o3d.t.geometry.PointCloud)
    n = p.shape[0]
    pos = out.point.positions.numpy()
    assert pos.dtype == np.float32 and pos[:n].tobytes() == before.tobytes()
    assert np.array_equal(out.point["intensity"].numpy()[:n], inten)
    assert not out.point["intensity"].numpy()[n:].any()
    assert out.point["completed"].numpy().shape == (pos.shape[0], 1)
    assert out.point["confidence"].numpy().shape == (pos.shape[0], 1)
    assert out.point["completed"].numpy()[n:].all() and not out.point["completed"].numpy()[:n].any()
    assert t.point.positions.numpy().tobytes() == before.tobytes()   # input untouched


def test_array_in_array_out(incomplete):
    p, _ = incomplete
    res = o3d_cpun.complete(p, CompletionConfig(**QUICK))
    assert isinstance(res.cloud, np.ndarray) and res.cloud is res.points


def test_colours_are_keyword_arguments_of_complete_not_config_fields(small, fast_core):
    p, _ = small
    green, white = (0.0, 1.0, 0.0), (1.0, 1.0, 1.0)
    res = o3d_cpun.complete(_legacy(p), completed_color=green, observed_color=white, **QUICK)
    n = p.shape[0]
    col = np.asarray(res.cloud.colors)
    assert res.n_completed > 0
    assert np.allclose(col[:n], white) and np.allclose(col[n:], green)
    assert "completed_color" not in res.report["config"]
    t = o3d.t.geometry.PointCloud(o3d.core.Tensor(p))
    res_t = o3d_cpun.complete(t, completed_color=green, **QUICK)
    col_t = res_t.cloud.point["colors"].numpy()
    assert np.allclose(col_t[n:], green) and np.allclose(col_t[:n], OBSERVED_COLOR)


@pytest.mark.parametrize("bad", [(1.2, 0, 0), (0, 0), "red", (0, float("nan"), 0),
                                 (True, 0, 0), None])
def test_a_colour_that_is_not_three_numbers_in_0_1_is_a_config_error(small, bad, tmp_path,
                                                                      monkeypatch):
    p, _ = small
    fitted = []
    monkeypatch.setattr(adapter, "complete_points", lambda *a, **k: fitted.append(1))
    with pytest.raises(o3d_cpun.ConfigError, match="completed_color must be three numbers"):
        o3d_cpun.complete(_legacy(p), completed_color=bad)
    with pytest.raises(o3d_cpun.ConfigError, match="observed_color must be three numbers"):
        o3d_cpun.complete(p, observed_color=bad)
    assert not fitted                                 # refused before any work


def test_an_input_attribute_named_completed_is_kept_as_completed_input(small, tmp_path):
    p, _ = small
    n = p.shape[0]
    t = o3d.t.geometry.PointCloud(o3d.core.Tensor(p))
    mine = (np.arange(n) % 2).astype(np.uint8)[:, None]
    conf = np.linspace(0, 1, n, dtype=np.float32)[:, None]
    t.point["completed"] = o3d.core.Tensor(mine)
    t.point["confidence"] = o3d.core.Tensor(conf)
    with pytest.warns(AttributeRenamedWarning) as record:
        res = o3d_cpun.complete(t, **QUICK)
    assert {str(w.message).split(":")[0] for w in record} == {
        "the input cloud has an attribute 'completed'",
        "the input cloud has an attribute 'confidence'"}
    assert "kept as 'completed_input'" in str(record[0].message)
    assert [str(w.message) for w in record] == res.report["warnings"][-2:]
    out = res.cloud.point
    assert np.array_equal(out["completed_input"].numpy()[:n], mine)
    assert np.array_equal(out["confidence_input"].numpy()[:n], conf)
    assert np.array_equal(out["completed"].numpy()[:, 0].astype(bool), res.completed_mask)
    assert np.array_equal(out["confidence"].numpy()[:, 0], res.confidence.astype(np.float32))
    # a completed file completed again keeps both generations
    path = o3d_cpun.write_completed(tmp_path / "again.ply", res)
    back = o3d_cpun.io.read_cloud(path)
    with warnings.catch_warnings(record=True) as record:
        warnings.simplefilter("always")
        res2 = o3d_cpun.complete(back, **QUICK)
    assert {w.category for w in record} == {AttributeRenamedWarning}
    keys = set(res2.cloud.point)
    assert {"completed", "confidence", "completed_input", "confidence_input",
            "completed_input2", "confidence_input2", "estimated_error",
            "estimated_error_input"} <= keys
    assert np.array_equal(res2.cloud.point["estimated_error_input"].numpy()[:len(res.points)],
                          res.estimated_error.astype(np.float32)[:, None])


@pytest.mark.parametrize("name, values, match", [
    ("my attr", np.zeros((1, 1)), "cannot be written"),
    ("red", np.zeros((1, 1), np.uint8), "the name of a PLY or PCD column"),
])
def test_an_attribute_that_cannot_be_written_is_refused_before_the_fit(small, monkeypatch,
                                                                        name, values, match):
    p, _ = small
    t = o3d.t.geometry.PointCloud(o3d.core.Tensor(p))
    t.point[name] = o3d.core.Tensor(np.repeat(values, p.shape[0], axis=0))
    fitted = []
    monkeypatch.setattr(adapter, "complete_points", lambda *a, **k: fitted.append(1))
    with pytest.raises(o3d_cpun.InputError, match=match):
        o3d_cpun.complete(t)
    assert not fitted


def test_attributes_of_every_open3d_type_survive_the_completion_and_the_files(small, fast_core,
                                                                              tmp_path):
    # PCL's uint32 'label', int64 ids and booleans used to complete and then fail to write
    p, _ = small
    n = p.shape[0]
    t = o3d.t.geometry.PointCloud(o3d.core.Tensor(p))
    values = {"label": np.arange(n, dtype=np.uint32) + 4_000_000_000,
              "ids": np.arange(n, dtype=np.int64) - 5, "flag": np.arange(n) % 3 == 0,
              "small": (np.arange(n) % 100).astype(np.int8),
              "wide": (np.arange(n) * 7).astype(np.uint16)}
    for k, v in values.items():
        t.point[k] = o3d.core.Tensor(v[:, None])
    res = o3d_cpun.complete(t, **QUICK)
    for ext in ("ply", "pcd"):
        path = o3d_cpun.write_completed(tmp_path / f"types.{ext}", res)
        back = o3d.t.io.read_point_cloud(str(path))
        for k, v in values.items():
            got = back.point[k].numpy()[:, 0]
            assert np.array_equal(got[:n], v.astype(got.dtype)), (ext, k)
            assert np.array_equal(got[:n].astype(np.float64), v.astype(np.float64)), (ext, k)
            assert not got[n:].any()


def test_write_completed_ply_is_read_back_with_scalar_fields(tmp_path, incomplete):
    p, _ = incomplete
    res = o3d_cpun.complete(_legacy(p), CompletionConfig(**QUICK))
    path = o3d_cpun.write_completed(tmp_path / "out.ply", res)
    back = o3d.t.io.read_point_cloud(str(path))
    assert back.point.positions.shape[0] == res.points.shape[0]
    comp = back.point["scalar_completed"].numpy().ravel()      # CloudCompare's names
    conf = back.point["scalar_confidence"].numpy().ravel()
    assert np.array_equal(comp.astype(bool), res.completed_mask)
    assert np.allclose(conf, res.confidence, atol=1e-6)
    assert [f.name for f in tmp_path.iterdir()] == ["out.ply"]       # no temporary left


def test_write_completed_colours_recolour_only_what_the_completion_coloured(small, fast_core,
                                                                            tmp_path):
    p, _ = small
    n = p.shape[0]
    rng = np.random.default_rng(5)
    coloured = _legacy(p)
    own = rng.random((n, 3))
    coloured.colors = o3d.utility.Vector3dVector(own)
    blue, black = (0.0, 0.0, 1.0), (0.0, 0.0, 0.0)
    for cloud, keeps_own in ((coloured, True), (_legacy(p), False),
                             (o3d.t.geometry.PointCloud(o3d.core.Tensor(p)), False), (p, False)):
        res = o3d_cpun.complete(cloud, **QUICK)
        path = o3d_cpun.write_completed(tmp_path / "c.ply", res, completed_color=blue,
                                        observed_color=black)
        col = np.asarray(o3d.io.read_point_cloud(str(path)).colors)
        assert np.allclose(col[n:], blue)
        if keeps_own:       # the input's colours are never replaced, to uchar precision
            assert np.abs(col[:n] - own).max() <= 0.5 / 255 + 1e-12
        else:
            assert np.allclose(col[:n], black)
        # without colour arguments the file has the colours complete() gave
        path = o3d_cpun.write_completed(tmp_path / "d.ply", res)
        col = np.asarray(o3d.io.read_point_cloud(str(path)).colors)
        assert np.allclose(col[n:], ORANGE_U8 / 255)
    with pytest.raises(o3d_cpun.ConfigError, match="observed_color"):
        o3d_cpun.write_completed(tmp_path / "e.ply", res, observed_color=(0, 0, 2))
    assert not (tmp_path / "e.ply").exists()


def test_write_completed_refuses_an_unsupported_suffix_before_writing(small, fast_core, tmp_path):
    p, _ = small
    res = o3d_cpun.complete(p, **QUICK)
    with pytest.raises(o3d_cpun.CloudFileError, match="unsupported output type '.xyz'"):
        o3d_cpun.write_completed(tmp_path / "out.xyz", res)
    assert list(tmp_path.iterdir()) == []


def test_overrides_and_bad_types():
    with pytest.raises(o3d_cpun.InputError, match="expected an open3d.geometry.PointCloud"):
        o3d_cpun.complete(42)
    with pytest.raises(o3d_cpun.CloudFileError, match="not a cloud.ply: no such file"):
        o3d_cpun.complete("not a cloud.ply")              # a path, read as the CLI reads it
    with pytest.raises(o3d_cpun.ConfigError, match="unknown parameter"):
        o3d_cpun.complete(np.zeros((100, 3)), epochz=3)


def test_show_without_a_display_raises_a_display_error_instead_of_hanging(small, fast_core,
                                                                          monkeypatch):
    p, _ = small
    res = o3d_cpun.complete(p, **QUICK)
    monkeypatch.setattr(adapter.sys, "platform", "linux")
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    opened = []
    monkeypatch.setattr(o3d.visualization, "Visualizer", lambda: opened.append(1))
    with pytest.raises(DisplayError, match="neither DISPLAY nor WAYLAND_DISPLAY is set"):
        o3d_cpun.show(res)
    assert not opened
    assert isinstance(DisplayError("x"), o3d_cpun.CompletionError)


def test_show_with_an_unreachable_display_raises_a_display_error(small, fast_core, monkeypatch):
    p, _ = small
    res = o3d_cpun.complete(p, **QUICK)

    class NoWindow:
        def create_window(self, **kw):
            return False                # what Open3D returns when GLFW cannot open one

    monkeypatch.setattr(adapter.sys, "platform", "linux")
    monkeypatch.setenv("DISPLAY", ":987")
    monkeypatch.setattr(o3d.visualization, "Visualizer", NoWindow)
    with pytest.raises(DisplayError, match="could not open a window"):
        o3d_cpun.show(res, confidence=True)


def test_to_tensor_cloud_never_modifies_the_results_cloud(small, fast_core):
    p, _ = small
    res = o3d_cpun.complete(o3d.t.geometry.PointCloud(o3d.core.Tensor(p)), **QUICK)
    before = res.cloud.point["colors"].numpy().copy()
    t = o3d_cpun.to_tensor_cloud(res, completed_color=(0, 0, 1), observed_color=(0, 0, 0))
    assert np.array_equal(res.cloud.point["colors"].numpy(), before)
    assert np.allclose(t.point["colors"].numpy()[res.completed_mask], (0, 0, 1))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        o3d_cpun.to_tensor_cloud(res)


def test_complete_passes_an_open3d_box_region_to_the_core():
    """A region given to the adapter (here an Open3D AxisAlignedBoundingBox) restricts
    the completion as complete_points(region=...) does."""
    from o3d_cpun.core.evaluation import shapes
    pts, _ = shapes.sample_shape("ellipsoid", 1500, 0)
    obs = pts[pts[:, 2] < 0.6 * pts[:, 2].max()]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(obs))
    cfg = o3d_cpun.CompletionConfig(epochs=10, restarts=1, max_fit_points=200)
    far = o3d.geometry.AxisAlignedBoundingBox(obs.min(0) - 5.0, obs.min(0) - 4.0)
    res = o3d_cpun.complete(pcd, cfg, region=far)
    assert res.n_completed == 0 and res.report["region"]["regions_kept"] == []
    assert "no missing region touches the given region" in res.report["nothing_completed"]
    box = o3d.geometry.AxisAlignedBoundingBox(obs.min(0), pts.max(0))
    assert o3d_cpun.complete(pcd, cfg, region=box).n_completed > 0
