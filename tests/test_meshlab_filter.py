"""The PyMeshLab filter: same core result as the Open3D path, layers, vertex quality,
selection, colours, the main / expert parameter split, errors."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import o3d_cpun
from o3d_cpun import CompletionConfig
from o3d_cpun.adapter.colors import COMPLETED_COLOR, OBSERVED_COLOR
from o3d_cpun.config import config_fields
from o3d_cpun.core.evaluation import shapes

ml = pytest.importorskip("pymeshlab", reason="the filter tests need pymeshlab (extra 'meshlab')")
import meshlab_filter as mf  # noqa: E402
from meshlab_filter import FILTER_NAME  # noqa: E402
from meshlab_filter.__main__ import main as cli_main  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: Small and fast; strict mode checks the core's invariants on every run.
CFG = dict(epochs=30, restarts=1, max_fit_points=300, strict=True)
SURFACE = dict(reconstruct_surface=True, poisson_depth=5, poisson_threads=1)
#: Colours other than the defaults, for the run that passes its own.
GREEN = ml.Color(0, 200, 50)
DARK = (0.2, 0.4, 0.6)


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
                       m.vertex_color_matrix().tobytes(), m.vertex_normal_matrix().tobytes(),
                       m.vertex_scalar_array().tobytes(), m.vertex_selection_array().tobytes()))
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


def rgb255(colors) -> np.ndarray:
    return np.round(np.asarray(colors, dtype=np.float64)[..., :3] * 255)


def hull_faces(pts: np.ndarray) -> np.ndarray:
    """Faces of the convex hull of ``pts``, every triangle wound outward."""
    from scipy.spatial import ConvexHull
    hull = ConvexHull(pts)
    faces = hull.simplices.astype(np.int32)
    v = pts[faces]
    inward = np.einsum("ij,ij->i", np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]),
                       hull.equations[:, :3]) < 0
    faces[inward] = faces[inward][:, ::-1]
    return faces


@pytest.fixture(scope="module")
def capped():
    """A unit sphere (1500 points) with a 35-degree cap removed: (observed, normals)."""
    p, n = shapes.sphere(1500, seed=3)
    cut = shapes.cut_cap(p, [0.8, 0.5, 0.3], np.radians(35))
    return np.ascontiguousarray(p[~cut]), np.ascontiguousarray(n[~cut])


@pytest.fixture(scope="module")
def core_result(capped):
    """The same cloud through the Open3D adapter's array path."""
    return o3d_cpun.complete(capped[0], CompletionConfig(**CFG))


@pytest.fixture(scope="module")
def run_faces(capped):
    """Source: an array-built mesh with faces (so per-vertex normals) and 8-bit colours,
    filtered with the surface and the default colours. Returns (ms, source snapshot,
    source arrays, output)."""
    pts, _ = capped
    rng = np.random.default_rng(1)
    colors = np.column_stack([rng.integers(0, 256, (len(pts), 3)) / 255.0,
                              np.full(len(pts), 200 / 255.0)])
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=pts, face_matrix=hull_faces(pts), v_color_matrix=colors),
                "sphere")
    src = ms.current_mesh()
    before = snapshot(ms)
    arrays = {"vertices": src.vertex_matrix(), "faces": src.face_matrix(),
              "colors": src.vertex_color_matrix(), "normals": src.vertex_normal_matrix()}
    out = mf.generate_cpun_shape_completion(ms, **CFG, **SURFACE)
    return ms, before, arrays, out


@pytest.fixture(scope="module")
def run_loaded(capped, tmp_path_factory):
    """Source: a point cloud loaded from a PLY without colours or normals, through
    ``apply_filter``, with the surface and colours of its own. Returns (ms, output)."""
    path = tmp_path_factory.mktemp("ml") / "capped.ply"
    w = ml.MeshSet()
    w.add_mesh(ml.Mesh(vertex_matrix=capped[0]), "capped")
    w.save_current_mesh(str(path), save_vertex_color=False, save_vertex_normal=False)
    ms = ml.MeshSet()
    ms.load_new_mesh(str(path))
    assert not ms.current_mesh().has_vertex_color()
    assert not ms.current_mesh().vertex_normal_matrix().any()
    out = mf.apply_filter(ms, FILTER_NAME, completed_color=GREEN, observed_color=DARK,
                          **CFG, **SURFACE)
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
    assert np.array_equal(layer.vertex_custom_scalar_attribute_array("estimated_error"),
                          core_result.estimated_error)
    assert np.array_equal(layer.vertex_custom_scalar_attribute_array("confidence"),
                          core_result.confidence)
    assert out["points_added"] == core_result.n_completed == int(completed.sum())
    assert out["missing_regions"] == len(core_result.missing_regions) >= 1
    assert out["final_loss"] == core_result.report["fit"]["final_loss"]


# --- the layers ------------------------------------------------------------------------

def test_mesh_input_keeps_its_faces_in_its_own_layer(run_faces):
    ms, before, arrays, out = run_faces
    assert ms.mesh_number() == 3
    assert ms.current_mesh_id() == out["completed_mesh_id"] == 1
    assert out["surface_mesh_id"] == 2
    assert ms.current_mesh().label() == "sphere (CPUN completed)"
    assert ms.mesh(2).label() == "sphere (CPUN surface)"
    # the source layer, faces and all, is exactly as before; the completed one is a cloud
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
    # the source had normals (from its faces): originals keep theirs, completed points get
    # unit normals of the fitted surface, pointing outward
    nrm = layer.vertex_normal_matrix()
    assert nrm[:n].tobytes() == arrays["normals"].tobytes()
    assert np.allclose(np.linalg.norm(nrm[n:], axis=1), 1.0)
    assert np.all(np.einsum("ij,ij->i", nrm[n:], v[n:]) > 0)
    assert out["normals_from"] == "input"


def test_nothing_missing_gives_a_copy_layer():
    p, _ = shapes.sphere(1500, seed=0)
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=p), "full")
    out = mf.generate_cpun_shape_completion(ms, **CFG)
    assert out["points_added"] == 0 and out["missing_regions"] == 0
    assert out["final_loss"] is None and out["surface_mesh_id"] is None
    layer = ms.current_mesh()
    assert layer.vertex_matrix().tobytes(order="C") == p.tobytes()
    assert not layer.vertex_custom_scalar_attribute_array("completed").any()
    assert np.all(layer.vertex_scalar_array() == 1.0)


# --- colours are filter arguments ------------------------------------------------------

def test_completed_points_get_the_default_completed_color(run_faces):
    ms, _, arrays, out = run_faces
    n = arrays["vertices"].shape[0]
    col = ms.current_mesh().vertex_color_matrix()
    want = np.tile(rgb255(COMPLETED_COLOR), (out["points_added"], 1))
    assert np.array_equal(rgb255(col[n:]), want)
    assert np.all(col[n:, 3] == 1.0)


def test_colours_given_to_the_filter_colour_the_layer(run_loaded):
    ms, out = run_loaded
    layer = ms.current_mesh()
    n, m = out["points_in"], out["points_added"]
    col = rgb255(layer.vertex_color_matrix())
    assert np.array_equal(col[:n], np.tile(rgb255(DARK), (n, 1)))
    assert np.array_equal(col[n:], np.tile([0, 200, 50], (m, 1)))


def test_colours_are_filter_options_not_completion_settings():
    assert not {"completed_color", "observed_color"} & {f.name for f in config_fields()}
    cfg, opts = mf.resolve_parameters({"completed_color": (0, 1, 0)}, FILTER_NAME)
    assert cfg == CompletionConfig() and opts.completed_color == (0.0, 1.0, 0.0)
    assert mf.FilterOptions().completed_color == COMPLETED_COLOR
    assert mf.FilterOptions().observed_color == OBSERVED_COLOR
    with pytest.raises(mf.FilterParameterError, match=r"observed_color must be three numbers "
                                                      r"in \[0, 1\] .*got \(1, 2, 0\)"):
        mf.resolve_parameters({"observed_color": (1, 2, 0)}, FILTER_NAME)


# --- the confidence is vertex quality ---------------------------------------------------

@pytest.mark.parametrize("run", ["run_faces", "run_loaded"])
def test_confidence_is_vertex_quality(run, request):
    ms, out = request.getfixturevalue(run)[0], request.getfixturevalue(run)[-1]
    layer = ms.mesh(out["completed_mesh_id"])
    q = layer.vertex_scalar_array()
    n = out["points_in"]
    assert np.array_equal(q, layer.vertex_custom_scalar_attribute_array("confidence"))
    assert np.all(q[:n] == 1.0)
    assert np.all((q[n:] >= 0) & (q[n:] < 1.0)) and q[n:].size == out["points_added"]


def test_select_and_colour_by_quality_work_on_the_confidence(capped):
    # its own run: the quality filters change the layer (a copy into another MeshSet would
    # not do: pymeshlab crashes filtering a copied layer that has custom attributes)
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=capped[0]), "capped")
    n = len(capped[0])
    out = mf.generate_cpun_shape_completion(ms, **CFG)
    q = ms.current_mesh().vertex_scalar_array()
    cut = float(np.median(q[n:]))
    ms.compute_selection_by_condition_per_vertex(condselect=f"q < {cut!r}")
    sel = ms.current_mesh().vertex_selection_array()
    assert np.array_equal(sel, q < cut) and 0 < sel.sum() < out["points_added"]
    top = float(np.quantile(q[n:], 0.75))
    ms.compute_selection_by_scalar_per_vertex(minq=0.0, maxq=top)
    assert ms.current_mesh().selected_vertex_number() == int(np.sum(q <= top))
    assert top < 1.0 and not ms.current_mesh().vertex_selection_array()[:n].any()
    ms.compute_color_from_scalar_per_vertex(minval=0.0, maxval=1.0)
    col = ms.current_mesh().vertex_color_matrix()
    assert np.all(col[:n] == col[0])            # every original at the top of the ramp
    assert not np.any(np.all(col[n:][q[n:] < 0.9] == col[0], axis=1))


def test_ply_keeps_quality_and_scalar_attributes(run_faces, tmp_path):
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
    assert np.array_equal(got["quality"], got["confidence"])
    assert int(got["completed"].sum()) == out["points_added"]
    assert got["red"].dtype == np.uint8
    o3d = pytest.importorskip("open3d")
    t = o3d.t.io.read_point_cloud(str(path))
    assert np.array_equal(t.point["completed"].numpy().ravel(), got["completed"])


# --- the surface -------------------------------------------------------------------------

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


def test_loaded_cloud_gets_poisson_normals_and_file_stem_label(run_loaded):
    ms, out = run_loaded
    assert ms.current_mesh().label() == "capped (CPUN completed)" == out["completed_mesh_label"]
    assert "compute_normal_for_point_clouds" in out["normals_from"]


# --- selected=True -----------------------------------------------------------------------

#: Two 30-degree caps cut from opposite sides of the sphere.
CAP_A, CAP_B = np.array([1.0, 0.0, 0.0]), np.array([-1.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def two_holes():
    p, _ = shapes.sphere(2000, seed=5)
    cut = shapes.cut_cap(p, CAP_A, np.radians(30)) | shapes.cut_cap(p, CAP_B, np.radians(30))
    return np.ascontiguousarray(p[~cut])


def _selected_ms(points: np.ndarray, condition: str | None):
    ms = ml.MeshSet()
    ms.add_mesh(ml.Mesh(vertex_matrix=points), "two holes")
    if condition:
        ms.compute_selection_by_condition_per_vertex(condselect=condition)
    return ms


def test_selected_completes_only_holes_meeting_the_selection(two_holes):
    ms = _selected_ms(two_holes, "x > 0.7")     # the rim of cap A only
    mask = ms.current_mesh().vertex_selection_array().copy()
    assert 0 < mask.sum() < 0.2 * len(two_holes)
    out = mf.generate_cpun_shape_completion(ms, selected=True, **CFG)
    layer = ms.current_mesh()
    added = layer.vertex_matrix()[len(two_holes):]
    assert out["points_added"] == len(added) > 0
    assert np.all(added @ CAP_A > 0.5)          # every new point is in cap A's hole
    # the filter hands the selection to the core as a mask over the input points
    res = o3d_cpun.complete_points(two_holes, CompletionConfig(**CFG), region=mask)
    assert layer.vertex_matrix().tobytes(order="C") == res.points.tobytes()
    both = o3d_cpun.complete_points(two_holes, CompletionConfig(**CFG))
    assert np.any(both.completed_points @ CAP_B > 0.5)   # without it, cap B is filled too


def test_selected_with_nothing_selected_raises_and_leaves_ms(two_holes):
    ms = _selected_ms(two_holes, None)
    before = snapshot(ms)
    with pytest.raises(mf.MeshSetError, match=r"selected=True but the current mesh 'two "
                                              r"holes' \(id 0\) has no selected vertices"):
        mf.generate_cpun_shape_completion(ms, selected=True, **CFG)
    assert snapshot(ms) == before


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
    ({"selected": 1}, mf.FilterParameterError, r"selected = 1 is invalid: expected True or"),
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


def test_adding_layers_is_all_or_nothing(small_ms, capped):
    """A failure while adding the layers (here a wrong-length attribute) removes them."""
    from meshlab_filter.filter import _add_layers
    before = snapshot(small_ms)
    good = (ml.Mesh(vertex_matrix=capped[0]), "good", {"completed": np.zeros(len(capped[0]))})
    bad = (ml.Mesh(vertex_matrix=capped[0]), "bad", {"completed": np.zeros(3)})
    with pytest.raises(ml.PyMeshLabException):
        _add_layers(small_ms, [good, bad])
    assert snapshot(small_ms) == before


# --- parameters: the main / expert split -------------------------------------------------

OWN_MAIN = ["preset", "selected", "completed_color", "observed_color", "reconstruct_surface",
            "poisson_depth"]
OWN_EXPERT = ["poisson_threads"]


def _listed(text: str) -> list[str]:
    return re.findall(r"^\t(\w+) : ", text, flags=re.M)


def test_parameters_are_the_config_fields_main_first_then_expert():
    main = [f.name for f in config_fields("main")] + OWN_MAIN
    expert = [f.name for f in config_fields("expert")] + OWN_EXPERT
    assert [p.name for p in mf.filter_parameters()] == main + expert
    assert [p.name for p in mf.filter_parameters("main")] == main
    assert [p.name for p in mf.filter_parameters("expert")] == expert
    cfg = CompletionConfig()
    for p in mf.filter_parameters():
        if p.origin == "CompletionConfig":
            assert p.default == getattr(cfg, p.name)
    assert mf.resolve_parameters({}, FILTER_NAME) == (cfg, mf.FilterOptions())
    # a whole config passes through its dict form
    c = CompletionConfig(epochs=7, layers=(3, 4), max_fit_points=500)
    assert mf.resolve_parameters(c.to_dict(), FILTER_NAME)[0] == c
    with pytest.raises(mf.FilterParameterError, match="group must be None or one of"):
        mf.filter_parameters("advanced")


def test_parameter_list_shows_main_by_default_and_expert_under_its_own_heading():
    main = [p.name for p in mf.filter_parameters("main")]
    expert = [p.name for p in mf.filter_parameters("expert")]
    short = mf.format_filter_parameter_list(FILTER_NAME)
    assert short.startswith(f"{FILTER_NAME} filter - list of parameter names:")
    assert _listed(short) == main
    assert f"{len(expert)} expert parameters: print_filter_parameter_list" in short
    full = mf.format_filter_parameter_list(FILTER_NAME, expert=True)
    head, tail = full.split(f"{FILTER_NAME} filter - expert parameters:\n")
    assert _listed(head) == main and _listed(tail) == expert


def test_parameter_descriptions_are_one_line_without_history():
    full = mf.format_filter_parameter_list(FILTER_NAME, expert=True)
    for p in mf.filter_parameters():
        assert f"\t{p.name} : {p.type} = {p.shown_default}\n\t\t{p.description}" in full
        assert "\n" not in p.description and len(p.description) < 220, p.name
    assert not re.search(r"[Ss]ession|[Ii]ssue|BENCHMARKS|\buntil\b|\bsince\b|\b20\d\d-\d\d", full)
    assert len(full) < 8000 and len(mf.format_filter_parameter_list(FILTER_NAME)) < 4500


def test_command_line_prints_main_parameters_and_with_all_the_expert_ones(capsys):
    assert cli_main([]) == 0
    assert capsys.readouterr().out.split() == [FILTER_NAME]
    assert cli_main(["--params"]) == 0
    assert capsys.readouterr().out.strip() == mf.format_filter_parameter_list(FILTER_NAME)
    assert cli_main(["--params", "--all"]) == 0
    assert (capsys.readouterr().out.strip()
            == mf.format_filter_parameter_list(FILTER_NAME, expert=True))


def test_printed_parameters_match_pymeshlab_layout(capfd):
    assert mf.filter_list() == [FILTER_NAME]
    mf.print_filter_parameter_list(FILTER_NAME)
    text = capfd.readouterr().out
    assert text.rstrip("\n") == mf.format_filter_parameter_list(FILTER_NAME)
    assert "\tdensity_threshold : PercentageValue = 35%\n" in text
    assert "\tepochs : int = 50\n" in text
    # pymeshlab's own filters are answered by pymeshlab (which prints from C++)
    mf.print_filter_parameter_list("generate_surface_reconstruction_screened_poisson")
    assert "depth : int = 8" in capfd.readouterr().out


def test_percentages_take_percentage_value_or_a_plain_number():
    percent = [p.name for p in mf.filter_parameters() if p.type == "PercentageValue"]
    assert {"density_threshold", "star_tolerance", "recenter_min_missing"} <= set(percent)
    for name in percent:
        a = mf.resolve_parameters({name: ml.PercentageValue(20)}, FILTER_NAME)[0]
        assert a == mf.resolve_parameters({name: 20}, FILTER_NAME)[0]
        assert getattr(a, name) == 20.0
    with pytest.raises(mf.FilterParameterError, match="density_threshold is a percentage with "
                                                      "no absolute counterpart"):
        mf.resolve_parameters({"density_threshold": ml.PureValue(0.35)}, FILTER_NAME)
    with pytest.raises(mf.FilterParameterError, match="epochs is not a percentage"):
        mf.resolve_parameters({"epochs": ml.PercentageValue(10)}, FILTER_NAME)


def test_numbers_take_pure_value_and_colours_take_color():
    cfg, opts = mf.resolve_parameters({
        "density_scale": ml.PureValue(2.0), "epochs": ml.PureValue(100),
        "plausible_radius": ml.PureValue(2.0), "poisson_depth": ml.PureValue(6),
        "completed_color": ml.Color(255, 0, 0)}, FILTER_NAME)
    assert cfg.density_scale == 2.0 and cfg.plausible_radius == 2.0
    assert cfg.epochs == 100 and isinstance(cfg.epochs, int)
    assert opts.poisson_depth == 6 and opts.completed_color == (1.0, 0.0, 0.0)
    with pytest.raises(mf.FilterParameterError, match=r"epochs = PureValue\(2.5\)"):
        mf.resolve_parameters({"epochs": ml.PureValue(2.5)}, FILTER_NAME)
    with pytest.raises(mf.FilterParameterError, match="network is not a number"):
        mf.resolve_parameters({"network": ml.PureValue(1)}, FILTER_NAME)
    with pytest.raises(mf.FilterParameterError, match="seed is not a colour"):
        mf.resolve_parameters({"seed": ml.Color(1, 2, 3)}, FILTER_NAME)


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


def test_normals_for_poisson_get_one_global_sign():
    from meshlab_filter.filter import _orient_outward
    p, n = shapes.sphere(500, seed=2)
    centre = np.zeros(3)
    assert np.array_equal(_orient_outward(p, -n, centre), n)       # all inward: negated
    mixed = n.copy()
    mixed[:100] *= -1                                              # mostly outward: kept
    assert np.array_equal(_orient_outward(p, mixed, centre), mixed)


# --- the documentation -------------------------------------------------------------------

def test_docs_list_the_parameters_as_the_code_does():
    doc = (ROOT / "docs" / "MESHLAB.md").read_text()
    assert mf.format_filter_parameter_list(FILTER_NAME) in doc, (
        "docs/MESHLAB.md is out of date: paste the output of `python -m meshlab_filter "
        "--params`")
    expert = doc.split("- **expert**", 1)[1].split("\n\n", 1)[0]
    missing = [p.name for p in mf.filter_parameters("expert") if f"`{p.name}`" not in expert]
    assert not missing, f"docs/MESHLAB.md's expert group lacks {missing}"


def test_docs_are_short_and_without_history():
    doc = (ROOT / "docs" / "MESHLAB.md").read_text()
    assert len(doc.encode()) < 10_000
    assert not re.search(r"[Ss]ession \d|[Ii]ssue #?\d|#\d{2,}|\b20\d\d-\d\d-\d\d\b", doc)
    for word in ("selected=True", "vertex quality", "PercentageValue", "expert", "faces"):
        assert word in doc


def test_the_filter_takes_a_preset_and_given_settings_win():
    from o3d_cpun.presets import PRESETS
    from meshlab_filter.parameters import resolve_parameters
    cfg, opts = resolve_parameters({"preset": "fast", "epochs": 7}, FILTER_NAME)
    assert opts.preset == "fast" and cfg.epochs == 7
    assert cfg.restarts == PRESETS["fast"]["restarts"]
    assert resolve_parameters({}, FILTER_NAME)[0].epochs == 50      # no preset: defaults
    with pytest.raises(mf.FilterParameterError, match="preset"):
        resolve_parameters({"preset": "turbo"}, FILTER_NAME)
