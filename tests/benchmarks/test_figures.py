"""benchmarks/figures.py: one shape's row of Fig. 4, five epochs."""

import pytest

from benchmarks import figures


def test_fig4_draws_one_panel_per_network_fitted_as_the_protocol_does(tmp_path, capsys,
                                                                       monkeypatch):
    pytest.importorskip("matplotlib")
    frames = []

    class Recording(figures.RadialRegressor):
        def fit(self, theta, phi, r, **kw):
            frames.append((self.config.network, kw.get("frames"), self.config.restarts))
            return super().fit(theta, phi, r, **kw)

    monkeypatch.setattr(figures, "RadialRegressor", Recording)
    out = tmp_path / "fig4.png"
    figures.main(["--shapes", "cone", "--epochs", "3", "--points", "500", "--out", str(out),
                  "--set", "restarts=2", "max_fit_points=200"])
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert frames == [(n, "same", 2) for n in ("cpun", "nn", "nn-l")]
    printed = capsys.readouterr().out.splitlines()
    assert printed == ["cone cpun done", "cone nn done", "cone nn-l done", f"wrote {out}"]


def test_fig4_refuses_changes_to_the_protocol(tmp_path, capsys):
    for argv, field in ((["--set", "lr=0.1"], "lr"), (["--set", "bending=0", "seed=4"], "seed")):
        with pytest.raises(SystemExit) as e:
            figures.main([*argv, "--out", str(tmp_path / "x.png")])
        err = capsys.readouterr().err
        assert e.value.code == 2 and "may not change" in err and repr(field) in err
    assert not (tmp_path / "x.png").exists()
