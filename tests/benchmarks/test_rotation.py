"""benchmarks/rotation.py: the bottle unrotated and under one rotation, both poses, at
1,500 points (skipped without ../shared/data/scans)."""

import json

import pytest

from benchmarks import rotation

from .conftest import tiny_set


def test_rotation_compares_both_poses_over_the_same_rotations(scans, tmp_path, capsys):
    path = tmp_path / "rot.json"
    out = rotation.main(["--rotations", "1", "--points", "1500", *tiny_set(),
                         "--json", str(path)])
    assert json.loads(path.read_text()) == json.loads(json.dumps(out))
    assert set(out["runs"]) == {"none", "auto"}
    for rows in out["runs"].values():
        assert len(rows) == 2                        # unrotated, then one rotation
        assert all(r["seconds"] > 0 and 0 <= r["coverage_2pct"] <= 1 for r in rows)
    s = out["summary"]
    for pose in ("none", "auto"):
        assert s[pose]["std"] == 0.0                 # one rotation: no spread
        assert s[pose]["mean"] == pytest.approx(100 * out["runs"][pose][1]["accuracy_rel"])
        assert s[pose]["unrotated"] == pytest.approx(100 * out["runs"][pose][0]["accuracy_rel"])
    assert "| pose | unrotated |" in capsys.readouterr().out


@pytest.mark.parametrize("argv, said", [(["--set", "pose=none"], "may not change pose"),
                                        (["--rotations", "0"], "--baseline-seeds")])
def test_rotation_refuses_what_it_varies_itself(argv, said, capsys):
    with pytest.raises(SystemExit) as e:
        rotation.main(argv)
    assert e.value.code == 2 and said in capsys.readouterr().err
