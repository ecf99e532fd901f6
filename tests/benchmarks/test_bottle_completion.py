"""benchmarks/bottle_completion.py at 2,000 points and five epochs (skipped without
../shared/data/scans)."""

import json

import numpy as np

from benchmarks import bottle_completion

from .conftest import tiny_set


def test_bottle_completion_reports_detection_accuracy_and_the_models_fit(scans, tmp_path,
                                                                         capsys):
    path = tmp_path / "bottle.json"
    out = bottle_completion.main(["--points", "2000", *tiny_set(restarts=2),
                                  "--json", str(path)])
    assert json.loads(path.read_text()) == json.loads(json.dumps(out))
    assert out["originals_bit_identical"] is True and out["points_added"] > 0
    for k in ("found", "false_flag", "coverage_2pct"):
        assert 0 <= out[k] <= 1
    assert out["accuracy_rel"] > 0 and np.isfinite(out["observed_radial_error_rel"])
    assert len(out["hole_radial_error"]["restarts"]) == 2
    bins = out["uncovered"]["by_depth"]
    assert [b["depth_deg"] for b in bins] == [[0.0, 3.0], [3.0, 6.0], [6.0, 10.0],
                                              [10.0, 180.0]]
    assert isinstance(out["acceptance_met"], bool)
    assert "acceptance (found >= 90 %" in capsys.readouterr().out


def test_bottle_completion_says_it_skipped_without_the_scans(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(bottle_completion, "SCANS", tmp_path / "absent")
    assert bottle_completion.main([]) is None
    assert capsys.readouterr().out.startswith("skipped:")
