"""benchmarks/hole_surfaces.py: the generated solids, a case and the per-class summary
(robosuite's objects are fetched by the benchmark itself, never by the tests)."""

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
