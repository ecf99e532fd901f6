"""benchmarks/extrapolation.py: the power-law extrapolation of each model, per seed."""

from benchmarks import extrapolation


def test_extrapolation_prints_each_laws_error_for_each_model(tmp_path, capsys):
    path = tmp_path / "e.json"
    out = extrapolation.main(["--seeds", "0", "--models", "cpun default", "--json",
                              str(path)])
    assert path.exists()
    assert len(out["rows"]) == len(extrapolation.LAWS)
    for row in out["rows"]:
        assert row["model"] == "cpun default" and row["median_mse"] >= 0
        assert len(row["mse"]) == 1
    printed = capsys.readouterr().out
    assert printed.startswith("machine: ") and "| 0.2 + 0.35 t^1.7 | development |" in printed
