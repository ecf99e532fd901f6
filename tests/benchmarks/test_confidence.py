"""benchmarks/confidence.py on a generated sphere with a cap removed, and its own measure
(the true error)."""

import json

import numpy as np
import pytest

from benchmarks import confidence
from benchmarks.confidence import generated_case, true_error

from .conftest import tiny_set


def test_confidence_scores_each_holes_estimate_against_its_measured_error(tmp_path, monkeypatch,
                                                                          capsys):
    """One case, one seed: the ratio printed is the estimated over the measured median, the
    summary counts it, and --plot draws the calibration figure from the run's JSON."""
    small = generated_case

    monkeypatch.setattr(confidence, "generated_case", lambda name: small(name, n=3000))
    js = tmp_path / "conf.json"
    out = confidence.main(["--cases", "sphere", *tiny_set(restarts=2), "--json", str(js)])
    assert json.loads(js.read_text()) == json.loads(json.dumps(out))
    m = out["cases"]["sphere"]["0"]
    assert m["points"] >= 3 and 0 < m["mean_confidence"] <= 1
    assert m["ratio"] == pytest.approx(m["estimated_median_rel"] / m["measured_median_rel"])
    assert min(m["estimated_median_rel"], m["measured_median_rel"]) >= confidence.RESOLUTION
    assert sum(m["bin_points"]) == m["points"]
    assert sum(m["bin_within"]) == pytest.approx(m["share_within_1pct"] * m["points"])
    summ = out["summary"]["0"]
    assert summ["holes"] == 1 and summ["within_2x"] == int(confidence.within_2x(m))
    printed = capsys.readouterr().out
    assert f"| sphere | 0 | {m['points']} |" in printed and f"| {m['ratio']:.2f} |" in printed
    pytest.importorskip("matplotlib")
    png = tmp_path / "cal.png"
    confidence.main(["--plot", str(js), "--figure", str(png)])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_cases_include_the_hole_surface_objects_on_both_sides():
    assert "cereal/side" in confidence.DEVELOPMENT_CASES
    assert "milk/corner" in confidence.HELD_OUT_CASES
    assert not set(confidence.DEVELOPMENT_CASES) & set(confidence.HELD_OUT_CASES)
    case = confidence.load_case("box/side")
    assert case["observed"].shape[1] == 3 and case["truth"].shape[0] > 0


def test_confidence_refuses_a_seed_in_set(capsys):
    with pytest.raises(SystemExit) as e:
        confidence.main(["--cases", "sphere", "--set", "seed=3"])
    assert e.value.code == 2 and "--seeds" in capsys.readouterr().err


def test_true_error_to_the_removed_part_or_the_whole_surface():
    case = generated_case("sphere", n=5000)
    # a point of the observed surface, far from the removed cap: on the surface, but as
    # far from the hole as the sphere allows
    far = case["observed"][np.argmin(case["observed"] @ np.array([0.7, -0.5, 0.5]))]
    near = case["truth"][:5] * 1.01            # just outside the removed cap
    pts = np.vstack([far[None], near])
    removed, whole = true_error(case, pts), true_error(case, pts, "surface")
    assert removed[0] > 0.5 and whole[0] < 0.02
    assert np.all(whole <= removed + 1e-12)
    np.testing.assert_allclose(removed[1:], whole[1:], atol=2e-3)
    with pytest.raises(ValueError, match="error_to"):
        true_error(case, pts, "mesh")


def test_true_error_to_a_mesh_is_the_exact_distance():
    """With a mesh the whole-surface error is the point-to-triangle distance (Open3D's
    raycasting scene), not a distance to samples."""
    pytest.importorskip("open3d")
    v = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    case = {"mesh": (v, np.array([[0, 1, 2]])), "truth": v}
    pts = np.array([[0.2, 0.2, 0.3], [2.0, 0.0, 0.0], [0.25, 0.25, 0.0]])
    np.testing.assert_allclose(true_error(case, pts, "surface"), [0.3, 1.0, 0.0], atol=1e-6)
    # the samples' distance is larger away from the vertices
    assert true_error(case, pts)[0] > 0.3
