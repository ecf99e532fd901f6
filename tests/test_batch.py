"""``o3d-cpun batch``: every input its own output, the whole plan checked before the first
fit, a failed file a failed row, the summary always written and safe to open in a
spreadsheet, resume by content, workers that end with their batch, Dask."""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from o3d_cpun.batch.runner import (JobOptions, NoInputsError, OutputPathError, check_plan,
                                   is_complete, plan_jobs, run_batch, threads_per_worker)
from o3d_cpun.cli.commands import EXIT_USAGE, main
from o3d_cpun.io import check_file

from .test_cli import (FAST, FAST_CFG, STEADY, cli, cloud, sha, snapshot, temp_files, write,
                       o3d)
from .test_jobs import read_only_folder, unprivileged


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


def check_output(out: Path) -> dict:
    """Assert that an output parses fully and agrees with its report; returns the report."""
    assert check_file(out) > 0                       # the size matches what the header declares
    t = o3d.t.io.read_point_cloud(str(out))
    n = t.point.positions.shape[0]
    rep = json.loads(out.with_name(out.stem + ".report.json").read_text())
    assert rep["output"] == out.name
    assert rep["output_sha256"] == sha(out) and rep["output_bytes"] == out.stat().st_size
    assert n == rep["points_out"] == rep["points_valid"] + rep["points_added"]
    done = t.point.scalar_completed.numpy().ravel()
    assert done.sum() == rep["points_added"] > 0
    assert not done[:rep["points_valid"]].any()
    conf = t.point.scalar_confidence.numpy().ravel()
    assert np.all((conf >= 0) & (conf <= 1)) and np.all(conf[done == 0] == 1)
    return rep


def read_summary(path: Path) -> dict[str, dict]:
    with open(path, newline="") as f:
        return {Path(r["input"]).name: r for r in csv.DictReader(f)}


def complete_outputs(out: Path) -> dict[str, int]:
    """Outputs whose report is complete: name -> mtime_ns."""
    done = {}
    for rep in out.rglob("*.report.json"):
        o = rep.with_name(rep.name.replace(".report.json", ".ply"))
        done[str(o.relative_to(out))] = o.stat().st_mtime_ns
    return done


def wait_for_reports(out: Path, k: int, proc, timeout: float = 300) -> None:
    t = time.monotonic()
    while len(list(out.rglob("*.report.json"))) < k:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() - t < timeout, "the batch made no progress"
        time.sleep(0.05)


def _stat(pid: int) -> list[str] | None:
    try:
        return (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def _workers_of(pid: int) -> list[int]:
    """Child processes of ``pid`` that are multiprocessing spawn workers."""
    kids = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        s = _stat(int(d.name))
        try:
            cmd = (d / "cmdline").read_bytes()
        except OSError:
            continue
        if s and int(s[1]) == pid and b"spawn_main" in cmd:
            kids.append(int(d.name))
    return kids


def _alive(pids: list[int]) -> list[int]:
    """Those of ``pids`` still running (a zombie waiting to be reaped has ended)."""
    return [p for p in pids if (s := _stat(p)) is not None and s[0] != "Z"]


def rels(jobs, out: Path) -> dict[str, str]:
    return {j.rel: Path(j.output).relative_to(out).as_posix() for j in jobs}


# --- planning ---------------------------------------------------------------------------

def test_plan_mirrors_the_tree_globs_and_clashes(tmp_path):
    for rel in ("scans/a/x.ply", "scans/a/b/y.pcd", "scans/z.xyz", "scans/z.pcd",
                "other/w.ply", "scans/.hidden/h.ply"):
        write(tmp_path / rel, cloud(0, 200))
    (tmp_path / "scans" / "notes.txt").write_text("not a cloud")
    out = tmp_path / "scans" / "done"                      # inside the input: never an input
    write(out / "old.ply", cloud(0, 200))
    jobs = plan_jobs([tmp_path / "scans"], out)
    assert rels(jobs, out) == {"a/x.ply": "a/x.ply", "a/b/y.pcd": "a/b/y.ply",
                               "z.xyz": "z.xyz.ply", "z.pcd": "z.pcd.ply"}
    assert all(j.report == j.output[:-4] + ".report.json" for j in jobs)
    jobs = plan_jobs([str(tmp_path / "scans" / "**" / "*.ply"), tmp_path / "other" / "w.ply"],
                     tmp_path / "o", fmt="pcd")
    got = sorted(Path(j.output).relative_to(tmp_path / "o").as_posix() for j in jobs)
    assert got == ["other/w.pcd", "scans/a/x.pcd", "scans/done/old.pcd"]
    with pytest.raises(NoInputsError, match="no such file"):
        plan_jobs([tmp_path / "nope"], out)
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "readme.md").write_text("x")
    with pytest.raises(NoInputsError, match="no input files"):
        plan_jobs([tmp_path / "empty"], tmp_path / "o2")


def test_names_that_would_share_an_output_each_get_their_own(tmp_path):
    for name in ("a.ply", "a.pcd", "a.ply.pcd", "b.xyz", "b.xyz.ply"):
        (tmp_path / "in" / name).parent.mkdir(exist_ok=True)
        (tmp_path / "in" / name).write_text("x")
    out = tmp_path / "out"
    got = rels(plan_jobs([tmp_path / "in"], out), out)
    assert got == {"a.ply": "a.ply.ply", "a.pcd": "a.pcd.ply", "a.ply.pcd": "a.ply.pcd.ply",
                   "b.xyz": "b.ply", "b.xyz.ply": "b.xyz.ply"}


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["", "d/", "d/e/"]),
                          st.sampled_from(["a", "a.ply", "a.pcd", "b.xyz", "A", "a.mesh",
                                           "index", "a.report"]),
                          st.sampled_from([".ply", ".pcd", ".xyz", ".obj"])),
                min_size=1, max_size=12, unique=True),
       st.booleans(), st.booleans(), st.booleans())
def test_every_input_gets_its_own_output_named_after_its_path(tmp_path_factory, names,
                                                              previews, html, meshes):
    root = tmp_path_factory.mktemp("tree")
    for folder, stem, suffix in names:
        (root / "in" / folder).mkdir(parents=True, exist_ok=True)
        (root / "in" / folder / (stem + suffix)).write_text("x")
    jobs = plan_jobs([root / "in"], root / "out", previews=previews, html=html,
                     meshes=meshes)
    files = [p for j in jobs for _, p in j.outputs()]
    assert len(set(files)) == len(files) == (2 + previews + html + meshes) * len(set(names))
    assert str(root / "out" / "index.html") not in files           # the index's own path
    for j in jobs:
        o = Path(j.output).relative_to(root / "out").as_posix()
        assert o in (str(Path(j.rel).with_suffix("")) + ".ply", j.rel + ".ply")
        base = j.output[:-len(".ply")]
        assert (j.html, j.mesh) == (base + ".html" if html else None,
                                    base + ".mesh.ply" if meshes else None)


def test_a_mesh_or_page_never_takes_another_inputs_name(tmp_path):
    for name in ("x.ply", "x.mesh.xyz", "index.pcd", "sub/index.ply"):
        (tmp_path / "in" / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "in" / name).write_text("x")
    out = tmp_path / "out"
    jobs = {j.rel: j for j in plan_jobs([tmp_path / "in"], out, html=True, meshes=True)}
    # x.mesh.xyz would be x.mesh.ply, the mesh of x.ply: both keep their whole name
    assert Path(jobs["x.ply"].mesh) == out / "x.ply.mesh.ply"
    assert Path(jobs["x.mesh.xyz"].output) == out / "x.mesh.xyz.ply"
    # index.html at the top is the batch's index; below it the name is free
    assert Path(jobs["index.pcd"].html) == out / "index.pcd.html"
    assert Path(jobs["sub/index.ply"].html) == out / "sub" / "index.html"
    plain = {j.rel: j for j in plan_jobs([tmp_path / "in"], out)}      # no extras: no clash
    assert Path(plain["x.ply"].output) == out / "x.ply"
    assert Path(plain["index.pcd"].output) == out / "index.ply"


def test_a_symlink_is_named_after_its_own_path_not_its_target(tmp_path):
    write(tmp_path / "elsewhere" / "b.ply", cloud(0, 200))
    write(tmp_path / "in" / "b.ply", cloud(1, 200))
    (tmp_path / "in" / "sub").mkdir()
    (tmp_path / "in" / "sub" / "link.ply").symlink_to(tmp_path / "elsewhere" / "b.ply")
    (tmp_path / "in" / "top.ply").symlink_to(tmp_path / "elsewhere" / "b.ply")
    out = tmp_path / "out"
    jobs = plan_jobs([tmp_path / "in"], out)
    assert rels(jobs, out) == {"b.ply": "b.ply", "sub/link.ply": "sub/link.ply",
                               "top.ply": "top.ply"}
    # an explicit link argument: its own name too
    jobs = plan_jobs([tmp_path / "in" / "top.ply"], out)
    assert rels(jobs, out) == {"top.ply": "top.ply"}


def test_an_input_folder_at_or_inside_out_is_refused(tmp_path, capsys):
    write(tmp_path / "in" / "a.ply", cloud(0, 200))
    (tmp_path / "in" / "link.ply").symlink_to(tmp_path / "elsewhere.ply")
    write(tmp_path / "elsewhere.ply", cloud(1, 200))
    before = snapshot(tmp_path)
    with pytest.raises(OutputPathError, match="is --out .* or lies inside it"):
        plan_jobs([tmp_path / "in"], tmp_path / "in")
    assert main(["batch", str(tmp_path / "in"), "--out", str(tmp_path), *FAST]) == EXIT_USAGE
    assert "lies inside it" in capsys.readouterr().err
    with pytest.raises(OutputPathError, match="the input lies inside --out"):
        plan_jobs([tmp_path / "in" / "a.ply"], tmp_path / "in")
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize("case", ["summary_is_input", "summary_is_config", "output_is_link",
                                  "summary_is_output", "output_is_folder", "summary_is_folder",
                                  "file_in_the_way", "summary_is_the_review_index",
                                  "a_review_page_may_not_replace_an_input",
                                  "a_mesh_is_a_folder"])
def test_batch_refuses_a_plan_that_would_replace_an_input_before_any_work(tmp_path, capsys,
                                                                         case):
    make_tree(tmp_path / "in", 3, corrupt=False)
    (tmp_path / "c.toml").write_text("epochs = 30\n")
    out = tmp_path / "out"
    args = ["batch", str(tmp_path / "in"), "--out", str(out), "--config",
            str(tmp_path / "c.toml"), "--jobs", "0", *FAST]
    if case == "summary_is_input":
        args += ["--summary", str(tmp_path / "in" / "a" / "s00.ply")]
    elif case == "summary_is_config":
        args += ["--summary", str(tmp_path / "c.toml")]
    elif case == "output_is_link":                  # an old output replaced by a link
        (out / "a").mkdir(parents=True)
        (out / "a" / "s00.ply").symlink_to(tmp_path / "in" / "b" / "s01.pcd")
    elif case == "summary_is_output":
        args += ["--summary", str(out / "a" / "s00.report.json")]
    elif case == "output_is_folder":
        (out / "b" / "s01.ply").mkdir(parents=True)
    elif case == "summary_is_folder":
        (tmp_path / "sfolder").mkdir()
        args += ["--summary", str(tmp_path / "sfolder")]
    elif case == "summary_is_the_review_index":
        args += ["--html", "--summary", str(out / "index.html")]
    elif case == "a_review_page_may_not_replace_an_input":   # an old page replaced by a link
        (out / "a").mkdir(parents=True)
        (out / "a" / "s00.html").symlink_to(tmp_path / "c.toml")
        args += ["--html"]
    elif case == "a_mesh_is_a_folder":
        (out / "b" / "s01.mesh.ply").mkdir(parents=True)
        args += ["--mesh"]
    else:
        out.mkdir()
        (out / "b").write_text("a file where the folder b/ of the tree goes")
    before = snapshot(tmp_path)
    rc = main(args)
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE, err
    assert err.startswith("o3d-cpun: error:") and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    assert snapshot(tmp_path) == before                   # no fit ran: nothing written


def test_a_read_only_out_is_refused_before_the_first_fit(tmp_path):
    make_tree(tmp_path / "in", 2, corrupt=False)
    read_only_folder(tmp_path / "out")
    proc = cli("batch", "in", "--out", "out", *FAST, cwd=tmp_path, prefix=unprivileged([]))
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == EXIT_USAGE, err
    assert "cannot write in" in err and "Traceback" not in err
    assert "1 input file(s)" not in err and "done" not in err       # it never started
    assert list((tmp_path / "out").iterdir()) == []


def test_check_plan_probes_every_output_folder(tmp_path):
    make_tree(tmp_path / "in", 3, corrupt=False)
    jobs = plan_jobs([tmp_path / "in"], tmp_path / "out")
    check_plan(jobs, tmp_path / "out" / "summary.csv")
    assert not (tmp_path / "out").exists()                 # the check creates nothing
    with pytest.raises(OutputPathError, match="never replaces an input"):
        check_plan(jobs, tmp_path / "s.csv", also_inputs=[tmp_path / "s.csv"])


# --- running ----------------------------------------------------------------------------

def test_a_batch_with_2_corrupt_files_on_2_jobs_fails_only_those(tmp_path, capsys):
    good, bad = make_tree(tmp_path / "in", 4)
    out = tmp_path / "out"
    rc = main(["batch", str(tmp_path / "in"), "--out", str(out), "--jobs", "2",
               "--progress", "log", *FAST])
    err = capsys.readouterr().err
    assert rc == 1
    assert "2 of 6 input(s) failed" in err and "[6/6]" in err
    assert len(sorted(out.rglob("*.ply"))) == 4
    for g in good:                                       # the tree is mirrored
        check_output(out / g.relative_to(tmp_path / "in").with_suffix(".ply"))
    rows = read_summary(out / "summary.csv")
    assert len(rows) == 6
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
        # the completed points' median estimated error, in % of the diagonal
        assert float(r["estimated_error"]) == pytest.approx(
            100 * rep["fit"]["error_estimate"]["median"], rel=1e-3)
    assert not temp_files(out)


def test_a_job_that_fails_on_the_file_system_is_a_failed_row(tmp_path, monkeypatch):
    import o3d_cpun.batch.jobs as jobs_mod
    make_tree(tmp_path / "in", 3, corrupt=False)
    out = tmp_path / "out"
    jobs = plan_jobs([tmp_path / "in"], out)
    real = jobs_mod._write_cloud

    def disk_full_for_one(path, result, options, name=""):
        # written under a temporary name beside the output, renamed once all is written
        if Path(path).name.startswith("." + Path(jobs[1].output).stem + "."):
            real(path, result, options)            # written, then the disk fills up
            raise OSError(28, "No space left on device")
        real(path, result, options)

    monkeypatch.setattr(jobs_mod, "_write_cloud", disk_full_for_one)
    res = run_batch(jobs, FAST_CFG, workers=0, progress="none", summary=out / "s.csv")
    assert [o.status for o in res.outcomes] == ["done", "failed", "done"]
    assert "No space left on device" in res.outcomes[1].error
    rows = read_summary(out / "s.csv")
    assert [r["status"] for r in rows.values()] == ["done", "failed", "done"]
    assert not Path(jobs[1].output).exists() and not Path(jobs[1].report).exists()


def test_the_summary_is_written_even_when_its_folder_breaks_mid_run(tmp_path, monkeypatch):
    import o3d_cpun.batch.runner as batch
    make_tree(tmp_path / "in", 2, corrupt=False)
    jobs = plan_jobs([tmp_path / "in"], tmp_path / "out")
    summary = tmp_path / "sums" / "s.csv"
    monkeypatch.setattr(batch, "SUMMARY_EVERY_S", -1.0)
    seen = []

    def break_the_folder(outcome, k, n):
        seen.append(k)
        if k == 1:                         # the folder is replaced by a file mid-run
            if summary.parent.exists():
                shutil.rmtree(summary.parent)
            summary.parent.write_text("in the way")

    res = run_batch(jobs, FAST_CFG, workers=0, progress=break_the_folder, summary=summary)
    assert seen == [1, 2]
    assert res.counts["done"] == 2 and res.summary is None
    assert str(summary) in res.summary_error and "cannot be written" in res.summary_error


def test_a_file_finished_as_ctrl_c_arrives_counts_as_done(tmp_path, monkeypatch):
    # a worker writes a file's output and report, the interrupt reaches the batch before
    # the file's result does
    import o3d_cpun.batch.runner as batch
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


def test_summary_cells_never_start_a_spreadsheet_formula(tmp_path, monkeypatch):
    names = ["=HYPERLINK(1).ply", "+cmd.ply", "-2.ply", "@sum.ply", "plain.ply"]
    (tmp_path / "in").mkdir()
    for n in names:
        (tmp_path / "in" / n).write_bytes(b"ply\nnot really\n")        # each one fails
    monkeypatch.chdir(tmp_path / "in")
    jobs = plan_jobs(["*.ply"], tmp_path / "out")           # inputs spelt as file names
    run_batch(jobs, FAST_CFG, workers=0, progress="none", summary=tmp_path / "s.csv")
    with open(tmp_path / "s.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["input"] for r in rows) == sorted(
        n if n == "plain.ply" else "'" + n for n in names)
    for r in rows:
        for c in r.values():
            assert not c.startswith(("=", "+", "-", "@")), c


def test_a_cloud_without_holes_is_a_done_row_that_says_why(tmp_path):
    from o3d_cpun.core.evaluation import shapes
    p, _ = shapes.sphere(4000, seed=3)
    write(tmp_path / "in" / "whole.ply", p)
    write(tmp_path / "in" / "cut.ply", cloud(1))
    out = tmp_path / "out"
    assert main(["batch", str(tmp_path / "in"), "--out", str(out), "--jobs", "0",
                 *FAST, "-q"]) == 0
    rows = read_summary(out / "summary.csv")
    assert rows["whole.ply"]["status"] == "done" and rows["whole.ply"]["points_added"] == "0"
    assert rows["whole.ply"]["note"].startswith("nothing to complete: no missing region found")
    assert rows["cut.ply"]["note"] == "" and int(rows["cut.ply"]["points_added"]) > 0


def test_batch_html_writes_an_index_linking_every_page(tmp_path, capsys):
    from o3d_cpun.review.page import page_row
    good, bad = make_tree(tmp_path / "in", 2)
    bad[1].unlink()                                        # 2 good files, 1 corrupt
    out = tmp_path / "out"
    args = ["batch", str(tmp_path / "in"), "--out", str(out), "--jobs", "0", "--html",
            "--mesh", *FAST]
    assert main([*args, "-q"]) == 1                        # the corrupt file failed
    index = (out / "index.html").read_text(encoding="utf-8")
    for rel in ("a/s00", "b/s01"):
        assert f'href="{rel}.html"' in index               # relative: the folder moves whole
        row = page_row(out / f"{rel}.html")
        rep = json.loads((out / f"{rel}.report.json").read_text())
        assert row["points_added"] == rep["points_added"] > 0
        assert rep["html_sha256"] == sha(out / f"{rel}.html")
        assert o3d.io.read_triangle_mesh(str(out / f"{rel}.mesh.ply")).has_triangles()
        assert rep["mesh_sha256"] == sha(out / f"{rel}.mesh.ply")
    assert "a/broken.ply" in index and "CloudFileError" in index
    # the pages share one plotly script beside the index: a page is the cloud and its
    # report, not 4.8 MB of JavaScript each
    assert (out / "plotly.min.js").stat().st_size > 3_000_000
    for rel, up in (("a/s00", "../"), ("b/s01", "../")):
        page = (out / f"{rel}.html").read_text(encoding="utf-8")
        assert f'src="{up}plotly.min.js"' in page and len(page) < 1_000_000
    assert not (out / "a" / "broken.html").exists() and not temp_files(out)
    # resumed files keep their pages; a missing page is a file to redo
    (out / "b" / "s01.html").unlink()
    page = (out / "a" / "s00.html").stat().st_mtime_ns
    assert main([*args, "--resume", "--progress", "none"]) == 1
    rows = read_summary(out / "summary.csv")
    assert (rows["s00.ply"]["status"], rows["s01.pcd"]["status"]) == ("skipped", "done")
    assert (out / "a" / "s00.html").stat().st_mtime_ns == page
    index = (out / "index.html").read_text(encoding="utf-8")
    assert 'href="a/s00.html"' in index and 'href="b/s01.html"' in index
    assert f"review: {out / 'index.html'}" in capsys.readouterr().err


# --- resume -----------------------------------------------------------------------------

def test_resume_redoes_exactly_the_incomplete(tmp_path, capsys):
    make_tree(tmp_path / "in", 5, corrupt=False)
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
    # another configuration or other colours: nothing is complete for them
    assert not any(is_complete(j, JobOptions(FAST_CFG.replace(seed=1))) for j in jobs)
    assert not is_complete(jobs[0], JobOptions(FAST_CFG, completed_color=(0.0, 1.0, 0.0)))
    assert is_complete(jobs[0], JobOptions(FAST_CFG.replace(threads=2)))     # threads aside
    # a report without a field counts it at its default; one naming a field the code
    # does not have differs
    rep = json.loads(Path(jobs[4].report).read_text())
    del rep["config"]["patience"]
    Path(jobs[4].report).write_text(json.dumps(rep))
    assert not is_complete(jobs[4], JobOptions(FAST_CFG))           # patience=100 is not 300
    assert is_complete(jobs[4], JobOptions(FAST_CFG.replace(patience=300)))
    rep["config"]["retired_field"] = 1
    Path(jobs[4].report).write_text(json.dumps(rep))
    assert not is_complete(jobs[4], JobOptions(FAST_CFG.replace(patience=300)))


def test_resume_redoes_an_input_edited_to_the_same_size(tmp_path):
    make_tree(tmp_path / "in", 2, corrupt=False)
    out = tmp_path / "out"
    jobs = plan_jobs([tmp_path / "in"], out)
    run_batch(jobs, FAST_CFG, workers=0, progress="none")
    src = Path(jobs[0].source)
    data = bytearray(src.read_bytes())
    data[-5] ^= 0x01                       # one bit of the last coordinate: same size
    src.write_bytes(bytes(data))
    assert not is_complete(jobs[0], JobOptions(FAST_CFG))
    assert is_complete(jobs[1], JobOptions(FAST_CFG))
    res = run_batch(jobs, FAST_CFG, workers=0, resume=True, progress="none")
    assert [o.status for o in res.outcomes] == ["done", "skipped"]
    rep = json.loads(Path(jobs[0].report).read_text())
    assert rep["input_sha256"] == sha(src)


def test_a_running_batch_keeps_its_summary_current(tmp_path, monkeypatch):
    import o3d_cpun.batch.runner as batch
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


# --- processes ----------------------------------------------------------------------------

def test_threads_per_worker_never_oversubscribes():
    assert [threads_per_worker(j, cores=2) for j in (1, 2, 3, 8)] == [2, 1, 1, 1]
    assert threads_per_worker(3, cores=16) == 5


def test_killed_batch_leaves_complete_outputs_and_resume_finishes(tmp_path):
    make_tree(tmp_path / "in", 6)
    out = tmp_path / "out"
    args = ["batch", "in", "--out", "out", "--jobs", "2", "--progress", "log", *STEADY]
    proc = cli(*args, cwd=tmp_path)
    wait_for_reports(out, 2, proc)
    os.killpg(proc.pid, signal.SIGKILL)                  # the batch and its workers, at once
    proc.communicate()
    for o in out.rglob("*.ply"):                         # every output present parses fully
        assert check_file(o) > 0
        if o.with_name(o.stem + ".report.json").exists():
            check_output(o)
    finished = complete_outputs(out)
    assert 2 <= len(finished) < 6, "killed too late to test anything"
    proc = cli(*args, "--resume", cwd=tmp_path)
    _, err = proc.communicate(timeout=900)
    assert proc.returncode == 1, err
    assert f"{len(finished)} of 8 file(s) already complete" in err
    rows = read_summary(out / "summary.csv")
    status = {Path(r["input"]).with_suffix(".ply").as_posix().removeprefix("in/"): r["status"]
              for r in rows.values()}
    for rel, mtime in finished.items():                  # not redone: untouched
        assert status[rel] == "skipped" and (out / rel).stat().st_mtime_ns == mtime
    assert sum(s == "done" for s in status.values()) == 6 - len(finished)
    assert sum(s == "failed" for s in status.values()) == 2
    assert len(list(out.rglob("*.ply"))) == 6
    for o in out.rglob("*.ply"):
        check_output(o)
    assert not temp_files(out)


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_workers_end_when_the_batch_is_killed_alone(tmp_path):
    make_tree(tmp_path / "in", 4, corrupt=False)
    proc = cli("batch", "in", "--out", "out", "--jobs", "2", "--progress", "log", *STEADY,
               cwd=tmp_path)
    workers: list[int] = []
    try:
        wait_for_reports(tmp_path / "out", 1, proc)       # the workers are at work
        workers = _workers_of(proc.pid)
        assert len(workers) == 2
        os.kill(proc.pid, signal.SIGKILL)                # the parent only, not its group
        proc.wait(timeout=60)         # not communicate(): live workers hold its pipes open
        deadline = time.monotonic() + 30
        while _alive(workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert _alive(workers) == [], "the workers outlived their batch"
    finally:
        for w in _alive(workers):
            os.kill(w, signal.SIGKILL)
        proc.stdout.close()
        proc.stderr.close()


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_a_killed_worker_costs_no_file(tmp_path):
    make_tree(tmp_path / "in", 4)
    out = tmp_path / "out"
    proc = cli("batch", "in", "--out", "out", "--jobs", "2", "--progress", "log", *STEADY,
               cwd=tmp_path)
    wait_for_reports(out, 2, proc)
    workers = _workers_of(proc.pid)
    assert len(workers) == 2
    os.kill(workers[0], signal.SIGKILL)
    _, err = proc.communicate(timeout=900)
    assert proc.returncode == 1, err                     # the two corrupt files only
    rows = read_summary(out / "summary.csv")
    assert sorted(n for n, r in rows.items() if r["status"] == "failed") == \
        ["broken.ply", "noise.pcd"]
    assert len(list(out.rglob("*.ply"))) == 4
    for o in out.rglob("*.ply"):
        check_output(o)
    assert not temp_files(out)


def test_ctrl_c_stops_cleanly(tmp_path):
    make_tree(tmp_path / "in", 4, corrupt=False)
    out = tmp_path / "out"
    proc = cli("batch", "in", "--out", "out", "--jobs", "2", "--progress", "log", *STEADY,
               cwd=tmp_path)
    wait_for_reports(out, 1, proc)
    os.killpg(proc.pid, signal.SIGINT)                   # what Ctrl-C sends
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "rerun with --resume" in err
    rows = read_summary(out / "summary.csv")
    assert len(rows) == 4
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
    good, bad = make_tree(tmp_path / "in", 2)
    bad[1].unlink()                                      # 2 good files and 1 corrupt one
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
    assert len(names) == 2
    for other in ("dask", "one"):
        assert sorted(p.relative_to(tmp_path / other)
                      for p in (tmp_path / other).rglob("*.ply")) == names
        for n in names:
            assert (ref / n).read_bytes() == (tmp_path / other / n).read_bytes(), (other, n)
            a = json.loads((ref / n).with_suffix(".report.json").read_text())
            b = json.loads((tmp_path / other / n).with_suffix(".report.json").read_text())
            assert _comparable(a) == _comparable(b)
            assert a["threads"] == b["threads"] == threads_per_worker(2)
        s1 = read_summary(ref / "summary.csv")
        s2 = read_summary(tmp_path / other / "summary.csv")
        assert {k: r["status"] for k, r in s1.items()} == {k: r["status"] for k, r in s2.items()}


def test_a_pool_that_never_reports_a_dead_worker_counts_as_broken(tmp_path, monkeypatch):
    # cpython gh-125451: the executor's manager thread can wedge after a worker is killed,
    # so its futures never finish; the batch must notice the death itself and move on
    import o3d_cpun.batch.pool as pool
    from collections import deque
    make_tree(tmp_path / "in", 2, corrupt=False)
    jobs = plan_jobs([tmp_path / "in"], tmp_path / "out")
    monkeypatch.setattr(pool, "WEDGE_CHECK_S", 0.05)
    monkeypatch.setattr(pool, "wait", lambda running, timeout, return_when: (set(), set()))
    monkeypatch.setattr(pool, "_a_worker_died", lambda pool: True)
    lost = pool._pool_pass(jobs, deque(range(len(jobs))), JobOptions(FAST_CFG), 2,
                            lambda i, outcome: None)
    assert sorted(lost) == list(range(len(jobs)))


def test_exit_is_immediate_only_when_a_manager_thread_is_wedged(monkeypatch):
    import threading

    import o3d_cpun.batch.pool as pool
    calls = []
    monkeypatch.setattr(pool.os, "_exit", lambda status: calls.append(("_exit", status)))
    monkeypatch.setattr(pool, "WEDGED_MANAGERS", [])
    with pytest.raises(SystemExit) as e:
        pool.exit_status(1)
    assert e.value.code == 1 and not calls
    stop = threading.Event()
    alive = threading.Thread(target=stop.wait, daemon=True)
    alive.start()
    monkeypatch.setattr(pool, "WEDGED_MANAGERS", [alive])
    try:
        with pytest.raises(SystemExit):      # the mocked _exit returns; the real one does not
            pool.exit_status(3)
    finally:
        stop.set()
    assert calls == [("_exit", 3)]


def test_a_line_break_in_a_file_name_stays_inside_its_summary_cell(tmp_path):
    from o3d_cpun.batch import Outcome, write_summary
    names = ["in/a\rb.ply", "in/c\nd.ply", "in/=\r=cmd().ply", "in/plain.ply"]
    outs = [Outcome(n, f"out/{i}.ply", "failed", error=f"CloudFileError: {n}: bad")
            for i, n in enumerate(names)]
    write_summary(tmp_path / "s.csv", outs)
    with open(tmp_path / "s.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["input"] for r in rows] == ["in/a\rb.ply", "in/c\nd.ply", "in/=\r=cmd().ply",
                                          "in/plain.ply"]
    assert rows[0]["error"].startswith("CloudFileError") and len(rows) == 4


def test_a_line_break_in_a_file_name_prints_no_line_of_its_own():
    from o3d_cpun.batch.runner import _describe, printable
    from o3d_cpun.batch import Outcome
    assert printable("a\nb\rc\td é") == "a\\nb\\rc\\td é"
    line = _describe(Outcome("x\n[2/2] fake.ply: done", "o.ply", "done", 10, 5, 1.0))
    assert "\n" not in line and line.startswith("x\\n[2/2] fake.ply: done: done")
