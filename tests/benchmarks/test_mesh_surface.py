"""benchmarks/mesh_surface.py: the bottle's first box at 2,000 points and depth 6, the mesh
of the completed cloud against Open3D Poisson of the incomplete one (skipped without
../shared/data/scans)."""

import json

import numpy as np
import pytest

from benchmarks import mesh_surface

from .conftest import tiny_set


def test_mesh_surface_scores_both_meshes_in_the_removed_box(scans, tmp_path, capsys):
    pytest.importorskip("open3d")
    path = tmp_path / "mesh.json"
    assert mesh_surface.main(["--boxes", "bottle:0", "--points", "2000", "--depth", "6",
                              *tiny_set(), "--json", str(path)]) == 0
    out = json.loads(path.read_text())
    assert "cores available" in out["machine"] and out["depth"] == 6
    (row,) = out["rows"]
    assert (row["object"], row["box"]) == ("bottle", 0) and 0.05 < row["removed_fraction"] < 0.25
    assert list(row["methods"]) == ["cpun-mesh", "o3d-poisson"]
    for m in row["methods"].values():
        assert m["seconds"] > 0 and m["vertices"] > 0 and m["completeness_rel"] > 0
        assert m["vertices_in_box"] == 0 or 0 < m["accuracy_rel"] < 0.5
    ours = row["methods"]["cpun-mesh"]
    assert ours["points_added"] > 0 and 0 <= ours["completion_seconds"] < ours["seconds"]
    printed = capsys.readouterr().out
    assert "| bottle | 0 | 14.4 % | cpun-mesh |" in printed and "| mean | 1 boxes |" in printed
    assert printed.count("machine: ") == 2 and "cores available" in printed


def test_surface_scores_measure_both_ways_in_units_of_the_diagonal():
    truth = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    case = {"box": (np.array([-0.5, -1.0, -1.0]), np.array([1.5, 1.0, 1.0])),
            "truth": truth, "diag": 2.0}
    v = np.array([[0.0, 0.1, 0.0], [5.0, 0.0, 0.0]])       # one inside the box, one not
    got = mesh_surface.surface_scores(v, case)
    assert got["vertices_in_box"] == 1 and got["vertices"] == 2
    assert got["accuracy_rel"] == pytest.approx(0.1 / 2)
    assert got["completeness_rel"] == pytest.approx((0.1 + np.hypot(1.0, 0.1)) / 2 / 2)
    assert mesh_surface.surface_scores(v[1:], case)["accuracy_rel"] is None


def test_boxes_are_named_object_colon_index():
    assert mesh_surface.parse_box("bunny:2") == ("bunny", 2)
    assert mesh_surface.parse_box("bottle:h1") == ("bottle", "h1")
    with pytest.raises(ValueError, match="bottle:0"):
        mesh_surface.parse_box("bottle:9")
    with pytest.raises(SystemExit):
        mesh_surface.main(["--boxes", "teapot:0"])


def test_mesh_surface_says_it_skipped_without_the_scans(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(mesh_surface, "SCANS", tmp_path / "absent")
    assert mesh_surface.main(["--boxes", "bottle:0"]) == 0
    assert capsys.readouterr().out.startswith("skipped:")
