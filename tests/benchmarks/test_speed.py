"""benchmarks/speed.py: both engines and the Poisson yardstick on a few hundred points."""

import json

import pytest

from benchmarks import speed


def test_speed_times_both_engines_and_poisson_on_the_same_cloud(tmp_path, capsys):
    pytest.importorskip("open3d")
    path = tmp_path / "speed.json"
    out = speed.main(["--epochs", "3", "--points", "600", "--poisson-depth", "5",
                      "--json", str(path)])
    assert json.loads(path.read_text()) == json.loads(json.dumps(out))
    assert out["train_points"] == 270                 # the cone's 45 % of 600
    for engine in ("reference", "fast"):
        e = out[engine]
        assert e["seconds"] > 0 and e["epochs_run"] <= 3 and e["interp"] > 0
        assert e["over_poisson"] == pytest.approx(e["seconds"] / out["poisson"]["seconds"])
    assert out["reference"]["fit_points"] == 270      # the paper's full batch
    assert out["speedup"] == pytest.approx(out["reference"]["seconds"] / out["fast"]["seconds"])
    assert out["poisson"]["depth"] == 5 and out["poisson"]["vertices"] > 0
    printed = capsys.readouterr().out
    assert printed.startswith(f"CPU: {out['cpu']}\n")
    assert "Open3D Poisson depth 5" in printed and "fast / Open3D Poisson wall time" in printed
