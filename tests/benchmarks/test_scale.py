"""benchmarks/scale.py: one small size in its own interpreter."""

import json

import pytest

from benchmarks import scale
from o3d_cpun.errors import ConfigError

from .conftest import tiny_set


def test_scale_reports_time_memory_and_stages_of_a_fresh_process(tmp_path, capsys):
    path = tmp_path / "scale.json"
    rows = scale.main(["--sizes", "1500", *tiny_set(), "--json", str(path)])
    assert json.loads(path.read_text())["rows"] == rows
    (r,) = rows
    assert 1000 < r["points"] < 1500                  # the cap took its share
    assert r["added"] >= 0 and r["seconds"] > 0 and r["peak_rss_mb"] > 50
    assert r["stages"]["total"] <= r["seconds"] + 1e-6
    assert f"| {r['points']:,} | {r['added']:,} |" in capsys.readouterr().out


def test_scale_refuses_a_bad_setting_before_starting_a_process(monkeypatch):
    monkeypatch.setattr(scale, "run_size", lambda *a: pytest.fail("a process was started"))
    with pytest.raises(ConfigError, match="epochs"):
        scale.main(["--sizes", "1500", "--set", "epochs=-1"])
