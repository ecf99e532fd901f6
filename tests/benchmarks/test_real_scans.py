"""benchmarks/real_scans.py: the bottle's first box at 2,000 points, the CPUN against
Open3D Poisson depth 8 (skipped without ../shared/data/scans)."""

import json

import numpy as np
import pytest

from benchmarks import real_scans

from .conftest import tiny_set


def test_real_scans_scores_the_cpun_and_poisson_on_the_same_cloud(scans, tmp_path, capsys):
    pytest.importorskip("open3d")
    path = tmp_path / "rs.json"
    assert real_scans.main(["--objects", "bottle", "--boxes", "0", "--methods", "cpun",
                            "o3d-poisson-8", "--points", "2000", *tiny_set(),
                            "--json", str(path)]) == 0
    (row,) = json.loads(path.read_text())["rows"]
    assert (row["object"], row["box"]) == ("bottle", 0) and 0.05 < row["removed_fraction"] < 0.25
    assert row["points_in"] == round(2000 * (1 - row["removed_fraction"]))
    assert list(row["methods"]) == ["cpun", "o3d-poisson-8"]
    for m in row["methods"].values():
        assert m["seconds"] > 0 and 0 <= m["fscore"] <= 1 and m["accuracy_rel"] >= 0
    assert 0 <= row["methods"]["cpun"]["found"] <= 1     # the radial models' detection
    printed = capsys.readouterr().out
    assert "| bottle | 0 |" in printed and "o3d-poisson-8" in printed
    # the mean F per object class: the bottle is a surface of revolution
    assert row["class"] == "revolution"
    f = row["methods"]["cpun"]["fscore"]
    assert f"| revolution | 1 | {f:.3f} |" in printed and f"| all | 1 | {f:.3f} |" in printed


def test_real_scans_says_it_skipped_without_the_scans(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(real_scans, "SCANS", tmp_path / "absent")
    assert real_scans.main(["--objects", "bottle"]) == 0
    assert capsys.readouterr().out.startswith("skipped:")


def test_surface_in_box_samples_the_mesh_inside_the_box_at_the_density():
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.0]])
    t = np.array([[0, 1, 2], [0, 2, 3]])
    assert real_scans.mesh_area(v, t) == pytest.approx(1.0)
    box = (np.array([0.0, 0.0, -1.0]), np.array([0.5, 1.0, 1.0]))
    p = real_scans.surface_in_box(v, t, box, density=4000, seed=0)
    assert real_scans.in_box(p, box).all() and 1800 < p.shape[0] < 2200   # half the square
    assert real_scans.surface_in_box(v, t[:0], box, 4000, 0).shape == (0, 3)
