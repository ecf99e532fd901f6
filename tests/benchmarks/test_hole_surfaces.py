"""benchmarks/hole_surfaces.py: the generated solids, a case and the per-class summary
(robosuite's objects are fetched by the benchmark itself, never by the tests)."""

import json

import numpy as np
import pytest

from benchmarks import hole_surfaces as hs
from benchmarks.real_scans import mesh_area


@pytest.mark.parametrize("name,area", [("box", 2 * (0.55 + 0.3 + 0.165)),
                                       ("l-block", 2 * 0.64 + 4.0 * 0.35),
                                       ("capped-cylinder", None),
                                       ("chamfered-box", None)])
def test_the_generated_solids_are_closed_meshes_of_the_stated_size(name, area):
    v, t = hs.generated_mesh(name)
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert np.all(counts == 2)                              # every edge between two faces
    if area is not None:
        assert mesh_area(v, t) == pytest.approx(area, rel=1e-9)
    if name == "capped-cylinder":
        assert mesh_area(v, t) == pytest.approx(2 * np.pi * 0.25 * (0.9 + 0.25), rel=2e-3)


def test_a_case_scores_both_surfaces_and_the_summary_groups_by_class(capsys):
    quick = dict(epochs=30, restarts=2, max_fit_points=300)
    row = hs.run_case("box", "corner", ["select", "radial"], 0, 6000, quick)
    assert row["class"] == "box" and 0 < row["removed_fraction"] < 0.3
    for m in ("select", "radial"):
        assert 0 <= row["methods"][m]["fscore"] <= 1
    assert set(row["methods"]["radial"]["surfaces"]) == {"radial"}
    text = hs.summary([row], ["select", "radial"])
    assert "| box | 1 |" in text and "| all | 1 |" in text and "select / radial" in text
    assert "box " in capsys.readouterr().out


def test_merge_joins_the_methods_of_two_runs_per_case(tmp_path, capsys):
    def row(obj, methods):
        return {"object": obj, "class": "box", "cut": "side", "seed": 0,
                "removed_fraction": 0.1,
                "methods": {m: {"fscore": f, "seconds": 1.0} for m, f in methods.items()}}
    a, b = tmp_path / "a.json", tmp_path / "b.json"
    a.write_text(json.dumps({"rows": [row("box", {"select": 0.9, "radial": 0.5}),
                                      row("cube", {"select": 0.7, "radial": 0.7})]}))
    b.write_text(json.dumps({"rows": [row("box", {"o3d-poisson-9": 0.2})]}))
    rows, methods = hs.merge_runs([a, b])
    assert methods == ["select", "radial", "o3d-poisson-9"] and len(rows) == 1
    assert "cube/side/0: left out, no o3d-poisson-9" in capsys.readouterr().out
    assert hs.main(["--merge", str(a), str(b)]) == 0
    assert "| box | 1 | 0.900 | 0.500 | 0.200 |" in capsys.readouterr().out
    # the last file's measures of a method win
    c = tmp_path / "c.json"
    c.write_text(json.dumps({"rows": [row("box", {"select": 0.8})]}))
    rows, _ = hs.merge_runs([a, b, c])
    assert rows[0]["methods"]["select"]["fscore"] == 0.8
