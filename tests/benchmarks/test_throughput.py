"""benchmarks/throughput.py: one generated file through ``o3d-cpun batch``."""

import pytest

from benchmarks import throughput


def test_throughput_counts_the_files_the_batch_completed(capsys):
    pytest.importorskip("open3d")
    rows = throughput.main(["--files", "1", "--points", "1500", "--jobs", "0",
                            "--epochs", "5", "--restarts", "1", "--", "--max-fit-points", "200"])
    (r,) = rows
    assert r["jobs"] == "0" and r["files"] == 1 and r["wall_s"] > r["median_file_s"] > 0
    assert r["files_per_min"] == pytest.approx(60 / r["wall_s"])
    assert r["median_added"] > 0
    printed = capsys.readouterr().out
    assert "--max-fit-points 200" in printed and printed.count("cores available") == 2


def test_make_inputs_writes_seeded_clouds_with_a_cap_cut_away(tmp_path):
    o3d = pytest.importorskip("open3d")
    paths = throughput.make_inputs(tmp_path, 2, 800)
    assert [p.name for p in paths] == ["c000.ply", "c001.ply"]
    sizes = [len(o3d.io.read_point_cloud(str(p)).points) for p in paths]
    assert all(500 < n < 800 for n in sizes)
