"""benchmarks/presets.py: both presets and Poisson on the bottle's first box at 2,000 points
(skipped without ../shared/data/scans), and its box and summary helpers."""

import json

import pytest

from benchmarks import presets
from o3d_cpun.errors import ConfigError

from .conftest import tiny_set


def test_presets_times_each_preset_against_poisson_on_the_same_cloud(scans, tmp_path, capsys):
    pytest.importorskip("open3d")
    path = tmp_path / "presets.json"
    png = tmp_path / "presets.png"
    out = presets.main(["--boxes", "bottle:0", "--points", "2000", "--poisson-depth", "5",
                        "--presets", "default", "fast", *tiny_set(), "--json", str(path),
                        "--figure", str(png)])
    assert json.loads(path.read_text()) == json.loads(json.dumps(out))
    (row,) = out["rows"]
    assert (row["object"], row["box"], row["seed"]) == ("bottle", 0, 0)
    assert row["poisson_seconds"] > 0 and list(row["presets"]) == ["default", "fast"]
    for m in row["presets"].values():
        assert m["over_poisson"] == pytest.approx(m["seconds"] / row["poisson_seconds"])
        assert m["epochs_run"] <= 5 and 0 <= m["fscore"] <= 1 and m["accuracy_rel"] >= 0
        assert m["stages"]["total"] <= m["seconds"]
        assert m["confidence_rho"] is None or -1 <= m["confidence_rho"] <= 1
    s = out["summary"]
    assert s["default"]["accuracy_vs_first"] == pytest.approx(1.0)
    assert s["fast"]["median_over_poisson"] == row["presets"]["fast"]["over_poisson"]
    printed = capsys.readouterr().out
    assert printed.startswith("machine: ") and f"CPU: {out['cpu']}" in printed
    assert "| default | bottle | 0 | 0 |" in printed and "| fast | 1 |" in printed
    # the time-against-F figure, drawn after the run and again from the saved run
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = tmp_path / "again.png"
    assert presets.main(["--figure", str(again), "--replot", str(path)]) == {
        "figure": str(again)}
    assert again.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_presets_says_it_skipped_without_the_scans(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(presets.common, "SCANS", tmp_path / "absent")
    assert presets.main(["--held-out"]) == {"skipped": str(tmp_path / "absent")}
    assert capsys.readouterr().out.startswith("skipped:")


def test_boxes_are_named_object_colon_index_or_held_out_index():
    assert presets.parse_box("bottle:3") == ("bottle", 3)
    assert presets.parse_box("bunny:h1") == ("bunny", "h1")
    for bad in ("bottle", "teapot:0", "bottle:4", "bunny:h2", "bunny:x"):
        with pytest.raises(ConfigError, match="bottle:0"):
            presets.parse_box(bad)


def test_a_bad_box_or_override_is_refused_before_any_work(capsys):
    for argv in (["--boxes", "bottle:9"], ["--set", "epochs=0"]):
        with pytest.raises(SystemExit) as e:
            presets.main(argv)
        assert e.value.code == 2
    assert "CompletionConfig.epochs = 0 is invalid" in capsys.readouterr().err


def test_the_summary_takes_medians_of_ratios_and_means_of_accuracy():
    def row(acc_d, acc_f, ratio_f):
        m = {"seconds": 1.0, "accuracy_rel": acc_d, "completeness_rel": 0.1, "fscore": 0.5,
             "over_poisson": 1.0}
        return {"presets": {"default": m, "fast": {**m, "accuracy_rel": acc_f,
                                                   "over_poisson": ratio_f}}}
    rows = [row(0.01, 0.02, 0.1), row(0.02, 0.02, 0.3), row(0.5, 0.5, 0.2)]
    s = presets.summary(rows, ["default", "fast"])
    assert s["fast"]["median_over_poisson"] == pytest.approx(0.2)
    assert s["fast"]["mean_accuracy_rel"] == pytest.approx(0.18)
    assert s["fast"]["accuracy_vs_first"] == pytest.approx((2 + 1 + 1) / 3)
    assert s["default"]["accuracy_vs_first"] == pytest.approx(1.0)
