"""The PyMeshLab filter: same core result as the Open3D path, layers, attributes, errors."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import o3d_cpun
from o3d_cpun import CompletionConfig
from o3d_cpun.core import shapes

ml = pytest.importorskip("pymeshlab", reason="the filter tests need pymeshlab (extra 'meshlab')")
import meshlab_filter as mf  # noqa: E402
from meshlab_filter import FILTER_NAME  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: Small and fast; strict mode checks the core's invariants on every run.
CFG = dict(epochs=60, restarts=2, max_fit_points=1500, strict=True)
SURFACE = dict(reconstruct_surface=True, poisson_depth=5, poisson_threads=1)


# --- helpers ---------------------------------------------------------------------------

def snapshot(ms) -> tuple:
    """Everything an error must leave unchanged: meshes, their data, the current id."""
    ids = [i for i in range(64) if ms.mesh_id_exists(i)]
    cur = ms.current_mesh_id() if ms.mesh_number() else None
    meshes = []
    for i in ids:
        m = ms.mesh(i)
        meshes.append((i, m.label(), m.vertex_number(), m.face_number(),
                       m.vertex_matrix().tobytes(), m.face_matrix().tobytes(),
                       m.vertex_color_matrix().tobytes(), m.vertex_normal_matrix().tobytes()))
    return ms.mesh_number(), cur, meshes


_PLY_TYPES = {"char": "i1", "uchar": "u1", "int8": "i1", "uint8": "u1", "short": "i2",
              "ushort": "u2", "int": "i4", "uint": "u4", "int32": "i4", "uint32": "u4",
              "float": "f4", "float32": "f4", "double": "f8", "float64": "f8"}


def read_ply_vertices(path: Path) -> dict[str, np.ndarray]:
    """Every vertex property of a binary little-endian PLY (an obviously-correct reader)."""
    data = path.read_bytes()
    head, body = data.split(b"end_header\n", 1)
    lines = head.decode("ascii").splitlines()
    assert "format binary_little_endian 1.0" in lines
    props, n, in_vertex = [], 0, False
    for line in lines:
        w = line.split()
        if w[:1] == ["element"]:
            in_vertex = w[1] == "vertex"
            n = int(w[2]) if in_vertex else n
        elif w[:1] == ["property"] and in_vertex:
            assert w[1] != "list"
            props.append((w[2], "<" + _PLY_TYPES[w[1]]))
    v = np.frombuffer(body, dtype=np.dtype(props), count=n)  # the vertex element comes first
    return {name: v[name] for name, _ in props}


@pytest.fixture(scope="module")
def capped():
    """A unit sphere (3000 points) with a 35-degree cap removed: (observed, normals)."""
    p, n = shapes.sphere(3000, seed=3)
    cut = shapes.cut_cap(p, [0.8, 0.5, 0.3], np.radians(35))
    return np.ascontiguousarray(p[~cut]), np.ascontiguousarray(n[~cut])


@pytest.fixture(scope="module")
def core_result(capped):
    """The same cloud through the Open3D adapter's array path."""
    return o3d_cpun.complete(capped[0], CompletionConfig(**CFG))


@pytest.fixture(scope="module")
def run_faces(capped):
    """Source: an array-built mesh with faces (so per-vertex normals) and 8-bit colours,
    filtered with the surface. Returns (ms, source snapshot, source arrays, output)."""
    pts, _ = capped
    from scipy.spatial import ConvexHull
    hull = ConvexHull(pts)
    faces = hull.simplices.astype(np.int32)
    # wind every triangle outward (qhull's order is arbitrary), as a real mesh would be
    v = pts[faces]
    inward = np.einsum("ij,ij->i", np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]),
                       hull.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    rng = np.random.default_rng(1)
    colors = np.column_stack([rng.integers(0, 256, (len(pts), 3)) / 255.0,
                              np.full(len(pts), 200 / 255.0)])
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=pts, face_matrix=faces, v_color_matrix=colors), "sphere")
    src = ms.current_mesh()
    before = snapshot(ms)
    arrays = {"vertices": src.vertex_matrix(), "faces": src.face_matrix(),
              "colors": src.vertex_color_matrix(), "normals": src.vertex_normal_matrix()}
    out = mf.generate_cpun_shape_completion(ms, **CFG, **SURFACE)
    return ms, before, arrays, out


@pytest.fixture(scope="module")
def run_loaded(capped, tmp_path_factory):
    """Source: a point cloud loaded from a PLY without colours or normals, through
    ``apply_filter``, with the surface. Returns (ms, output)."""
    path = tmp_path_factory.mktemp("ml") / "capped.ply"
    w = ml.MeshSet()
    w.add_mesh(ml.Mesh(vertex_matrix=capped[0]), "capped")
    w.save_current_mesh(str(path), save_vertex_color=False, save_vertex_normal=False)
    ms = ml.MeshSet()
    ms.load_new_mesh(str(path))
    assert not ms.current_mesh().has_vertex_color()
    assert not ms.current_mesh().vertex_normal_matrix().any()
    out = mf.apply_filter(ms, FILTER_NAME, **CFG, **SURFACE)
    return ms, out


# --- the same core result --------------------------------------------------------------

@pytest.mark.parametrize("run", ["run_faces", "run_loaded"])
def test_same_completed_points_as_open3d_path(run, request, core_result):
    ms, out = request.getfixturevalue(run)[0], request.getfixturevalue(run)[-1]
    layer = ms.mesh(out["completed_mesh_id"])
    assert core_result.n_completed > 0
    assert layer.vertex_matrix().tobytes(order="C") == core_result.points.tobytes()
    completed = layer.vertex_custom_scalar_attribute_array("completed")
    assert np.array_equal(completed, core_result.completed_mask.astype(np.float64))
    assert np.array_equal(layer.vertex_custom_scalar_attribute_array("confidence"),
                          core_result.confidence)
    assert out["points_added"] == core_result.n_completed == int(completed.sum())
    assert out["missing_regions"] == len(core_result.missing_regions) >= 1
    assert out["final_loss"] == core_result.report["fit"]["final_loss"]


# --- the new layer ---------------------------------------------------------------------

def test_new_layer_is_current_and_source_untouched(run_faces):
    ms, before, arrays, out = run_faces
    assert ms.mesh_number() == 3
    assert ms.current_mesh_id() == out["completed_mesh_id"] == 1
    assert out["surface_mesh_id"] == 2
    assert ms.current_mesh().label() == "sphere (CPUN completed)"
    assert ms.mesh(2).label() == "sphere (CPUN surface)"
    # the source layer, faces and all, is exactly as before
    assert snapshot(ms)[2][0] == before[2][0]
    assert ms.mesh(0).face_number() == arrays["faces"].shape[0] > 0
    assert ms.current_mesh().face_number() == 0


def test_originals_bit_identical_with_colours_and_normals(run_faces):
    ms, _, arrays, out = run_faces
    layer = ms.current_mesh()
    n = arrays["vertices"].shape[0]
    assert layer.vertex_number() == n + out["points_added"]
    v = layer.vertex_matrix()
    assert v[:n].tobytes() == arrays["vertices"].tobytes()
    col = layer.vertex_color_matrix()
    assert np.array_equal(np.round(col[:n] * 255), np.round(arrays["colors"] * 255))
    want = np.round(np.r_[CompletionConfig().completed_color, 1.0] * 255)
    assert np.array_equal(np.round(col[n:] * 255), np.tile(want, (out["points_added"], 1)))
    # the source had normals (from its faces): originals keep theirs, completed points get
    # unit normals of the fitted surface, pointing outward
    nrm = layer.vertex_normal_matrix()
    assert nrm[:n].tobytes() == arrays["normals"].tobytes()
    assert np.allclose(np.linalg.norm(nrm[n:], axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", nrm[n:], v[n:]) > 0)
    conf = layer.vertex_custom_scalar_attribute_array("confidence")
    assert np.all(conf[:n] == 1.0) and np.all((conf[n:] >= 0) & (conf[n:] <= 1))
    assert out["normals_from"] == "input"


def test_loaded_cloud_gets_observed_colour_and_file_stem_label(run_loaded):
    ms, out = run_loaded
    layer = ms.current_mesh()
    assert layer.label() == "capped (CPUN completed)" == out["completed_mesh_label"]
    n = out["points_in"]
    col = np.round(layer.vertex_color_matrix() * 255)
    assert np.array_equal(col[:n], np.tile(np.round(np.r_[CompletionConfig().observed_color,
                                                          1.0] * 255), (n, 1)))
    assert "compute_normal_for_point_clouds" in out["normals_from"]


@pytest.mark.parametrize("run", ["run_faces", "run_loaded"])
def test_surface_is_closed_outward_and_on_the_sphere(run, request):
    ms, out = request.getfixturevalue(run)[0], request.getfixturevalue(run)[-1]
    s = ms.mesh(out["surface_mesh_id"])
    v, f = s.vertex_matrix(), s.face_matrix()
    assert f.shape[0] == out["surface_faces"] > 100
    r = np.linalg.norm(v, axis=1)
    assert np.all(np.abs(r - 1.0) < 0.1)          # the unit sphere, hole closed
    # faces wound outward: normals from the winding agree with the radial direction
    fn = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    assert np.mean(np.einsum("ij,ij->i", fn, v[f].mean(axis=1)) > 0) > 0.99
    assert out["poisson_threads"] == 1


def test_ply_keeps_the_scalar_attributes(run_faces, tmp_path):
    ms, _, _, out = run_faces
    layer = ms.current_mesh()
    flags = ms.filter_parameter_values("ply")
    assert {"__ca_vs__completed", "__ca_vs__confidence"} <= set(flags)
    path = tmp_path / "completed.ply"
    ms.save_current_mesh(str(path), binary=True, save_vertex_normal=True,
                         __ca_vs__completed=True, __ca_vs__confidence=True)
    got = read_ply_vertices(path)
    xyz = np.column_stack([got["x"], got["y"], got["z"]])
    assert xyz.tobytes() == layer.vertex_matrix().tobytes(order="C")
    assert np.array_equal(got["completed"], layer.vertex_custom_scalar_attribute_array("completed"))
    assert np.array_equal(got["confidence"],
                          layer.vertex_custom_scalar_attribute_array("confidence"))
    assert int(got["completed"].sum()) == out["points_added"]
    assert got["red"].dtype == np.uint8
    o3d = pytest.importorskip("open3d")
    t = o3d.t.io.read_point_cloud(str(path))
    assert np.array_equal(t.point["completed"].numpy().ravel(), got["completed"])


def test_nothing_missing_gives_a_copy_layer():
    p, _ = shapes.sphere(2000, seed=0)
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=p), "full")
    out = mf.generate_cpun_shape_completion(ms, **CFG)
    assert out["points_added"] == 0 and out["missing_regions"] == 0
    assert out["final_loss"] is None and out["surface_mesh_id"] is None
    layer = ms.current_mesh()
    assert layer.vertex_matrix().tobytes(order="C") == p.tobytes()
    assert not layer.vertex_custom_scalar_attribute_array("completed").any()


# --- errors leave the MeshSet as it was -------------------------------------------------

@pytest.fixture
def small_ms(capped):
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=capped[0]), "a")
    ms.add_mesh(ml.Mesh(vertex_matrix=capped[0][:10]), "ten")
    ms.set_current_mesh(0)
    return ms


@pytest.mark.parametrize("params, error, match", [
    ({"epochz": 5}, mf.FilterParameterError, r"unknown parameter\(s\) \['epochz'\] \(did you "
                                             r"mean epochs\?\); valid: .*'reconstruct_surface'"),
    ({"epochs": 0}, mf.FilterParameterError, r"epochs = 0 is invalid: expected a number in"),
    ({"reconstruct_surface": "yes"}, mf.FilterParameterError, r"reconstruct_surface = 'yes'"),
    ({"network": "mlp"}, o3d_cpun.ConfigError, r"one of 'cpun', 'nn', 'nn-l'"),
])
def test_bad_parameters_raise_and_leave_ms(small_ms, params, error, match):
    before = snapshot(small_ms)
    with pytest.raises(error, match=match):
        mf.generate_cpun_shape_completion(small_ms, **params)
    assert snapshot(small_ms) == before


def test_parameter_errors_are_library_errors():
    assert issubclass(mf.FilterParameterError, o3d_cpun.ConfigError)
    for e in (mf.FilterParameterError, mf.UnknownFilterError, mf.MeshSetError):
        assert issubclass(e, o3d_cpun.CompletionError) and issubclass(e, ValueError)


def test_empty_meshset_raises():
    ms = ml.MeshSet()
    with pytest.raises(mf.MeshSetError, match="the MeshSet has no mesh"):
        mf.generate_cpun_shape_completion(ms, **CFG)
    assert ms.mesh_number() == 0


def test_mesh_without_vertices_raises(small_ms, tmp_path):
    path = tmp_path / "empty.ply"
    path.write_text("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty "
                    "float y\nproperty float z\nend_header\n")
    small_ms.load_new_mesh(str(path))
    before = snapshot(small_ms)
    with pytest.raises(mf.MeshSetError, match=r"'empty.ply' \(id 2\) has no vertices"):
        mf.apply_filter(small_ms, FILTER_NAME, **CFG)
    assert snapshot(small_ms) == before


def test_not_a_meshset_raises(capped):
    with pytest.raises(mf.MeshSetError, match="expected a pymeshlab.MeshSet, got numpy.ndarray"):
        mf.generate_cpun_shape_completion(capped[0])


def test_core_error_leaves_ms(small_ms):
    small_ms.set_current_mesh(1)                      # ten vertices < min_points
    before = snapshot(small_ms)
    with pytest.raises(o3d_cpun.TooFewPointsError, match="min_points=50"):
        mf.generate_cpun_shape_completion(small_ms, **CFG)
    assert snapshot(small_ms) == before


def test_unknown_filter_raises_and_lists_ours(small_ms):
    before = snapshot(small_ms)
    with pytest.raises(mf.UnknownFilterError, match=rf"unknown filter 'generate_cpun'; valid: "
                                                    rf"\['{FILTER_NAME}'\]"):
        mf.apply_filter(small_ms, "generate_cpun")
    with pytest.raises(mf.UnknownFilterError, match="valid"):
        mf.print_filter_parameter_list("nope")
    assert snapshot(small_ms) == before


# --- parameters and discovery ------------------------------------------------------------

def test_parameters_are_the_config_fields_plus_surface_options():
    params = mf.filter_parameters()
    cfg = CompletionConfig()
    names = [f.name for f in dataclasses.fields(CompletionConfig)]
    assert [p.name for p in params] == names + ["reconstruct_surface", "poisson_depth",
                                                "poisson_threads"]
    for p in params[:len(names)]:
        assert p.default == getattr(cfg, p.name) and p.origin == "CompletionConfig"
        assert p.description and "\n" not in p.description
    assert mf.resolve_parameters({}, FILTER_NAME) == (cfg, mf.SurfaceOptions())
    # a whole config passes through its dict form
    c = CompletionConfig(epochs=7, completed_color=(0.0, 1.0, 0.0), layers=(3, 4))
    assert mf.resolve_parameters(c.to_dict(), FILTER_NAME)[0] == c


def test_pymeshlab_value_types():
    cfg, opts = mf.resolve_parameters({
        "density_threshold": ml.PercentageValue(50), "star_tolerance": 12.5,
        "density_scale": ml.PureValue(2.0), "epochs": ml.PureValue(100),
        "completed_color": ml.Color(255, 0, 0), "poisson_depth": ml.PureValue(6),
        "plausible_radius": ml.PureValue(2.0)}, FILTER_NAME)
    assert cfg.density_threshold == 50.0 and cfg.star_tolerance == 12.5
    assert cfg.plausible_radius == 2.0
    assert cfg.density_scale == 2.0 and cfg.epochs == 100 and isinstance(cfg.epochs, int)
    assert cfg.completed_color == (1.0, 0.0, 0.0) and opts.poisson_depth == 6
    with pytest.raises(mf.FilterParameterError, match="epochs is not a percentage"):
        mf.resolve_parameters({"epochs": ml.PercentageValue(10)}, FILTER_NAME)
    with pytest.raises(mf.FilterParameterError, match="density_threshold is a percentage"):
        mf.resolve_parameters({"density_threshold": ml.PureValue(0.35)}, FILTER_NAME)
    with pytest.raises(mf.FilterParameterError, match=r"epochs = PureValue\(2.5\)"):
        mf.resolve_parameters({"epochs": ml.PureValue(2.5)}, FILTER_NAME)
    with pytest.raises(mf.FilterParameterError, match="network is not a number"):
        mf.resolve_parameters({"network": ml.PureValue(1)}, FILTER_NAME)


def test_filter_list_and_printed_parameters(capfd):
    assert mf.filter_list() == [FILTER_NAME]
    mf.print_filter_parameter_list(FILTER_NAME)
    text = capfd.readouterr().out
    assert text.startswith(f"{FILTER_NAME} filter - list of parameter names:")
    for p in mf.filter_parameters():
        assert f"\t{p.name} : {p.type} = {p.default!r}\n\t\t{p.description}" in text
    assert "\tdensity_threshold : float = 35.0\n" in text
    # pymeshlab's own filters are answered by pymeshlab (which prints from C++)
    mf.print_filter_parameter_list("generate_surface_reconstruction_screened_poisson")
    assert "depth : int = 8" in capfd.readouterr().out


def test_apply_filter_hands_pymeshlab_filters_to_pymeshlab(small_ms):
    assert not small_ms.current_mesh().vertex_normal_matrix().any()
    mf.apply_filter(small_ms, "compute_normal_for_point_clouds", k=8)
    assert small_ms.current_mesh().vertex_normal_matrix().any()


def test_labels_and_threads():
    assert mf.completed_layer_label("bunny.ply") == "bunny (CPUN completed)"
    assert mf.completed_layer_label("scan.v2") == "scan.v2 (CPUN completed)"
    assert mf.surface_layer_label("bottle.OBJ") == "bottle (CPUN surface)"
    assert mf.completed_layer_label("", 4) == "mesh 4 (CPUN completed)"
    assert 1 <= mf.poisson_threads(0) <= 2 and mf.poisson_threads(3) == 3


def test_docs_list_the_parameters():
    doc = (ROOT / "docs" / "MESHLAB.md").read_text()
    assert mf.format_filter_parameter_list(FILTER_NAME) in doc, (
        "docs/MESHLAB.md is out of date: paste the output of `python -m meshlab_filter`")


def test_adding_layers_is_all_or_nothing(small_ms, capped):
    """A failure while adding the layers (here a wrong-length attribute) removes them."""
    from meshlab_filter.filter import _add_layers
    before = snapshot(small_ms)
    good = (ml.Mesh(vertex_matrix=capped[0]), "good", {"completed": np.zeros(len(capped[0]))})
    bad = (ml.Mesh(vertex_matrix=capped[0]), "bad", {"completed": np.zeros(3)})
    with pytest.raises(ml.PyMeshLabException):
        _add_layers(small_ms, [good, bad])
    assert snapshot(small_ms) == before


def test_normals_for_poisson_get_one_global_sign():
    from meshlab_filter.filter import _orient_outward
    p, n = shapes.sphere(500, seed=2)
    centre = np.zeros(3)
    assert np.array_equal(_orient_outward(p, -n, centre), n)       # all inward: negated
    mixed = n.copy()
    mixed[:100] *= -1                                              # mostly outward: kept
    assert np.array_equal(_orient_outward(p, mixed, centre), mixed)
