import numpy as np
import pytest

o3d = pytest.importorskip("open3d")

import o3d_cpun  # noqa: E402
from o3d_cpun import CompletionConfig  # noqa: E402
from o3d_cpun.core import shapes  # noqa: E402

from .conftest import FAST  # noqa: E402

CFG = CompletionConfig(**{**FAST, "epochs": 60})


@pytest.fixture(scope="module")
def incomplete():
    p, n = shapes.sphere(4000, seed=11)
    cut = shapes.cut_cap(p, [0.3, -0.9, 0.2], np.radians(35))
    return p[~cut], n[~cut]


def test_legacy_cloud_without_colours(incomplete):
    p, _ = incomplete
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    before = np.asarray(pcd.points).copy()
    res = o3d_cpun.complete(pcd, CFG)
    assert isinstance(res.cloud, o3d.geometry.PointCloud)
    out = np.asarray(res.cloud.points)
    n = p.shape[0]
    assert out[:n].tobytes() == p.tobytes() and out.shape[0] == n + res.n_completed
    col = np.asarray(res.cloud.colors)
    assert np.allclose(col[:n], CFG.observed_color) and np.allclose(col[n:], CFG.completed_color)
    assert not res.cloud.has_normals()
    # the input is never modified
    assert np.asarray(pcd.points).tobytes() == before.tobytes() and not pcd.has_colors()


def test_legacy_cloud_keeps_colours_and_gets_normals(incomplete):
    p, nrm = incomplete
    rng = np.random.default_rng(0)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    cols = rng.random((p.shape[0], 3))
    pcd.colors = o3d.utility.Vector3dVector(cols)
    pcd.normals = o3d.utility.Vector3dVector(nrm)
    res = o3d_cpun.complete(pcd, CFG)
    n = p.shape[0]
    assert np.array_equal(np.asarray(res.cloud.colors)[:n], np.asarray(pcd.colors))
    outn = np.asarray(res.cloud.normals)
    assert np.array_equal(outn[:n], np.asarray(pcd.normals))
    newp = np.asarray(res.cloud.points)[n:]
    assert np.all(np.einsum("ij,ij->i", outn[n:], newp) > 0)      # outward


def test_tensor_cloud_float32_with_extra_attribute(incomplete):
    p, nrm = incomplete
    t = o3d.t.geometry.PointCloud(o3d.core.Tensor(p.astype(np.float32)))
    inten = np.arange(p.shape[0], dtype=np.float32)[:, None]
    t.point["intensity"] = o3d.core.Tensor(inten)
    before = t.point.positions.numpy().copy()
    res = o3d_cpun.complete(t, CFG)
    out = res.cloud
    assert isinstance(out, o3d.t.geometry.PointCloud)
    n = p.shape[0]
    pos = out.point.positions.numpy()
    assert pos.dtype == np.float32 and pos[:n].tobytes() == before.tobytes()
    assert np.array_equal(out.point["intensity"].numpy()[:n], inten)
    assert out.point["completed"].numpy().shape == (pos.shape[0], 1)
    assert out.point["confidence"].numpy().shape == (pos.shape[0], 1)
    assert out.point["completed"].numpy()[n:].all() and not out.point["completed"].numpy()[:n].any()
    assert t.point.positions.numpy().tobytes() == before.tobytes()   # input untouched


def test_array_in_array_out(incomplete):
    p, _ = incomplete
    res = o3d_cpun.complete(p, CFG)
    assert isinstance(res.cloud, np.ndarray) and res.cloud is res.points


def test_write_completed_ply_is_read_back_with_scalar_fields(tmp_path, incomplete):
    p, _ = incomplete
    res = o3d_cpun.complete(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p)), CFG)
    path = o3d_cpun.write_completed(tmp_path / "out.ply", res)
    back = o3d.t.io.read_point_cloud(str(path))
    assert back.point.positions.shape[0] == res.points.shape[0]
    comp = back.point["completed"].numpy().ravel()
    conf = back.point["confidence"].numpy().ravel()
    assert np.array_equal(comp.astype(bool), res.completed_mask)
    assert np.allclose(conf, res.confidence, atol=1e-6)
    assert [f.name for f in tmp_path.iterdir()] == ["out.ply"]       # no temporary left


def test_overrides_and_bad_types():
    with pytest.raises(o3d_cpun.InputError, match="expected an open3d.geometry.PointCloud"):
        o3d_cpun.complete("not a cloud")
    with pytest.raises(o3d_cpun.ConfigError, match="unknown parameter"):
        o3d_cpun.complete(np.zeros((100, 3)), epochz=3)
