"""Reading clouds and meshes: every format Open3D reads, and typed one-line errors for
missing, unsupported, empty, cut, lying and random files (Open3D alone would return an
empty or garbage-filled cloud for most of these)."""

from __future__ import annotations

import numpy as np
import pytest

from o3d_cpun.core.evaluation import shapes
from o3d_cpun.errors import CloudFileError
from o3d_cpun.io import (check_file, is_mesh_file, read_cloud, read_mesh, read_ply_header,
                         sample_surface)

o3d = pytest.importorskip("open3d")


def _legacy(points, normals=None, colors=None):
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points))
    if normals is not None:
        pc.normals = o3d.utility.Vector3dVector(normals)
    if colors is not None:
        pc.colors = o3d.utility.Vector3dVector(colors)
    return pc


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """One good file of every supported type, from a 1500-point sphere and a sphere mesh."""
    d = tmp_path_factory.mktemp("io")
    p, n = shapes.sphere(1500, seed=4)
    c = np.abs(n)
    pc = _legacy(p, n, c)
    out = {"points": p}
    for ext in ("ply", "pcd", "xyz", "xyzn", "xyzrgb", "pts"):
        assert o3d.io.write_point_cloud(str(d / f"c.{ext}"), pc)
        out[ext] = d / f"c.{ext}"
    assert o3d.io.write_point_cloud(str(d / "ascii.ply"), pc, write_ascii=True)
    assert o3d.io.write_point_cloud(str(d / "ascii.pcd"), pc, write_ascii=True)
    assert o3d.io.write_point_cloud(str(d / "comp.pcd"), pc, compressed=True)
    out.update({"ascii.ply": d / "ascii.ply", "ascii.pcd": d / "ascii.pcd",
                "comp.pcd": d / "comp.pcd"})
    mesh = o3d.geometry.TriangleMesh.create_sphere(1.0, 12)
    mesh.compute_triangle_normals()
    for ext in ("ply", "obj", "off", "stl"):
        assert o3d.io.write_triangle_mesh(str(d / f"m.{ext}"), mesh)
        out["m." + ext] = d / f"m.{ext}"
    out["mesh"] = mesh
    return out


# --- good files -------------------------------------------------------------------------

@pytest.mark.parametrize("key", ["ply", "pcd", "xyz", "xyzn", "xyzrgb", "pts", "ascii.ply",
                                 "ascii.pcd", "comp.pcd"])
def test_every_cloud_format_reads_back_its_points(files, key):
    cloud = read_cloud(files[key])
    got = cloud.point.positions.numpy()
    tol = 1e-12 if key == "ply" else 1e-5          # text formats and float32 PCD round
    np.testing.assert_allclose(got, files["points"], atol=tol)
    if key in ("ply", "pcd", "xyzn", "ascii.ply"):
        assert "normals" in cloud.point
    assert check_file(files[key]) == 1500


@pytest.mark.parametrize("ext", ["ply", "obj", "off", "stl"])
def test_mesh_vertices_are_the_cloud(files, ext):
    path = files["m." + ext]
    assert is_mesh_file(path)
    cloud = read_cloud(path)
    v = np.asarray(files["mesh"].vertices)
    got = cloud.point.positions.numpy()
    assert got.shape == v.shape                     # STL's repeated corners are merged
    # every vertex of the file is a vertex of the mesh (order may differ for STL)
    d = np.linalg.norm(got[:, None, :] - v[None, :, :], axis=2).min(axis=1)
    assert d.max() < 1e-5


@pytest.mark.parametrize("ext", ["ply", "obj", "off", "stl"])
def test_mesh_sample_lies_on_the_surface_and_is_seeded(files, ext):
    path = files["m." + ext]
    a = read_cloud(path, sample=2000, seed=7).point.positions.numpy()
    b = read_cloud(path, sample=2000, seed=7).point.positions.numpy()
    c = read_cloud(path, sample=2000, seed=8).point.positions.numpy()
    assert a.shape == (2000, 3)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    r = np.linalg.norm(a, axis=1)
    # inside the unit sphere, outside the flat facets' nearest approach (12 rings)
    assert r.max() <= 1 + 1e-9 and r.min() > np.cos(np.pi / 12) ** 2


def test_sample_surface_is_uniform_on_a_known_triangle():
    v = np.array([[0.0, 0, 0], [2, 0, 0], [0, 1, 0], [10, 10, 10]])
    tri = np.array([[0, 1, 2]])
    p, nrm, col = sample_surface(v, tri, 20000, seed=0,
                                 vertex_colors=np.eye(4, 3))
    # inside the triangle x/2 + y <= 1, on z = 0, mean at the centroid (2/3, 1/3)
    assert np.all(p[:, 0] >= 0) and np.all(p[:, 1] >= 0)
    assert np.all(p[:, 0] / 2 + p[:, 1] <= 1 + 1e-12) and np.all(p[:, 2] == 0)
    np.testing.assert_allclose(p[:, :2].mean(0), [2 / 3, 1 / 3], atol=0.01)
    np.testing.assert_allclose(np.abs(nrm), np.tile([0, 0, 1.0], (20000, 1)))
    np.testing.assert_allclose(col.sum(1), 1.0)     # barycentric mixture of the corners


def test_sample_surface_weights_triangles_by_area():
    v = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 3], [3, 0, 3], [0, 3, 3]])
    tri = np.array([[0, 1, 2], [3, 4, 5]])          # areas 0.5 and 4.5
    p, _, _ = sample_surface(v, tri, 20000, seed=1)
    share_big = np.mean(p[:, 2] > 1)
    assert abs(share_big - 0.9) < 0.01


# --- bad files --------------------------------------------------------------------------

def _raises(path, match=None, **kw):
    with pytest.raises(CloudFileError) as info:
        read_cloud(path, **kw)
    msg = str(info.value)
    assert msg.startswith(str(path)), msg           # names the file
    assert "\n" not in msg                          # one line
    if match is not None:
        assert match in msg, msg
    return msg


def test_missing_folder_unsupported_and_empty(tmp_path):
    _raises(tmp_path / "nothere.ply", "no such file")
    _raises(tmp_path, "is a folder")
    (tmp_path / "x.ptx").write_bytes(b"1 2 3\n")
    _raises(tmp_path / "x.ptx", "unsupported file type '.ptx'")
    (tmp_path / "noext").write_bytes(b"1 2 3\n")
    _raises(tmp_path / "noext", "unsupported file type")
    for ext in ("ply", "pcd", "xyz", "obj", "stl", "off"):
        (tmp_path / f"e.{ext}").write_bytes(b"")
        _raises(tmp_path / f"e.{ext}", "empty")


def test_cloud_error_is_an_oserror_too(tmp_path):
    with pytest.raises(OSError):
        read_cloud(tmp_path / "nothere.pcd")


@pytest.mark.parametrize("key", ["ply", "ascii.ply", "pcd", "ascii.pcd", "comp.pcd", "pts",
                                 "m.ply", "m.stl", "m.off"])
def test_every_cut_of_a_file_is_an_error(files, key, tmp_path):
    data = files[key].read_bytes()
    suffix = files[key].suffix
    rng = np.random.default_rng(0)
    # a cut inside the last number of a text file is a valid, shorter number: cut before it
    last = len(data.rstrip()) - len(data.rstrip().split()[-1])
    cuts = sorted(set(rng.integers(1, last, 25).tolist()) | {1, 10, last})
    for k in cuts:
        p = tmp_path / f"cut{k}{suffix}"
        p.write_bytes(data[:k])
        _raises(p)


@pytest.mark.parametrize("key", ["xyz", "xyzn"])
def test_a_cut_headerless_text_file_is_an_error_or_its_complete_lines(files, key, tmp_path):
    # without a header a cut at a line end is a valid shorter file; never garbage, never
    # a crash (Open3D's tensor reader corrupts the heap on these)
    data = files[key].read_bytes()
    rng = np.random.default_rng(2)
    for k in sorted(set(rng.integers(1, len(data) - 1, 40).tolist())):
        p = tmp_path / f"cut{k}.{key}"
        p.write_bytes(data[:k])
        try:
            got = read_cloud(p).point.positions.numpy()
        except CloudFileError as e:
            assert str(e).startswith(str(p))
            continue
        m = got.shape[0]
        assert m == data[:k].rstrip().count(b"\n") + 1
        np.testing.assert_allclose(got[:m - 1], files["points"][:m - 1], atol=1e-9)


def test_ply_header_that_lies_about_the_vertex_count(files, tmp_path):
    data = files["ply"].read_bytes()
    for wrong in (3000, 1499, 100, 0):
        p = tmp_path / f"lie{wrong}.ply"
        p.write_bytes(data.replace(b"element vertex 1500", f"element vertex {wrong}".encode()))
        msg = _raises(p)
        assert "declares" in msg or "no points" in msg
    a = files["ascii.ply"].read_bytes()
    for wrong in (1600, 1400):
        p = tmp_path / f"alie{wrong}.ply"
        p.write_bytes(a.replace(b"element vertex 1500", f"element vertex {wrong}".encode()))
        _raises(p)


def test_mesh_ply_with_a_lying_face_count(files, tmp_path):
    data = files["m.ply"].read_bytes()
    n = read_ply_header(files["m.ply"]).n_faces
    for wrong in (n + 1, n - 1):
        p = tmp_path / f"f{wrong}.ply"
        p.write_bytes(data.replace(f"element face {n}".encode(), f"element face {wrong}".encode()))
        _raises(p)


def test_random_bytes_are_errors_in_every_format(tmp_path):
    rng = np.random.default_rng(1)
    for i in range(40):
        ext = ["ply", "pcd", "xyz", "xyzn", "xyzrgb", "pts", "obj", "stl", "off"][i % 9]
        junk = rng.integers(0, 256, int(rng.integers(1, 4000)), dtype=np.uint8).tobytes()
        if i % 4 == 0 and ext in ("ply", "pcd"):     # a plausible start, then junk
            junk = (b"ply\nformat binary_little_endian 1.0\n" if ext == "ply" else
                    b"# .PCD v0.7\nVERSION 0.7\n") + junk
        p = tmp_path / f"r{i}.{ext}"
        p.write_bytes(junk)
        _raises(p)


def test_garbage_in_ascii_data(files, tmp_path):
    a = files["ascii.ply"].read_bytes()
    i = a.index(b"end_header\n") + 11 + 100
    bad = a[:i] + b"nonsense" + a[i + 8:]
    (tmp_path / "g.ply").write_bytes(bad)
    _raises(tmp_path / "g.ply")
    x = files["xyz"].read_bytes().replace(b"\n", b"\nabc def ghi\n", 1)
    (tmp_path / "g.xyz").write_bytes(x)
    _raises(tmp_path / "g.xyz", "not a number")


def test_ply_with_extra_data_after_the_declared_vertices(files, tmp_path):
    p = tmp_path / "extra.ply"
    p.write_bytes(files["ply"].read_bytes() + b"\x01" * 48)
    _raises(p, "does not describe the data")
    q = tmp_path / "newline.ply"                    # a trailing newline is not extra data
    q.write_bytes(files["ply"].read_bytes() + b"\n")
    assert read_cloud(q).point.positions.shape[0] == 1500


def test_meshes_with_no_vertices(tmp_path):
    (tmp_path / "none.obj").write_text("# nothing here\n")
    _raises(tmp_path / "none.obj", "no vertices")
    (tmp_path / "none.off").write_text("OFF\n0 0 0\n")
    _raises(tmp_path / "none.off", "no vertices")
    (tmp_path / "none.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
        "property float z\nelement face 0\nproperty list uchar int vertex_indices\n"
        "end_header\n")
    _raises(tmp_path / "none.ply", "no points")
    # vertices without faces are a cloud; sampling them needs triangles
    (tmp_path / "nof.off").write_text("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n")
    assert read_cloud(tmp_path / "nof.off").point.positions.shape == (3, 3)
    _raises(tmp_path / "nof.off", "no triangles to sample", sample=10)
    (tmp_path / "none.stl").write_bytes(b"\0" * 84)        # a binary STL of 0 triangles
    _raises(tmp_path / "none.stl", "no vertices")


def test_ply_without_xyz_or_format(tmp_path):
    (tmp_path / "noxyz.ply").write_text("ply\nformat ascii 1.0\nelement vertex 1\n"
                                        "property float a\nend_header\n1\n")
    _raises(tmp_path / "noxyz.ply", "no x, y, z")
    (tmp_path / "nofmt.ply").write_text("ply\nelement vertex 1\nproperty float x\nend_header\n")
    _raises(tmp_path / "nofmt.ply", "format")


def test_read_mesh_rejects_a_cloud_type(files):
    with pytest.raises(CloudFileError, match="not a mesh type"):
        read_mesh(files["xyz"])
