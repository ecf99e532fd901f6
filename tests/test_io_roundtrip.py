"""Every kind of file the library writes, read back by the programs people open it with:
Open3D's legacy and tensor readers, PyMeshLab (PLY) and this library's reader. Points
bit-identical, colours as uchar (not near-black floats), ``completed`` and ``confidence``
found by their names (MeshLab: the confidence as vertex quality)."""

from __future__ import annotations

import numpy as np
import pytest

o3d = pytest.importorskip("open3d")

import o3d_cpun  # noqa: E402
import o3d_cpun.adapter.clouds as adapter  # noqa: E402
from o3d_cpun import CompletionConfig  # noqa: E402
from o3d_cpun.adapter.colors import COMPLETED_COLOR, OBSERVED_COLOR  # noqa: E402
from o3d_cpun.core.evaluation import shapes  # noqa: E402
from o3d_cpun.io import read_arrays  # noqa: E402

QUICK = dict(epochs=30, restarts=1, max_fit_points=300, strict=True)


def _u8(rgb) -> np.ndarray:
    return np.round(np.asarray(rgb, dtype=np.float64) * 255).astype(np.uint8)


@pytest.fixture(scope="module")
def cloud():
    p, n = shapes.sphere(1200, seed=8)
    cut = shapes.cut_cap(p, [0.2, 0.3, 0.9], np.radians(40))
    return p[~cut], n[~cut]


@pytest.fixture(scope="module")
def core_result(cloud):
    res = o3d_cpun.complete_points(cloud[0], CompletionConfig(**QUICK), normals=cloud[1])
    assert res.n_completed > 0
    return res


def _inputs(p, nrm):
    """The kinds of input, each with the colours its observed points must come back in."""
    rng = np.random.default_rng(3)
    own = rng.random((p.shape[0], 3))
    coloured = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p))
    coloured.colors = o3d.utility.Vector3dVector(own)
    coloured.normals = o3d.utility.Vector3dVector(nrm)
    t32 = o3d.t.geometry.PointCloud(o3d.core.Tensor(p.astype(np.float32)))
    # (not 'intensity': PyMeshLab reads a float property of that name as a grey colour
    # in place of red/green/blue, whoever wrote the file)
    t32.point["reflectance"] = o3d.core.Tensor(np.arange(p.shape[0], dtype=np.float32)[:, None])
    t32.point["label"] = o3d.core.Tensor(np.arange(p.shape[0], dtype=np.uint32)[:, None])
    return {
        "array": (p, _u8(OBSERVED_COLOR)),
        "legacy": (o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p)), _u8(OBSERVED_COLOR)),
        "legacy coloured, normals": (coloured, _u8(own)),
        "tensor float32, attributes": (t32, _u8(OBSERVED_COLOR)),
    }


@pytest.fixture(scope="module")
def written(cloud, core_result, tmp_path_factory):
    """{(input kind, suffix): (path, result, expected observed colours)}."""
    d = tmp_path_factory.mktemp("written")
    mp = pytest.MonkeyPatch()
    out = {}
    try:
        for kind, (inp, obs) in _inputs(*cloud).items():
            pts = cloud[0].astype(np.float32) if "float32" in kind else cloud[0]
            res0 = core_result if "float32" not in kind else _as_float32(core_result, pts)
            mp.setattr(adapter, "complete_points", lambda *a, _r=res0, **k: _r)
            res = o3d_cpun.complete(inp)
            for ext in ("ply", "pcd"):
                path = o3d_cpun.write_completed(d / f"{kind.split()[0]}{len(out)}.{ext}", res)
                out[(kind, ext)] = (path, res, obs)
    finally:
        mp.undo()
    return out


def _as_float32(res, pts32):
    """The core result as the core returns it for float32 input (points in float32)."""
    import dataclasses
    pts = np.vstack([pts32, res.points[res.completed_mask].astype(np.float32)])
    return dataclasses.replace(res, points=pts, cloud=pts)


KINDS = [(k, e) for k in ("array", "legacy", "legacy coloured, normals",
                          "tensor float32, attributes") for e in ("ply", "pcd")]


@pytest.mark.parametrize("key", KINDS, ids=[f"{k}-{e}" for k, e in KINDS])
def test_open3d_legacy_reader_gets_the_points_and_true_colours(written, key):
    path, res, obs = written[key]
    pc = o3d.io.read_point_cloud(str(path))
    got = np.asarray(pc.points)
    assert np.array_equal(got, np.asarray(res.points, dtype=np.float64))
    col = np.asarray(pc.colors)
    mask = res.completed_mask
    # uchar colours: Open3D divides by 255; float ones came back near black
    np.testing.assert_allclose(col[mask], np.tile(_u8(COMPLETED_COLOR) / 255, (mask.sum(), 1)))
    np.testing.assert_allclose(col[~mask], np.broadcast_to(obs / 255, (int((~mask).sum()), 3)))


@pytest.mark.parametrize("key", KINDS, ids=[f"{k}-{e}" for k, e in KINDS])
def test_open3d_tensor_reader_finds_completed_confidence_and_the_error_by_name(written, key):
    path, res, _ = written[key]
    t = o3d.t.io.read_point_cloud(str(path))
    pos = t.point.positions.numpy()
    assert pos.dtype == res.points.dtype
    assert pos.tobytes() == np.ascontiguousarray(res.points).tobytes()   # bit-identical
    # a PLY stores them under CloudCompare's scalar-field names, a PCD under the plain ones
    pre = "scalar_" if key[1] == "ply" else ""
    assert ("completed" if pre else "scalar_completed") not in set(t.point)
    assert np.array_equal(t.point[pre + "completed"].numpy()[:, 0].astype(bool),
                          res.completed_mask)
    assert np.array_equal(t.point[pre + "confidence"].numpy()[:, 0],
                          res.confidence.astype(np.float32))
    assert np.array_equal(t.point[pre + "estimated_error"].numpy()[:, 0],
                          res.estimated_error.astype(np.float32))
    assert t.point["colors"].numpy().dtype == np.uint8
    if "attributes" in key[0]:
        n = int((~res.completed_mask).sum())
        assert np.array_equal(t.point["reflectance"].numpy()[:n, 0], np.arange(n))
        assert np.array_equal(t.point["label"].numpy()[:n, 0], np.arange(n))


@pytest.mark.parametrize("key", KINDS, ids=[f"{k}-{e}" for k, e in KINDS])
def test_this_librarys_reader_gets_back_what_was_written(written, key):
    path, res, obs = written[key]
    a = read_arrays(path)
    assert a.positions.tobytes() == np.ascontiguousarray(res.points).tobytes()
    mask = res.completed_mask
    assert np.array_equal(a.colors[mask], np.tile(_u8(COMPLETED_COLOR), (mask.sum(), 1)))
    assert np.array_equal(a.colors[~mask], np.broadcast_to(obs, (int((~mask).sum()), 3)))
    assert np.array_equal(a.attributes["completed"][:, 0].astype(bool), mask)
    assert np.array_equal(a.attributes["confidence"][:, 0], res.confidence.astype(np.float32))
    assert np.array_equal(a.attributes["estimated_error"][:, 0],
                          res.estimated_error.astype(np.float32))
    # the CloudCompare and MeshLab copies are read once, under the first names
    assert not any(k.startswith("scalar_") or k == "quality" for k in a.attributes)
    if key[0] == "legacy coloured, normals":
        assert a.normals is not None


@pytest.mark.parametrize("kind", ["array", "legacy", "legacy coloured, normals",
                                  "tensor float32, attributes"])
def test_pymeshlab_reads_points_colours_and_the_confidence_as_quality(written, kind):
    ml = pytest.importorskip("pymeshlab")
    path, res, obs = written[(kind, "ply")]
    ms = ml.MeshSet()
    ms.load_new_mesh(str(path))
    m = ms.current_mesh()
    assert np.array_equal(m.vertex_matrix(), np.asarray(res.points, dtype=np.float64))
    rgb = np.round(m.vertex_color_matrix()[:, :3] * 255).astype(np.uint8)
    mask = res.completed_mask
    assert np.array_equal(rgb[mask], np.tile(_u8(COMPLETED_COLOR), (mask.sum(), 1)))
    assert np.array_equal(rgb[~mask], np.broadcast_to(obs, (int((~mask).sum()), 3)))
    assert np.array_equal(m.vertex_scalar_array(), res.confidence.astype(np.float32))


def test_the_command_line_writes_uchar_colours_for_a_colourless_input(cloud, tmp_path):
    from o3d_cpun.cli.commands import main
    src = tmp_path / "in.xyz"
    np.savetxt(src, cloud[0])
    out = tmp_path / "out.ply"
    assert main(["complete", str(src), "-o", str(out), "-q", "--epochs", "30",
                 "--restarts", "1", "--max-fit-points", "300"]) == 0
    head = out.read_bytes().split(b"end_header")[0].decode()
    assert "property uchar red" in head and "property float red" not in head
    pc = o3d.io.read_point_cloud(str(out))
    comp = o3d.t.io.read_point_cloud(str(out)).point["scalar_completed"].numpy()[:, 0] \
        .astype(bool)
    assert comp.any()
    col = np.asarray(pc.colors)
    np.testing.assert_allclose(col[comp], np.tile(_u8(COMPLETED_COLOR) / 255, (comp.sum(), 1)))
    np.testing.assert_allclose(col[~comp], np.tile(_u8(OBSERVED_COLOR) / 255,
                                                   ((~comp).sum(), 1)))


def test_the_surface_file_is_read_back_by_open3d_pymeshlab_and_this_library(core_result,
                                                                           tmp_path):
    from o3d_cpun.io import read_mesh_arrays
    from o3d_cpun.mesh.surface import reconstruct_mesh, write_mesh
    surf = reconstruct_mesh(core_result, depth=5)
    path = write_mesh(tmp_path / "surface.ply", surf)
    m = read_mesh_arrays(path)
    assert np.array_equal(m.vertices, surf.vertices)
    assert np.array_equal(m.triangles, surf.triangles)
    a = read_arrays(path)
    assert np.array_equal(a.attributes["completed"][:, 0].astype(bool), surf.completed)
    assert np.array_equal(a.attributes["confidence"][:, 0], surf.confidence.astype(np.float32))
    mesh = o3d.io.read_triangle_mesh(str(path))
    assert np.array_equal(np.asarray(mesh.vertices), surf.vertices)
    assert np.array_equal(np.asarray(mesh.triangles), surf.triangles)
    col = np.asarray(mesh.vertex_colors)
    np.testing.assert_allclose(col[surf.completed], np.tile(_u8(COMPLETED_COLOR) / 255,
                                                            (int(surf.completed.sum()), 1)))
    ml = pytest.importorskip("pymeshlab")
    ms = ml.MeshSet()
    ms.load_new_mesh(str(path))
    pm = ms.current_mesh()
    assert np.array_equal(pm.vertex_matrix(), surf.vertices)
    assert np.array_equal(pm.face_matrix(), surf.triangles)
    assert np.array_equal(pm.vertex_scalar_array(), surf.confidence.astype(np.float32))
