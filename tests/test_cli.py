"""The command line and the batch runner: flags from CompletionConfig, one file, a folder
of files on local processes or Dask, failures recorded, nothing half-written, resume."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from o3d_cpun import CompletionConfig
from o3d_cpun.batch import (JobOptions, NoInputsError, is_complete, plan_jobs, run_batch,
                            threads_per_worker)
from o3d_cpun.cli import build_parser, config_from_args, main
from o3d_cpun.config import config_fields
from o3d_cpun.core import shapes
from o3d_cpun.io import check_file

o3d = pytest.importorskip("open3d")

ROOT = Path(__file__).resolve().parents[1]
#: Few epochs, one restart, small fits: a 1500-point cloud completes in well under a second.
#: One torch thread: two threads on two cores crawl whenever anything else runs there.
FAST = ["--epochs", "40", "--restarts", "1", "--max-fit-points", "1000", "--patience", "100",
        "--strict", "--threads", "1"]
#: Slower files for the tests that must catch a batch mid-way.
STEADY = [a if a != "40" else "150" for a in FAST]
FAST_CFG = CompletionConfig(epochs=40, restarts=1, max_fit_points=1000, patience=100,
                            strict=True, threads=1)


# --- generated inputs -------------------------------------------------------------------

def cloud(i: int, n: int = 1500) -> np.ndarray:
    """(k, 3) float64: a sphere or an ellipsoid with a 45-degree cap cut away (seeded)."""
    p, _ = (shapes.sphere if i % 2 else shapes.ellipsoid)(n, seed=i)
    a = 0.7 * i
    cut = shapes.cut_cap(p, [np.cos(a), np.sin(a), 0.6], np.radians(45))
    return p[~cut]


def write(path: Path, pts: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    assert o3d.io.write_point_cloud(str(path), pc)
    return path


def make_tree(root: Path, n_good: int, corrupt: bool = True) -> tuple[list[Path], list[Path]]:
    """``n_good`` clouds in a small tree (.ply, .pcd, .xyz) and two corrupt files."""
    good = []
    for i in range(n_good):
        sub = ["a", "b", "b/c"][i % 3]
        ext = ["ply", "pcd", "xyz"][i % 3]
        good.append(write(root / sub / f"s{i:02d}.{ext}", cloud(i)))
    bad = []
    if corrupt:
        data = (root / "a" / "s00.ply").read_bytes()
        (root / "a" / "broken.ply").write_bytes(data[:len(data) // 2])       # cut in half
        rng = np.random.default_rng(5)
        (root / "b" / "noise.pcd").write_bytes(rng.integers(0, 256, 3000, np.uint8).tobytes())
        bad = [root / "a" / "broken.ply", root / "b" / "noise.pcd"]
    return good, bad


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def check_output(out: Path) -> dict:
    """Assert that an output parses fully and agrees with its report; returns the report."""
    assert check_file(out) > 0                       # the size matches what the header declares
    t = o3d.t.io.read_point_cloud(str(out))
    n = t.point.positions.shape[0]
    rep = json.loads(out.with_name(out.stem + ".report.json").read_text())
    assert rep["output"] == out.name
    assert rep["output_sha256"] == sha(out) and rep["output_bytes"] == out.stat().st_size
    assert n == rep["points_out"] == rep["points_valid"] + rep["points_added"]
    done = t.point.completed.numpy().ravel()
    assert done.sum() == rep["points_added"] > 0
    assert not done[:rep["points_valid"]].any()
    conf = t.point.confidence.numpy().ravel()
    assert np.all((conf >= 0) & (conf <= 1)) and np.all(conf[done == 0] == 1)
    return rep


def read_summary(path: Path) -> dict[str, dict]:
    with open(path, newline="") as f:
        return {Path(r["input"]).name: r for r in csv.DictReader(f)}


def temp_files(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if p.is_file()]


def complete_outputs(out: Path) -> dict[str, int]:
    """Outputs whose report is complete: name -> mtime_ns."""
    done = {}
    for rep in out.rglob("*.report.json"):
        o = rep.with_name(rep.name.replace(".report.json", ".ply"))
        done[str(o.relative_to(out))] = o.stat().st_mtime_ns
    return done


def _as_from_a_terminal() -> None:
    # a shell without job control starts background jobs with SIGINT ignored, and Python
    # keeps an inherited SIG_IGN (no KeyboardInterrupt): give the batch a terminal's default
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def cli(*args: str, cwd: Path, **kw) -> subprocess.Popen:
    """The batch as its own process group (so the test can kill it and its workers)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "o3d_cpun", *args], cwd=cwd, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=_as_from_a_terminal, **kw)


def wait_for_reports(out: Path, k: int, proc: subprocess.Popen, timeout: float = 240) -> None:
    t = time.monotonic()
    while len(list(out.rglob("*.report.json"))) < k:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t < timeout, "the batch made no progress"
        time.sleep(0.05)


# --- flags and configuration --------------------------------------------------------------

def test_every_config_field_is_a_flag_with_no_default_of_its_own():
    p = build_parser()
    sub = p._subparsers._group_actions[0].choices
    for name in ("complete", "batch", "params"):
        opts = {s for a in sub[name]._actions for s in a.option_strings}
        for f in config_fields():
            flag = "--" + f.name.replace("_", "-")
            assert flag in opts, (name, flag)
            if isinstance(f.default, bool):
                assert "--no-" + f.name.replace("_", "-") in opts
    args = p.parse_args(["complete", "x.ply", "-o", "y.ply"])
    assert config_from_args(args) == CompletionConfig()     # defaults come from the config


def test_flags_parse_to_config_values():
    args = build_parser().parse_args(
        ["batch", "in", "--out", "o", "--density-threshold", "20", "--completed-color", "0",
         "1", "0", "--layers", "4", "8", "--strict", "--network", "nn", "--lr", "0.05"])
    cfg = config_from_args(args)
    assert cfg == CompletionConfig(density_threshold=20.0, completed_color=(0.0, 1.0, 0.0),
                                   layers=(4, 8), strict=True, network="nn", lr=0.05)
    args = build_parser().parse_args(["params", "--strict", "--no-strict"])
    assert config_from_args(args).strict is False


def test_toml_gives_values_and_flags_override_it(tmp_path):
    t = tmp_path / "c.toml"
    t.write_text("epochs = 77\ndensity_threshold = 30.0\ncompleted_color = [0, 1, 0]\n"
                 "strict = true\n")
    args = build_parser().parse_args(["params", "--config", str(t), "--epochs", "50"])
    cfg = config_from_args(args)
    assert (cfg.epochs, cfg.density_threshold, cfg.completed_color, cfg.strict) == \
        (50, 30.0, (0, 1, 0), True)


def test_params_prints_toml_that_reads_back(capsys):
    assert main(["params", "--epochs", "33", "--completed-color", "0", "0", "1"]) == 0
    values = tomllib.loads(capsys.readouterr().out)
    assert CompletionConfig.from_mapping(values) == CompletionConfig(
        epochs=33, completed_color=(0.0, 0.0, 1.0))


@pytest.mark.parametrize("toml, flags, match", [
    ("epochs = 10\nfoo = 1\n", [], "unknown parameter(s) ['foo']"),
    ("epochs = -1\n", [], "CompletionConfig.epochs = -1"),
    ("epochs = [\n", [], "not valid TOML"),
    (None, ["--density-threshold", "0"], "CompletionConfig.density_threshold = 0.0"),
    (None, ["--completed-color", "2", "0", "0"], "completed_color"),
])
def test_configuration_errors_exit_2_and_say_what(tmp_path, capsys, toml, flags, match):
    args = ["complete", str(tmp_path / "in.ply"), "-o", str(tmp_path / "out.ply"), *flags]
    if toml is not None:
        (tmp_path / "c.toml").write_text(toml)
        args += ["--config", str(tmp_path / "c.toml")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert match in err and err.startswith("o3d-cpun: error:")
    if toml is not None:
        assert str(tmp_path / "c.toml") in err
    assert not (tmp_path / "out.ply").exists()


@pytest.mark.parametrize("args, match", [
    (["complete", "in.ply"], "-o/--output"),
    (["complete", "in.ply", "-o", "out.xyz"], "unsupported output type '.xyz'"),
    (["complete", "in.ply", "-o", "out.ply", "--preview", "p.jpg"], ".png"),
    (["complete", "in.ply", "-o", "out.ply", "--epochs", "many"], "invalid int value"),
    (["batch", "in", "--out", "o", "--jobs", "-1"], "--jobs"),
    (["batch", "in", "--out", "o", "--jobs", "2", "--dask-scheduler", "x"], "not allowed"),
    (["batch", "nothere", "--out", "o"], "nothere: no such file or folder"),
    (["batch", "*.nomatch.ply", "--out", "o"], "matches no"),
    (["config"], "invalid choice"),
])
def test_usage_errors_exit_2(tmp_path, capsys, monkeypatch, args, match):
    monkeypatch.chdir(tmp_path)
    write(tmp_path / "in.ply", cloud(0))
    (tmp_path / "in").mkdir()
    assert main(args) == 2
    assert match in capsys.readouterr().err
    assert not (tmp_path / "out.ply").exists() and not (tmp_path / "o").exists()


# --- one file ---------------------------------------------------------------------------

def test_complete_writes_fields_report_and_preview(tmp_path, capsys):
    pts = cloud(1)
    write(tmp_path / "in.ply", pts)
    out, rep, png = tmp_path / "out.ply", tmp_path / "r.json", tmp_path / "p.png"
    assert main(["complete", str(tmp_path / "in.ply"), "-o", str(out), "--report", str(rep),
                 "--preview", str(png), *FAST]) == 0
    t = o3d.t.io.read_point_cloud(str(out))
    got = t.point.positions.numpy()
    assert got[:len(pts)].tobytes() == pts.tobytes()          # originals bit-identical
    r = json.loads(rep.read_text())
    assert r["output"] == "out.ply" and r["output_sha256"] == sha(out)
    assert t.point.completed.numpy().sum() == r["points_added"] > 0
    assert r["points_in"] == len(pts) and r["config"]["epochs"] == 40
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert f"{len(pts)} points + {r['points_added']} completed" in capsys.readouterr().err
    assert oct(out.stat().st_mode & 0o777) == oct(0o666 & ~_umask())
    assert not temp_files(tmp_path)


def _umask() -> int:
    old = os.umask(0o022)
    os.umask(old)
    return old


def test_complete_a_mesh_surface_sample_to_pcd(tmp_path):
    mesh = o3d.geometry.TriangleMesh.create_sphere(1.0, 24)
    c = np.asarray(mesh.triangles)
    centre = np.asarray(mesh.vertices)[c].mean(axis=1)
    keep = shapes.cut_cap(centre, [0.2, 0.4, 1.0], np.radians(45)) == 0
    mesh.triangles = o3d.utility.Vector3iVector(c[keep])
    assert o3d.io.write_triangle_mesh(str(tmp_path / "m.obj"), mesh)
    out = tmp_path / "m.pcd"
    assert main(["complete", str(tmp_path / "m.obj"), "-o", str(out), "--sample", "1500",
                 "--report", str(tmp_path / "m.json"), *FAST, "-q"]) == 0
    r = json.loads((tmp_path / "m.json").read_text())
    assert r["points_in"] == 1500 and r["sample"] == 1500 and r["points_added"] > 0
    t = o3d.t.io.read_point_cloud(str(out))
    assert t.point.positions.shape[0] == 1500 + r["points_added"]
    assert "completed" in t.point and "confidence" in t.point


def test_complete_failures_exit_1_name_the_file_and_write_nothing(tmp_path, capsys):
    rng = np.random.default_rng(0)
    write(tmp_path / "flat.ply", np.c_[rng.random((500, 2)), np.zeros(500)])
    data = write(tmp_path / "ok.ply", cloud(0)).read_bytes()
    (tmp_path / "cut.ply").write_bytes(data[:-100])
    p, _ = shapes.sphere(1500, seed=2)
    write(tmp_path / "nested.xyz", np.vstack([p, 0.4 * p]))        # two shells: not star
    (tmp_path / "few.xyz").write_text("0 0 0\n1 0 0\n0 1 0\n0 0 1\n")
    cases = {"missing.ply": "no such file", "cut.ply": "truncated", "flat.ply": "coplanar",
             "nested.xyz": "not star-shaped", "few.xyz": "min_points"}
    for name, match in cases.items():
        out = tmp_path / f"out_{name}.ply"
        rc = main(["complete", str(tmp_path / name), "-o", str(out), "--report",
                   str(tmp_path / "r.json"), "--on-not-star", "raise", *FAST])
        err = capsys.readouterr().err.strip()
        assert rc == 1, name
        assert err.startswith(f"o3d-cpun: error: {tmp_path / name}:") and match in err, err
        assert len(err.splitlines()) == 1
        assert not out.exists() and not (tmp_path / "r.json").exists()
    assert not temp_files(tmp_path)


def test_not_star_shaped_is_a_warning_by_default(tmp_path, capsys):
    p, _ = shapes.sphere(1500, seed=2)
    cut = shapes.cut_cap(p, [0, 1, 1], np.radians(40))
    write(tmp_path / "nested.xyz", np.vstack([p[~cut], 0.4 * p[~cut]]))
    assert main(["complete", str(tmp_path / "nested.xyz"), "-o", str(tmp_path / "o.ply"),
                 *FAST]) == 0
    assert f"warning: {tmp_path / 'nested.xyz'}: " in capsys.readouterr().err


# --- planning ---------------------------------------------------------------------------

def test_plan_mirrors_the_tree_globs_and_clashes(tmp_path):
    for rel in ("scans/a/x.ply", "scans/a/b/y.pcd", "scans/z.xyz", "scans/z.pcd",
                "other/w.ply", "scans/.hidden/h.ply"):
        write(tmp_path / rel, cloud(0, 200))
    (tmp_path / "scans" / "notes.txt").write_text("not a cloud")
    out = tmp_path / "scans" / "done"                      # inside the input: never an input
    write(out / "old.ply", cloud(0, 200))
    jobs = plan_jobs([tmp_path / "scans"], out)
    rel = {j.rel: Path(j.output).relative_to(out).as_posix() for j in jobs}
    assert rel == {"a/x.ply": "a/x.ply", "a/b/y.pcd": "a/b/y.ply",
                   "z.xyz": "z.xyz.ply", "z.pcd": "z.pcd.ply"}
    assert all(j.report == j.output[:-4] + ".report.json" for j in jobs)
    jobs = plan_jobs([str(tmp_path / "scans" / "**" / "*.ply"), tmp_path / "other" / "w.ply"],
                     tmp_path / "o", fmt="pcd")
    rel = sorted(Path(j.output).relative_to(tmp_path / "o").as_posix() for j in jobs)
    assert rel == ["other/w.pcd", "scans/a/x.pcd", "scans/done/old.pcd"]
    with pytest.raises(NoInputsError, match="no such file"):
        plan_jobs([tmp_path / "nope"], out)
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "readme.md").write_text("x")
    with pytest.raises(NoInputsError, match="no input files"):
        plan_jobs([tmp_path / "empty"], tmp_path / "o2")


def test_threads_per_worker_never_oversubscribes():
    assert [threads_per_worker(j, cores=2) for j in (1, 2, 3, 8)] == [2, 1, 1, 1]
    assert threads_per_worker(3, cores=16) == 5


# --- batches ----------------------------------------------------------------------------

def test_batch_of_20_with_2_corrupt_files_on_2_jobs(tmp_path, capsys):
    good, bad = make_tree(tmp_path / "in", 18)
    out = tmp_path / "out"
    rc = main(["batch", str(tmp_path / "in"), "--out", str(out), "--jobs", "2",
               "--progress", "log", *FAST])
    err = capsys.readouterr().err
    assert rc == 1
    assert "2 of 20 input(s) failed" in err and "[20/20]" in err
    outputs = sorted(out.rglob("*.ply"))
    assert len(outputs) == 18
    for g in good:                                       # the tree is mirrored
        rel = g.relative_to(tmp_path / "in").with_suffix(".ply")
        check_output(out / rel)
    rows = read_summary(out / "summary.csv")
    assert len(rows) == 20
    assert sorted(n for n, r in rows.items() if r["status"] == "failed") == \
        ["broken.ply", "noise.pcd"]
    for b in bad:
        r = rows[b.name]
        assert str(b) in r["error"] and r["error"].startswith("CloudFileError") and \
            r["output"] == ""
        assert not (out / b.relative_to(tmp_path / "in")).with_suffix(".ply").exists()
    for g in good:
        r = rows[g.name]
        rep = json.loads((out / g.relative_to(tmp_path / "in")).with_suffix("")
                         .with_suffix(".report.json").read_text())
        assert (int(r["points_in"]), int(r["points_added"])) == \
            (rep["points_in"], rep["points_added"])
        assert float(r["seconds"]) > 0
    assert not temp_files(out)


def test_a_file_finished_as_ctrl_c_arrives_counts_as_done(tmp_path, monkeypatch):
    # the race the subprocess Ctrl-C test hit under load: a worker writes a file's output
    # and report, the interrupt reaches the batch before the file's result does
    import o3d_cpun.batch as batch
    make_tree(tmp_path / "in", 3, corrupt=False)
    out = tmp_path / "out"
    jobs = plan_jobs([tmp_path / "in"], out)
    real = batch.run_job

    def finishes_then_interrupted(job, options):
        real(job, options)
        raise KeyboardInterrupt

    monkeypatch.setattr(batch, "run_job", finishes_then_interrupted)
    res = run_batch(jobs, FAST_CFG, workers=0, progress="none", summary=out / "s.csv")
    assert res.interrupted
    assert [o.status for o in res.outcomes] == ["done", "interrupted", "interrupted"]
    rows = read_summary(out / "s.csv")
    assert sum(r["status"] == "done" for r in rows.values()) == len(complete_outputs(out)) == 1
    assert res.outcomes[0].points_in > 0 and res.outcomes[0].output == jobs[0].output


def test_resume_redoes_exactly_the_incomplete(tmp_path, capsys):
    good, _ = make_tree(tmp_path / "in", 5, corrupt=False)
    out = tmp_path / "out"
    jobs = plan_jobs([tmp_path / "in"], out)
    res = run_batch(jobs, FAST_CFG, workers=0, progress="bar", summary=out / "s.csv")
    assert res.counts["done"] == 5 and "o3d-cpun" in capsys.readouterr().err   # a tqdm bar
    opts = JobOptions(FAST_CFG)
    assert all(is_complete(j, opts) for j in jobs)
    # damage: no report; a report cut in half; an output that is not the one reported;
    # a report naming another output
    Path(jobs[0].report).unlink()
    r1 = Path(jobs[1].report)
    r1.write_text(r1.read_text()[:100])
    with open(jobs[2].output, "ab") as f:
        f.write(b"\0")
    r3 = Path(jobs[3].report)
    r3.write_text(json.dumps({**json.loads(r3.read_text()), "output": "other.ply"}))
    before = Path(jobs[4].output).stat().st_mtime_ns
    res = run_batch(jobs, FAST_CFG, workers=0, resume=True, progress="none",
                    summary=out / "s.csv")
    assert [o.status for o in res.outcomes] == ["done"] * 4 + ["skipped"]
    assert Path(jobs[4].output).stat().st_mtime_ns == before
    for j in jobs:
        check_output(Path(j.output))
    # another configuration: nothing is complete for it
    assert not any(is_complete(j, JobOptions(FAST_CFG.replace(seed=1))) for j in jobs)
    assert is_complete(jobs[0], JobOptions(FAST_CFG.replace(threads=2)))     # threads aside
    # a report written before a field existed counts it at its default (the code that
    # wrote it behaved so); one naming a field the code does not have differs
    rep = json.loads(Path(jobs[4].report).read_text())
    del rep["config"]["auto_shift"]
    Path(jobs[4].report).write_text(json.dumps(rep))
    assert is_complete(jobs[4], JobOptions(FAST_CFG))
    assert not is_complete(jobs[4], JobOptions(FAST_CFG.replace(auto_shift=2.0)))
    rep["config"]["retired_field"] = 1
    Path(jobs[4].report).write_text(json.dumps(rep))
    assert not is_complete(jobs[4], JobOptions(FAST_CFG))


def test_a_running_batch_keeps_its_summary_current(tmp_path, monkeypatch):
    import o3d_cpun.batch as batch
    monkeypatch.setattr(batch, "SUMMARY_EVERY_S", -1.0)
    make_tree(tmp_path / "in", 3, corrupt=False)
    jobs = plan_jobs([tmp_path / "in"], tmp_path / "out")
    seen = []

    def progress(outcome, k, n):
        if (tmp_path / "s.csv").exists():
            seen.append(sorted(r["status"] for r in read_summary(tmp_path / "s.csv").values()))

    run_batch(jobs, FAST_CFG, workers=0, progress=progress, summary=tmp_path / "s.csv")
    assert seen == [["done", "pending", "pending"], ["done", "done", "pending"]]
    assert [r["status"] for r in read_summary(tmp_path / "s.csv").values()] == ["done"] * 3


def test_killed_batch_leaves_complete_outputs_and_resume_finishes(tmp_path):
    good, bad = make_tree(tmp_path / "in", 18)
    out = tmp_path / "out"
    args = ["batch", "in", "--out", "out", "--jobs", "2", "--progress", "log", *STEADY]
    proc = cli(*args, cwd=tmp_path)
    wait_for_reports(out, 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)                  # the batch and its workers, at once
    proc.communicate()
    # every output present parses fully; those with a report match it
    for o in out.rglob("*.ply"):
        assert check_file(o) > 0
        if o.with_name(o.stem + ".report.json").exists():
            check_output(o)
    finished = complete_outputs(out)
    assert 3 <= len(finished) < 18, "killed too late to test anything"
    proc = cli(*args, "--resume", cwd=tmp_path)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 1, err
    assert f"{len(finished)} of 20 file(s) already complete" in err
    rows = read_summary(out / "summary.csv")
    status = {Path(r["input"]).with_suffix(".ply").as_posix().removeprefix("in/"): r["status"]
              for r in rows.values()}
    for rel, mtime in finished.items():                  # not redone: untouched
        assert status[rel] == "skipped" and (out / rel).stat().st_mtime_ns == mtime
    assert sum(s == "done" for s in status.values()) == 18 - len(finished)
    assert sum(s == "failed" for s in status.values()) == 2
    assert len(list(out.rglob("*.ply"))) == 18
    for o in out.rglob("*.ply"):
        check_output(o)
    assert not temp_files(out)


def _workers_of(pid: int) -> list[int]:
    """Child processes of ``pid`` that are multiprocessing spawn workers."""
    kids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            ppid = int((d / "stat").read_text().rsplit(")", 1)[1].split()[1])
            cmd = (d / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmd:
            kids.append(int(d.name))
    return kids


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_killed_worker_costs_no_file(tmp_path):
    make_tree(tmp_path / "in", 9)
    out = tmp_path / "out"
    proc = cli("batch", "in", "--out", "out", "--jobs", "2", "--progress", "log", *STEADY,
               cwd=tmp_path)
    wait_for_reports(out, 2, proc)
    workers = _workers_of(proc.pid)
    assert len(workers) == 2
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=600)
    assert proc.returncode == 1, err                     # the two corrupt files only
    rows = read_summary(out / "summary.csv")
    assert sorted(n for n, r in rows.items() if r["status"] == "failed") == \
        ["broken.ply", "noise.pcd"]
    assert len(list(out.rglob("*.ply"))) == 9
    for o in out.rglob("*.ply"):
        check_output(o)
    assert not temp_files(out)


def test_ctrl_c_stops_cleanly(tmp_path):
    make_tree(tmp_path / "in", 12, corrupt=False)
    out = tmp_path / "out"
    proc = cli("batch", "in", "--out", "out", "--jobs", "2", "--progress", "log", *STEADY,
               cwd=tmp_path)
    wait_for_reports(out, 1, proc)
    os.killpg(proc.pid, signal.SIGINT)                   # what Ctrl-C sends
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "rerun with --resume" in err
    rows = read_summary(out / "summary.csv")
    assert len(rows) == 12
    assert {r["status"] for r in rows.values()} <= {"done", "interrupted"}
    assert any(r["status"] == "interrupted" for r in rows.values())
    assert sum(r["status"] == "done" for r in rows.values()) == len(complete_outputs(out))
    for o in out.rglob("*.ply"):
        assert check_file(o) > 0
    assert not temp_files(out)


# --- Dask ---------------------------------------------------------------------------------

def _comparable(report: dict) -> dict:
    r = {k: v for k, v in report.items() if k not in ("seconds", "threads", "config")}
    r["fit"] = {k: v for k, v in r["fit"].items() if k != "training_seconds"}
    r["config"] = {k: v for k, v in report["config"].items() if k != "threads"}
    return r


def test_dask_and_local_runs_give_identical_outputs(tmp_path):
    distributed = pytest.importorskip("distributed")
    good, bad = make_tree(tmp_path / "in", 4)
    bad[1].unlink()                                      # 4 good files and 1 corrupt one
    # threads from the worker count (1 each on 2 cores, here and on the cluster), or pinned
    auto = FAST[:-2]
    runs = {"local": ["--jobs", "2"],
            "one": ["--jobs", "1", "--threads", str(threads_per_worker(2))]}
    for name, extra in runs.items():
        assert main(["batch", str(tmp_path / "in"), "--out", str(tmp_path / name), *extra,
                     "--progress", "none", *auto]) == 1
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        assert main(["batch", str(tmp_path / "in"), "--out", str(tmp_path / "dask"),
                     "--dask-scheduler", cluster.scheduler_address, "--progress", "none",
                     *auto]) == 1
    ref = tmp_path / "local"
    names = sorted(p.relative_to(ref) for p in ref.rglob("*.ply"))
    assert len(names) == 4
    for other in ("dask", "one"):
        assert sorted(p.relative_to(tmp_path / other)
                      for p in (tmp_path / other).rglob("*.ply")) == names
        for n in names:
            assert (ref / n).read_bytes() == (tmp_path / other / n).read_bytes(), (other, n)
            a = json.loads((ref / n).with_suffix(".report.json").read_text())
            b = json.loads((tmp_path / other / n).with_suffix(".report.json").read_text())
            assert _comparable(a) == _comparable(b)
            assert a["threads"] == b["threads"] == threads_per_worker(2)
        s1, s2 = read_summary(ref / "summary.csv"), read_summary(tmp_path / other /
                                                                "summary.csv")
        assert {k: r["status"] for k, r in s1.items()} == {k: r["status"] for k, r in s2.items()}


def test_a_pool_that_never_reports_a_dead_worker_counts_as_broken(tmp_path, monkeypatch):
    # cpython gh-125451: the executor's manager thread can wedge after a worker is killed,
    # so its futures never finish; the batch must notice the death itself and move on
    import o3d_cpun.batch as batch
    from collections import deque
    make_tree(tmp_path / "in", 2, corrupt=False)
    jobs = plan_jobs([tmp_path / "in"], tmp_path / "out")
    monkeypatch.setattr(batch, "WEDGE_CHECK_S", 0.05)
    monkeypatch.setattr(batch, "wait", lambda running, timeout, return_when: (set(), set()))
    monkeypatch.setattr(batch, "_a_worker_died", lambda pool: True)
    t = time.monotonic()
    lost = batch._pool_pass(jobs, deque(range(len(jobs))), JobOptions(FAST_CFG), 2,
                            lambda i, outcome: None)
    assert sorted(lost) == list(range(len(jobs)))
    assert time.monotonic() - t < 60


def test_exit_is_immediate_only_when_a_manager_thread_is_wedged(monkeypatch):
    import threading

    import o3d_cpun.batch as batch
    calls = []
    monkeypatch.setattr(batch.os, "_exit", lambda status: calls.append(("_exit", status)))
    monkeypatch.setattr(batch, "WEDGED_MANAGERS", [])
    with pytest.raises(SystemExit) as e:
        batch.exit_status(1)
    assert e.value.code == 1 and not calls
    stop = threading.Event()
    alive = threading.Thread(target=stop.wait, daemon=True)
    alive.start()
    monkeypatch.setattr(batch, "WEDGED_MANAGERS", [alive])
    try:
        with pytest.raises(SystemExit):      # the mocked _exit returns; the real one does not
            batch.exit_status(3)
    finally:
        stop.set()
    assert calls == [("_exit", 3)]


def test_training_bar_says_which_fit_it_shows(monkeypatch, capsys):
    """On a terminal the CLI's training bar follows the epochs; when they start over (the
    re-centred fit of recenter_rounds, a retried fit) it names the fit instead of
    silently running backwards. Off a terminal there is no bar."""
    from o3d_cpun.cli import _training_bar
    args = build_parser().parse_args(["complete", "in.ply", "-o", "out.ply"])
    cfg = CompletionConfig(epochs=50)
    with _training_bar(args, cfg) as progress:
        assert progress is None                     # captured stderr is not a terminal
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    bar = _training_bar(args, cfg)
    with bar as progress:
        for epoch in range(1, 51):
            progress(epoch, 50, 0.1)
        assert bar.bar.n == 50 and bar.bar.desc == "training"
        for epoch in range(1, 21):
            progress(epoch, 50, 0.05)
        assert bar.bar.n == 20 and bar.bar.desc.startswith("training (fit 2)")
