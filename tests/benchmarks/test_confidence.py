"""benchmarks/confidence.py on a generated sphere with a cap removed, and its own measures
(the true error, the gap to the observed points)."""

import dataclasses
import json

import numpy as np
import pytest

from benchmarks import confidence
from benchmarks.confidence import generated_case, observed_gap, true_error
from o3d_cpun import CompletionConfig, complete_points
from o3d_cpun.core.confidence import error_terms

from .conftest import TINY, tiny_set


def test_confidence_ranks_the_completed_points_as_its_estimate_does(tmp_path, monkeypatch,
                                                                    capsys):
    """One case, one seed: the rho printed is the confidence's, the terms' sum ranks the
    points exactly as the confidence does (it is exp(-sum / scale)), and the pooled rho of
    a single case is its own."""
    small = generated_case

    monkeypatch.setattr(confidence, "generated_case", lambda name: small(name, n=3000))
    js, npz = tmp_path / "conf.json", tmp_path / "conf.npz"
    out = confidence.main(["--cases", "sphere", *tiny_set(restarts=2), "--terms", "--json", str(js),
                           "--points", str(npz)])
    assert json.loads(js.read_text()) == json.loads(json.dumps(out))
    m = out["cases"]["sphere"]["0"]
    assert m["points"] >= 3 and -1 <= m["spearman"] <= 1 and 0 < m["mean_confidence"] <= 1
    assert m["error_upper_half_rel"] >= 0 and 0 <= m["share_within_1pct"] <= 1
    terms = out["terms"]["sphere"]["0"]
    assert set(terms) == {"disagreement", "spread", "local_residual", "arc", "sum"}
    assert terms["sum"] == pytest.approx(m["spearman"], abs=1e-9)
    assert out["pooled"]["0"]["pooled_rho"] == pytest.approx(m["spearman"], abs=1e-9)
    with np.load(npz) as saved:
        assert saved["sphere/0/err_rel"].shape == (m["points"],)
        assert {"sphere/0/gap", "sphere/0/incidence", "sphere/0/term_arc"} <= set(saved)
    printed = capsys.readouterr().out
    assert f"| sphere | 0 | {m['points']} | {m['spearman']:+.2f} |" in printed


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


def test_observed_gap_is_relative_to_the_working_frames_diagonal():
    """The gap is in the units of ``error_terms`` (relative to a diagonal): it does not
    change with the cloud's units, it is about the arc term where the completion meets the
    observed surface, and it is finite and at least 0 for every completed point."""
    case = generated_case("sphere", n=3000)
    res = complete_points(case["observed"], CompletionConfig(**TINY, strict=True))
    gap = observed_gap(res)
    assert gap.shape == (res.n_completed,) and np.isfinite(gap).all() and (gap >= 0).all()
    frame = dataclasses.replace(res.frame, centre=1000.0 * res.frame.centre,
                                scale=1000.0 * res.frame.scale)
    mm = dataclasses.replace(res, points=1000.0 * res.points, frame=frame)
    np.testing.assert_allclose(observed_gap(mm), gap, rtol=1e-9)
    # the middle of the 40-degree cap lies about 0.7 radii (0.2 diagonals) from its rim
    assert 0.1 < gap.max() < 0.4
    assert 0.7 < np.median(gap / error_terms(res)["arc"]) < 1.6
