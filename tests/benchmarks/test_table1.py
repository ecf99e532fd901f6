"""benchmarks/table1.py on one shape, a few hundred points and five epochs."""

import json

import numpy as np
import pytest

from benchmarks import table1

from .conftest import tiny_set


def test_table1_prints_and_writes_every_network_beside_the_papers_values(tmp_path, capsys):
    path = tmp_path / "t1.json"
    out = table1.main(["--shapes", "cone", "--networks", "cpun", "nn", "--runs", "1",
                       "--epochs", "5", "--points", "600", *tiny_set(("epochs",), restarts=2),
                       "--json", str(path)])
    assert json.loads(path.read_text()) == json.loads(json.dumps(out))
    per = out["results"]["cone"]
    assert set(per) == {"cpun", "nn"}
    for net, a in per.items():
        assert len(a["runs"]) == 1 and a["seconds"] > 0
        for k in ("interp", "extrap", "total"):
            assert np.isfinite(a[k]) and a[k] > 0 and a["spread"][k] == 0.0
        lo, hi = sorted((a["interp"], a["extrap"]))
        assert lo <= a["total"] <= hi            # pooled: between the two parts
    assert out["meta"]["restart_frames"] == "same" and out["meta"]["split"] == "azimuth"
    printed = capsys.readouterr().out
    assert "| cone | cpun |" in printed and "[0.065]" in printed and "[1.516]" in printed


def test_table1_fits_every_restart_in_the_input_frame_unless_asked(monkeypatch):
    """The protocol fixes the spherical coordinates: each fit gets frames="same"; only
    --frames rotated gives the library's rotated frames (frames=None)."""
    seen = []

    class Recording(table1.RadialRegressor):
        def fit(self, theta, phi, r, **kw):
            seen.append((self.config, kw.get("frames"), np.asarray(phi)))
            return super().fit(theta, phi, r, **kw)

    monkeypatch.setattr(table1, "RadialRegressor", Recording)
    table1.run_one("cone", "nn", 0, epochs=3, overrides={"restarts": 2}, n=400)
    table1.run_one("cone", "cpun", 0, epochs=3, overrides={"restarts": 2}, frames="rotated",
                   n=400)
    table1.run_one("cone", "nn", 0, epochs=3, overrides={"restarts": 2}, phi_offset=np.pi,
                   n=400)
    assert [f for _, f, _ in seen] == ["same", None, "same"]
    cfg = seen[0][0]
    assert (cfg.network, cfg.lr, cfg.epochs, cfg.restarts) == ("nn", 0.1, 3, 2)
    assert seen[1][0].lr == 0.01                 # the CPUN's rate on every shape
    turned = table1.split_case("cone", 0, n=400)[0]["phi"] + np.pi
    np.testing.assert_allclose(np.cos(seen[2][2]), np.cos(turned), atol=1e-9)
    assert seen[2][2].min() > -np.pi and seen[2][2].max() <= np.pi


@pytest.mark.parametrize("argv, said", [(["--set", "lr=0.1"], "may not change"),
                                        (["--frames", "rotated", "--set", "restarts=1"],
                                         "several")])
def test_table1_refuses_changes_to_the_protocol(argv, said, capsys):
    with pytest.raises(SystemExit) as e:
        table1.main(argv)
    assert e.value.code == 2 and said in capsys.readouterr().err
