"""benchmarks/single_view.py: one view of the generated ellipsoid at 2,000 visible points,
the CPUN with the viewpoint, without it and Open3D Poisson depth 9, scored against the
hidden side."""

import json

import numpy as np
import pytest

from benchmarks import single_view

from .conftest import tiny_set


def test_single_view_scores_every_method_on_the_hidden_side(tmp_path, capsys):
    pytest.importorskip("open3d")
    path = tmp_path / "sv.json"
    assert single_view.main(["--objects", "ellipsoid", "--views", "1", "--methods", "cpun",
                             "cpun-centroid", "o3d-poisson-9", "--points", "2000",
                             "--truth", "20000", *tiny_set(), "--json", str(path)]) == 0
    out = json.loads(path.read_text())
    (row,) = out["rows"]
    assert (row["object"], row["view"], row["azimuth"]) == ("ellipsoid", 1, 120.0)
    assert row["visible_points"] == 2000 and 0.4 < row["hidden_share"] < 0.8
    assert list(row["methods"]) == ["cpun", "cpun-centroid", "o3d-poisson-9"]
    for m in row["methods"].values():
        assert m["seconds"] > 0 and 0 <= m["fscore"] <= 1 and m["accuracy_rel"] >= 0
    cpun = row["methods"]["cpun"]
    assert isinstance(cpun["low_confidence"], bool)
    # the estimate lies nearer the ellipsoid's centre than the visible side's mean
    assert cpun["centre_error_rel"] < row["methods"]["cpun-centroid"]["centre_error_rel"]
    printed = capsys.readouterr().out
    assert "| ellipsoid | 1 |" in printed and "mean F cpun:" in printed
    assert "machine:" in printed and out["machine"]


def test_the_hidden_truth_is_what_the_camera_cannot_see():
    pytest.importorskip("open3d")
    mesh = single_view.generated_mesh("ellipsoid")
    cam = single_view.camera(mesh, 0.0, elevation=0.0)
    case = single_view.render(mesh, cam, 3000, 20000)
    # a convex body: a point is seen when its outward normal faces the camera
    axes2 = np.array([0.6, 0.4, 0.3]) ** 2
    tilt = single_view.TILTS["ellipsoid"]

    def faces(p):                         # the ellipsoid's normal, in its own axes
        return np.einsum("ij,ij->i", (p @ tilt) / axes2, (cam["eye"] - p) @ tilt) > 0
    assert faces(case["visible"]).mean() > 0.99
    assert (~faces(case["hidden"])).mean() > 0.99
    assert case["truth_all"].shape[0] == 20000 and case["visible"].shape[0] == 3000
    # the extrinsic maps the camera centre to the origin, looking along +z at the middle
    ext = cam["extrinsic"]
    assert np.allclose(-ext[:3, :3].T @ ext[:3, 3], cam["eye"])
    assert (ext[:3, :3] @ (np.zeros(3) - cam["eye"]))[2] > 0


def test_single_view_skips_the_scans_without_them(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(single_view, "SCANS", tmp_path / "absent")
    assert single_view.main(["--objects", "bottle"]) == 0
    assert "skipped bottle" in capsys.readouterr().out
