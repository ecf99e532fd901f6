"""o3d_cpun.mesh.surface: the Poisson surface of a completed cloud, its per-vertex flags and its PLY."""

import dataclasses
import sys

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.adapter.colors import COMPLETED_COLOR, OBSERVED_COLOR
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.errors import (CloudFileError, ConfigError, DegenerateCloudError, InputError,
                             TooFewPointsError)
from o3d_cpun.mesh.surface import MeshResult, reconstruct_mesh, to_open3d_mesh, write_mesh

o3d = pytest.importorskip("open3d")

AXES = np.array([0.6, 0.4, 0.3])        # shapes.ellipsoid's default semi-axes
CAP = np.array([0.8, 0.5, 0.3]) / np.linalg.norm([0.8, 0.5, 0.3])
CAP_DEG = 35.0


def radial_error(v: np.ndarray) -> np.ndarray:
    """Distance from each point to the ellipsoid along the ray from its centre (at least
    the distance to the surface)."""
    f = np.sqrt(((v / AXES) ** 2).sum(axis=1))
    return np.linalg.norm(v, axis=1) * np.abs(1.0 - 1.0 / f)


def cap_angle(v: np.ndarray) -> np.ndarray:
    """Degrees between each point's direction from the centre and the cut cap's."""
    d = v / np.linalg.norm(v, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(d @ CAP, -1.0, 1.0)))


@pytest.fixture(scope="module")
def case():
    """A 2,500-point ellipsoid with a 35-degree cap cut, completed with its normals, and
    the surface of the result at the default settings."""
    p, nrm = shapes.ellipsoid(2500, seed=0)
    cut = shapes.cut_cap(p, CAP, np.radians(CAP_DEG))
    res = complete_points(p[~cut], CompletionConfig(epochs=30, restarts=1, max_fit_points=300),
                          normals=nrm[~cut])
    assert res.n_completed > 50
    return res, p[cut], reconstruct_mesh(res)


def only(res, keep: np.ndarray, **changes):
    """``res`` with only the points ``keep`` (a mask or indices)."""
    nrm = None if res.normals is None else res.normals[keep]
    kw = dict(points=res.points[keep], completed_mask=res.completed_mask[keep],
              confidence=res.confidence[keep], normals=nrm)
    kw.update(changes)
    return dataclasses.replace(res, **kw)


def test_the_mesh_lies_on_the_true_surface(case):
    res, _, mesh = case
    err = radial_error(mesh.vertices)
    ang = cap_angle(mesh.vertices)
    seen = ang > CAP_DEG + 5
    assert err[seen].max() < 0.01                  # 1.7 % of the longest semi-axis
    assert err.mean() < 0.003
    # in the filled cap the surface is as good as the completed points it wraps
    cap = ang < CAP_DEG - 5
    assert err[cap].mean() < radial_error(res.completed_points).mean() + 0.005


def test_the_cut_cap_is_covered_by_completed_vertices(case):
    _, removed, mesh = case
    ang = cap_angle(mesh.vertices)
    inner = ang < CAP_DEG - 10        # the seam's vertices may be nearer observed points
    assert inner.sum() > 200 and mesh.completed[inner].mean() > 0.99
    assert mesh.completed[ang > CAP_DEG + 5].mean() < 0.01
    # every removed point of the true surface has a mesh vertex near it
    from scipy.spatial import cKDTree
    gap, _ = cKDTree(mesh.vertices).query(removed)
    assert gap.max() < 0.04
    assert mesh.triangle_completed[(cap_angle(mesh.vertices[mesh.triangles]
                                              .mean(axis=1)) < CAP_DEG - 10)].mean() > 0.99


def test_per_vertex_arrays_have_the_meshs_lengths_types_and_ranges(case):
    res, _, mesh = case
    k, t = mesh.n_vertices, mesh.n_triangles
    assert isinstance(mesh, MeshResult) and k > 1000 and t > 2000
    assert mesh.vertices.shape == (k, 3) and mesh.vertices.dtype == np.float64
    assert mesh.triangles.shape == (t, 3) and mesh.triangles.dtype == np.int64
    assert mesh.triangles.min() >= 0 and mesh.triangles.max() < k
    assert np.unique(mesh.triangles).size == k               # no unused vertex
    assert mesh.vertex_normals.shape == (k, 3)
    assert np.allclose(np.linalg.norm(mesh.vertex_normals, axis=1), 1.0)
    assert mesh.completed.shape == (k,) and mesh.completed.dtype == np.bool_
    assert mesh.confidence.shape == (k,) and mesh.confidence.dtype == np.float64
    assert ((mesh.confidence >= 0) & (mesh.confidence <= 1)).all()
    assert (mesh.confidence[~mesh.completed] == 1).all()    # observed points' confidence
    assert (mesh.confidence[mesh.completed] < 1).all()
    assert mesh.triangle_completed.shape == (t,)
    assert np.array_equal(mesh.triangle_completed,
                          mesh.completed[mesh.triangles].sum(axis=1) >= 2)
    for a in (mesh.vertices, mesh.vertex_normals, mesh.confidence):
        assert np.isfinite(a).all()
    assert mesh.report["vertices"] == k and mesh.report["triangles"] == t
    assert mesh.report["normals"] == {"from_result": len(res.points), "estimated": 0}


def test_each_vertex_takes_the_flags_of_its_nearest_cloud_point(case):
    res, _, mesh = case
    d = np.linalg.norm(mesh.vertices[:200, None, :] - res.points[None, :, :], axis=2)
    nearest = np.argmin(d, axis=1)                        # the slow, obvious reference
    assert np.array_equal(mesh.completed[:200], res.completed_mask[nearest])
    assert np.array_equal(mesh.confidence[:200], res.confidence[nearest])


def test_the_surface_of_a_completed_cloud_is_closed_and_faces_outward(case):
    res, _, mesh = case
    assert mesh.report["boundary_edges"] == 0
    out = np.einsum("ij,ij->i", mesh.vertex_normals, mesh.vertices - res.frame.centre)
    assert (out > 0).mean() > 0.99


def test_without_normals_they_are_estimated_and_turned_away_from_the_centre(case):
    res, _, _ = case
    mesh = reconstruct_mesh(dataclasses.replace(res, normals=None), depth=8)
    assert mesh.report["normals"] == {"from_result": 0, "estimated": len(res.points),
                                      "oriented": "consistent tangent plane"}
    assert radial_error(mesh.vertices).mean() < 0.003
    out = np.einsum("ij,ij->i", mesh.vertex_normals, mesh.vertices - res.frame.centre)
    assert (out > 0).mean() > 0.99 and mesh.report["boundary_edges"] == 0


def test_rows_without_a_usable_normal_get_an_estimate_of_the_others_sign(case):
    res, _, _ = case
    holes = res.normals.copy()
    holes[:40] = 0.0                             # no direction: zero, NaN
    holes[40:45] = np.nan
    mesh = reconstruct_mesh(dataclasses.replace(res, normals=holes), depth=8)
    assert mesh.report["normals"]["from_result"] == len(res.points) - 45
    assert mesh.report["normals"]["estimated"] == 45
    assert mesh.report["boundary_edges"] == 0 and radial_error(mesh.vertices).mean() < 0.003


def test_input_normals_wound_inward_give_the_same_surface(case):
    res, _, _ = case
    flipped = res.normals.copy()
    flipped[~res.completed_mask] *= -1.0
    a = reconstruct_mesh(res, depth=8)
    b = reconstruct_mesh(dataclasses.replace(res, normals=flipped), depth=8)
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.triangles, b.triangles)


def test_the_surface_is_trimmed_where_no_point_supports_it(case):
    res, _, _ = case
    seen = only(res, ~res.completed_mask)       # the incomplete cloud: the cap is a hole
    kept = reconstruct_mesh(seen, depth=8, trim=None)
    cut = reconstruct_mesh(seen, depth=8)
    deep = lambda m: int((cap_angle(m.vertices) < 15).sum())   # noqa: E731
    assert deep(kept) > 50 and deep(cut) < deep(kept) // 2      # Poisson's bridge removed
    assert cut.report["removed_low_density"] > 0 and cut.report["boundary_edges"] > 0
    assert not cut.completed.any()
    # the box crop: nothing beyond the cloud's box enlarged by the margin
    lo, hi = seen.points.min(axis=0), seen.points.max(axis=0)
    pad = 0.02 * np.linalg.norm(hi - lo)
    assert ((cut.vertices >= lo - pad) & (cut.vertices <= hi + pad)).all()


def test_the_same_result_gives_the_same_mesh_bits(case):
    res, _, mesh = case
    again = reconstruct_mesh(res)
    bare = dataclasses.replace(res, normals=None)     # with the normals' estimate too
    a, b = reconstruct_mesh(bare, depth=8), reconstruct_mesh(bare, depth=8)
    for f in ("vertices", "triangles", "vertex_normals"):
        assert getattr(a, f).tobytes() == getattr(b, f).tobytes(), f
    for f in ("vertices", "triangles", "vertex_normals", "completed", "confidence",
              "triangle_completed"):
        assert getattr(again, f).tobytes() == getattr(mesh, f).tobytes(), f


def test_the_ply_round_trips_through_open3d_with_its_faces(case, tmp_path):
    _, _, mesh = case
    path = write_mesh(tmp_path / "surface.ply", mesh)
    back = o3d.io.read_triangle_mesh(str(path))
    assert np.array_equal(np.asarray(back.vertices), mesh.vertices)
    assert np.array_equal(np.asarray(back.triangles), mesh.triangles)
    assert np.array_equal(np.asarray(back.vertex_normals), mesh.vertex_normals)
    colors = np.asarray(back.vertex_colors)
    want = np.where(mesh.completed[:, None], COMPLETED_COLOR, OBSERVED_COLOR)
    assert np.abs(colors - want).max() <= 0.5 / 255 + 1e-12
    assert sorted(p.name for p in tmp_path.iterdir()) == ["surface.ply"]   # no temp file


def test_the_ply_holds_the_flags_as_scalar_fields_for_cloudcompare_and_meshlab(case,
                                                                               tmp_path):
    from o3d_cpun.io import read_ply_header
    _, _, mesh = case
    path = write_mesh(tmp_path / "surface.ply", mesh)
    hdr = read_ply_header(path)
    vertex = [p.name for p in hdr.element("vertex").properties]
    # each flag once: under CloudCompare's scalar-field names, the confidence again as
    # MeshLab's quality
    assert vertex == ["x", "y", "z", "nx", "ny", "nz", "red", "green", "blue",
                      "scalar_completed", "scalar_confidence", "quality"]
    assert hdr.n_faces == mesh.n_triangles
    head = path.read_bytes().split(b"end_header\n", 1)[0].decode()
    assert "property uchar red" in head and "property uchar scalar_completed" in head
    # the vertex records, read with NumPy from the header's layout
    dt = np.dtype([("p", "<f8", (6,)), ("rgb", "u1", (3,)), ("scalar_completed", "u1"),
                   ("scalar_confidence", "<f4"), ("quality", "<f4")])
    body = path.read_bytes().split(b"end_header\n", 1)[1]
    rec = np.frombuffer(body, dt, count=mesh.n_vertices)
    assert np.array_equal(rec["scalar_completed"], mesh.completed.astype(np.uint8))
    assert np.allclose(rec["scalar_confidence"], mesh.confidence, atol=1e-7)
    assert np.array_equal(rec["quality"], rec["scalar_confidence"])
    face = np.frombuffer(body[dt.itemsize * mesh.n_vertices:],
                         np.dtype([("n", "u1"), ("i", "<i4", (3,)), ("completed", "u1")]))
    assert (face["n"] == 3).all() and np.array_equal(face["i"], mesh.triangles)
    assert np.array_equal(face["completed"], mesh.triangle_completed.astype(np.uint8))


def test_colours_are_arguments_of_the_writer_and_the_open3d_mesh(case, tmp_path):
    _, _, mesh = case
    red, white = (1.0, 0.0, 0.0), (1.0, 1.0, 1.0)
    m = to_open3d_mesh(mesh, completed_color=red, observed_color=white)
    assert len(m.vertices) == mesh.n_vertices and len(m.triangles) == mesh.n_triangles
    assert np.array_equal(np.asarray(m.vertex_colors),
                          np.where(mesh.completed[:, None], red, white))
    path = write_mesh(tmp_path / "red.ply", mesh, completed_color=red, observed_color=white)
    back = np.asarray(o3d.io.read_triangle_mesh(str(path)).vertex_colors)
    assert np.array_equal(back, np.where(mesh.completed[:, None], red, white))
    with pytest.raises(ConfigError, match="completed_color"):
        to_open3d_mesh(mesh, completed_color=(2, 0, 0))


def test_a_failed_write_leaves_the_old_file_and_a_mesh_is_only_ply(case, tmp_path):
    _, _, mesh = case
    path = tmp_path / "surface.ply"
    path.write_bytes(b"old")
    with pytest.raises(ConfigError, match="observed_color"):
        write_mesh(path, mesh, observed_color="grey")
    assert path.read_bytes() == b"old"
    with pytest.raises(CloudFileError, match=r"\.obj"):
        write_mesh(tmp_path / "surface.obj", mesh)
    with pytest.raises(InputError, match="MeshResult"):
        write_mesh(path, "not a mesh")
    with pytest.raises(InputError, match="MeshResult"):
        to_open3d_mesh(object())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["surface.ply"]


def test_a_missing_open3d_is_an_import_error_naming_the_extra(case, monkeypatch):
    res, _, mesh = case
    monkeypatch.setitem(sys.modules, "open3d", None)        # `import open3d` now fails
    with pytest.raises(ImportError, match=r"o3d-cpun\[open3d\]"):
        reconstruct_mesh(res)
    with pytest.raises(ImportError, match=r"o3d-cpun\[open3d\]"):
        to_open3d_mesh(mesh)


@pytest.mark.parametrize("kw, match", [
    ({"depth": 0}, "depth"), ({"depth": 13}, "depth"), ({"depth": 9.0}, "depth"),
    ({"depth": True}, "depth"), ({"trim": 1.0}, "trim"), ({"trim": -0.1}, "trim"),
    ({"trim": float("nan")}, "trim"), ({"margin": -0.01}, "margin"),
    ({"margin": float("inf")}, "margin"), ({"threads": 0}, "threads")])
def test_bad_options_are_config_errors_naming_the_option(case, kw, match):
    res, _, _ = case
    with pytest.raises(ConfigError, match=match):
        reconstruct_mesh(res, **kw)


def test_bad_inputs_are_typed_errors_that_say_what_is_wrong(case):
    res, _, _ = case
    with pytest.raises(InputError, match="CompletionResult"):
        reconstruct_mesh(np.zeros((100, 3)))
    with pytest.raises(TooFewPointsError, match="9 point"):
        reconstruct_mesh(only(res, np.arange(9)))
    flat = res.points.copy()
    flat[:, 2] = 0.0
    with pytest.raises(DegenerateCloudError, match="coplanar"):
        reconstruct_mesh(dataclasses.replace(res, points=flat))
    bad = res.points.copy()
    bad[5, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        reconstruct_mesh(dataclasses.replace(res, points=bad))
    with pytest.raises(InputError, match="normals"):
        reconstruct_mesh(dataclasses.replace(res, normals=res.normals[:10]))
    with pytest.raises(InputError, match="completed_mask"):
        reconstruct_mesh(dataclasses.replace(res, completed_mask=res.completed_mask[:-1]))
