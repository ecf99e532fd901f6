"""CloudCompare opens a completed PLY with ``completed`` and ``confidence`` as scalar
fields: the real program, run headless (``CloudCompare -SILENT``), exports what it read to
ASCII and the test compares that with the result. Skips where CloudCompare is not
installed (Debian/Ubuntu: ``apt-get install cloudcompare``; .ci/run installs it as root)."""

from __future__ import annotations

import os
import shutil
import subprocess

import numpy as np
import pytest

o3d = pytest.importorskip("open3d")

import o3d_cpun  # noqa: E402
from o3d_cpun import CompletionConfig  # noqa: E402
from o3d_cpun.adapter.colors import COMPLETED_COLOR  # noqa: E402
from o3d_cpun.core.evaluation import shapes  # noqa: E402

CLOUDCOMPARE = shutil.which("CloudCompare") or shutil.which("cloudcompare")


def _cloudcompare_export(ply, folder):
    """What CloudCompare read from ``ply``: (column names, values), via its ASCII export."""
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "HOME": str(folder)}
    run = subprocess.run([CLOUDCOMPARE, "-SILENT", "-NO_TIMESTAMP", "-O", str(ply),
                          "-C_EXPORT_FMT", "ASC", "-ADD_HEADER", "-SAVE_CLOUDS"],
                         cwd=folder, env=env, capture_output=True, text=True, timeout=300,
                         stdin=subprocess.DEVNULL)
    out = sorted(folder.glob(f"{ply.stem}*.asc"))
    assert run.returncode == 0 and out, run.stdout[-2000:] + run.stderr[-2000:]
    lines = out[0].read_text().splitlines()
    assert lines[0].startswith("//"), lines[0]
    return lines[0][2:].split(), np.loadtxt(lines[1:], ndmin=2)


@pytest.mark.skipif(CLOUDCOMPARE is None, reason="CloudCompare is not installed (Debian: "
                    "apt-get install cloudcompare); the CloudCompare test needs the program")
def test_cloudcompare_shows_completed_confidence_and_estimated_error_as_scalar_fields(
        tmp_path):
    p, _ = shapes.sphere(1500, seed=2)
    cut = shapes.cut_cap(p, [0.0, 1.0, 0.0], np.radians(35))
    res = o3d_cpun.complete(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p[~cut])),
                            CompletionConfig(epochs=30, restarts=1, max_fit_points=300))
    assert res.n_completed > 0
    ply = o3d_cpun.write_completed(tmp_path / "completed.ply", res)
    names, values = _cloudcompare_export(ply, tmp_path)
    # one scalar field each, under the plain names (the scalar_ copies, not twice)
    assert [names.count(k) for k in ("completed", "confidence", "estimated_error")] == \
        [1, 1, 1], names
    col = {n: values[:, i] for i, n in enumerate(names)}
    assert values.shape[0] == res.points.shape[0]
    np.testing.assert_allclose(np.stack([col["X"], col["Y"], col["Z"]], 1), res.points,
                               atol=1e-6)
    assert np.array_equal(col["completed"].astype(bool), res.completed_mask)
    np.testing.assert_allclose(col["confidence"], res.confidence.astype(np.float32), atol=1e-9)
    # the estimated error in the cloud's units, for a filter in millimetres
    np.testing.assert_allclose(col["estimated_error"], res.estimated_error.astype(np.float32),
                               rtol=1e-6, atol=1e-9)
    orange = np.round(np.asarray(COMPLETED_COLOR) * 255)
    rgb = np.stack([col["R"], col["G"], col["B"]], 1)
    assert np.array_equal(rgb[res.completed_mask], np.tile(orange, (res.n_completed, 1)))


@pytest.mark.skipif(CLOUDCOMPARE is None, reason="CloudCompare is not installed (Debian: "
                    "apt-get install cloudcompare); the CloudCompare test needs the program")
def test_the_documented_cloudcompare_lines_keep_the_completed_or_low_confidence_points(
        tmp_path):
    # docs/OUTPUTS.md: scalar field 0 is `completed`, 1 `confidence` (CloudCompare 2.11
    # takes indices, not names, in -SET_ACTIVE_SF)
    # a cap wide enough that the short fit's middle is estimated beyond 1 % of the diagonal
    p, _ = shapes.sphere(1500, seed=2)
    cut = shapes.cut_cap(p, [0.0, 1.0, 0.0], np.radians(60))
    res = o3d_cpun.complete(o3d.geometry.PointCloud(o3d.utility.Vector3dVector(p[~cut])),
                            CompletionConfig(epochs=30, restarts=1, max_fit_points=300))
    low = res.completed_mask & (res.confidence <= 0.5)
    assert 0 < low.sum() < res.n_completed
    ply = o3d_cpun.write_completed(tmp_path / "out.ply", res)
    env = {**os.environ, "QT_QPA_PLATFORM": "offscreen", "HOME": str(tmp_path)}
    for sf, lo, hi, want in ((0, 1, 1, res.completed_mask),
                             (1, 0, 0.5, res.confidence <= 0.5)):
        run = subprocess.run([CLOUDCOMPARE, "-SILENT", "-NO_TIMESTAMP", "-O", str(ply),
                              "-SET_ACTIVE_SF", str(sf), "-FILTER_SF", str(lo), str(hi),
                              "-C_EXPORT_FMT", "ASC", "-ADD_HEADER", "-SAVE_CLOUDS"],
                             cwd=tmp_path, env=env, capture_output=True, text=True,
                             timeout=300, stdin=subprocess.DEVNULL)
        out = tmp_path / f"out_FILTERED_[{lo}_{hi}].asc"
        assert run.returncode == 0 and out.exists(), run.stdout[-2000:]
        kept = np.loadtxt(out.read_text().splitlines()[1:], ndmin=2)[:, :3]
        np.testing.assert_allclose(np.sort(kept, axis=0), np.sort(res.points[want], axis=0),
                                   atol=1e-5)
        out.unlink()
