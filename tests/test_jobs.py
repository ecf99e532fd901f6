"""The job runner shared by ``complete`` and ``batch``: the guard that keeps outputs off
inputs and off each other, the JSON writer, messages in command-line spelling, the
nothing-to-complete note. No fitting here: these are checks made before any work."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from o3d_cpun.atomic import to_jsonable, write_json
from o3d_cpun.batch.jobs import (OutputPathError, check_outputs, cli_spelling,
                                 nothing_to_complete, one_line)

ROOT = Path(__file__).resolve().parents[1]


def unprivileged(cmd: list[str]) -> list[str]:
    """``cmd`` without the power to write into read-only folders: as root, through
    ``setpriv`` with CAP_DAC_OVERRIDE dropped (root ignores file modes otherwise)."""
    if os.geteuid() != 0:
        return cmd
    if shutil.which("setpriv") is None:
        pytest.skip("running as root without setpriv: a read-only folder cannot be made")
    return ["setpriv", "--bounding-set", "-dac_override", *cmd]


def read_only_folder(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True)
    path.chmod(0o555)
    return path


@pytest.fixture
def files(tmp_path):
    a = tmp_path / "in.ply"
    a.write_bytes(b"input")
    return tmp_path, a


@pytest.mark.parametrize("spelling", ["same", "dotted", "symlink", "hardlink", "via_link_dir"])
def test_an_output_that_is_an_input_is_refused(files, spelling):
    tmp, a = files
    if spelling == "same":
        out = a
    elif spelling == "dotted":
        out = tmp / "sub" / ".." / "in.ply"
        (tmp / "sub").mkdir()
    elif spelling == "symlink":
        out = tmp / "link.ply"
        out.symlink_to(a)
    elif spelling == "hardlink":
        out = tmp / "hard.ply"
        os.link(a, out)
    else:
        (tmp / "d").symlink_to(tmp, target_is_directory=True)
        out = tmp / "d" / "in.ply"
    with pytest.raises(OutputPathError, match="an output never replaces an input") as e:
        check_outputs([a], [("-o/--output", out)], probe=True)
    assert str(a) in str(e.value) and str(out) in str(e.value)
    assert a.read_bytes() == b"input"


@pytest.mark.parametrize("what", ["html", "mesh", "preview"])
def test_a_review_page_may_not_replace_an_input(files, what):
    # the page, the surface and the preview are outputs like the cloud: refused before
    # the input is read
    from o3d_cpun import CompletionConfig
    from o3d_cpun.batch.job import Job, JobOptions
    from o3d_cpun.batch.jobs import execute
    tmp, a = files
    job = Job(str(a), "in.ply", str(tmp / "out.ply"), **{what: str(tmp / "." / "in.ply")})
    assert (what, job.__dict__[what]) in job.outputs()
    with pytest.raises(OutputPathError, match=f"{what} .* is the input .*never replaces"):
        execute(job, JobOptions(CompletionConfig()))
    assert a.read_bytes() == b"input" and sorted(p.name for p in tmp.iterdir()) == ["in.ply"]


def test_an_input_given_through_a_link_is_protected_too(files):
    tmp, a = files
    link = tmp / "link.ply"
    link.symlink_to(a)
    with pytest.raises(OutputPathError, match="never replaces"):
        check_outputs([link], [("--report", a)])


def test_two_outputs_at_one_path_are_refused(files):
    tmp, a = files
    out = tmp / "out.ply"
    with pytest.raises(OutputPathError, match="are the same file: every output of a run"):
        check_outputs([a], [("-o/--output", out), ("--report", tmp / "x" / ".." / "out.ply")])
    check_outputs([a], [("-o/--output", out), ("--report", tmp / "out.json")], probe=True)


def test_an_output_that_is_a_folder_or_below_a_file_is_refused(files):
    tmp, a = files
    (tmp / "dir.ply").mkdir()
    with pytest.raises(OutputPathError, match="is a folder"):
        check_outputs([a], [("-o/--output", tmp / "dir.ply")])
    with pytest.raises(OutputPathError, match=f"{a} is a file, not a folder"):
        check_outputs([], [("report", a / "deeper" / "r.json")])


def test_a_missing_output_folder_is_fine_when_its_parent_is_writable(files):
    tmp, a = files
    check_outputs([a], [("output", tmp / "new" / "deeper" / "o.ply")], probe=True)
    assert not (tmp / "new").exists()                   # checking creates nothing
    assert sorted(p.name for p in tmp.iterdir()) == ["in.ply"]     # the probe is gone


def test_a_read_only_output_folder_is_refused(tmp_path):
    ro = read_only_folder(tmp_path / "ro")
    code = ("import sys; from o3d_cpun.batch.jobs import check_outputs, OutputPathError\n"
            "try:\n"
            f"    check_outputs([], [('--out', {str(ro / 'sub' / 'o.ply')!r})], probe=True)\n"
            "except OutputPathError as e:\n"
            "    print(e); sys.exit(3)\n")
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    r = subprocess.run(unprivileged([sys.executable, "-c", code]), env=env,
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 3, r.stderr
    assert f"cannot write in {ro}" in r.stdout and "Permission denied" in r.stdout
    assert list(ro.iterdir()) == []


def test_json_writer_turns_numpy_values_into_plain_json(tmp_path):
    data = {"epochs": np.int64(30), "share": np.float32(0.25), "flag": np.bool_(True),
            "grid": np.array([4, 8]), "nan": float("nan"), "inf": np.float64(np.inf),
            "pair": (np.int32(1), 2.5), "path": tmp_path / "x", "zero_d": np.array(1.5)}
    write_json(tmp_path / "r.json", data)
    back = json.loads((tmp_path / "r.json").read_text())
    assert back == {"epochs": 30, "share": 0.25, "flag": True, "grid": [4, 8], "nan": None,
                    "inf": None, "pair": [1, 2.5], "path": str(tmp_path / "x"),
                    "zero_d": 1.5}
    assert type(back["epochs"]) is int
    with pytest.raises(TypeError, match="a object value cannot be written as JSON"):
        to_jsonable({"x": object()})
    assert not math.isnan(to_jsonable([np.float16(1)])[0])


@pytest.mark.parametrize("message, spelt", [
    ("3 NaN point(s) (first at row 4); pass on_invalid='drop' to drop them",
     "3 NaN point(s) (first at row 4); pass --on-invalid drop to drop them"),
    ("12 valid point(s), fewer than min_points=50", "12 valid point(s), fewer than "
     "--min-points 50"),
    ("training diverged down to lr=0.005; try a smaller lr", "training diverged down to "
     "--lr 0.005; try a smaller lr"),
    ("CompletionConfig.epochs = -1 is invalid", "CompletionConfig.epochs = -1 is invalid"),
    ("path/with_points=3.ply: bad", "path/with_points=3.ply: bad"),
])
def test_messages_name_options_as_the_command_line_spells_them(message, spelt):
    assert cli_spelling(message) == spelt


def test_one_line_names_the_file_once_and_the_type():
    e = ValueError("a\n  multi-line   message about /abs/in.ply")
    assert one_line(e, "in.ply", "/abs/in.ply") == \
        "ValueError: a multi-line message about in.ply"
    assert one_line(OSError("disk full"), "x.ply") == "OSError: x.ply: disk full"


@pytest.mark.parametrize("report, note", [
    ({"points_added": 5, "regions": [{}]}, ""),
    ({"points_added": 0, "regions": [], "cells_missing": 0, "cells_total": 400},
     "nothing to complete: no missing region found (0 of 400 cells below the density "
     "threshold)"),
    ({"points_added": 0, "regions": [], "cells_missing": 3, "cells_total": 400},
     "nothing to complete: no missing region found (3 of 400 cells below the density "
     "threshold, but none forms a region (see --min-region-cells))"),
    ({"points_added": 0, "regions": [{}, {}], "cells_missing": 9, "cells_total": 400},
     "nothing to complete: 2 missing region(s) found but no point generated in them (see "
     "--density-scale and --max-new-points)"),
    ({"points_added": 0, "regions": [], "nothing_completed": "the core's own words"},
     "nothing to complete: the core's own words"),
    ({"points_added": 3, "regions": [{}], "nothing_completed": None}, ""),
])
def test_nothing_to_complete_says_why(report, note):
    assert nothing_to_complete(report) == note


@pytest.mark.parametrize("kind", ["fifo", "device", "dangling link", "link to a fifo"])
def test_an_output_that_is_no_regular_file_is_refused_and_left_as_it_is(tmp_path, kind):
    if kind == "device":
        p = Path("/dev/null")
    else:
        p = tmp_path / "out.json"
        if kind == "fifo":
            os.mkfifo(p)
        elif kind == "dangling link":
            p.symlink_to(tmp_path / "nowhere.json")
        else:
            os.mkfifo(tmp_path / "pipe")
            p.symlink_to(tmp_path / "pipe")
    words = {"fifo": "a FIFO", "device": "a character device",
             "dangling link": "a link to nothing", "link to a fifo": "a FIFO"}[kind]
    with pytest.raises(OutputPathError, match=f"--report {p} is {words}, not a regular file"):
        check_outputs([tmp_path / "in.ply"], [("--report", p)])
    assert p.is_symlink() == ("link" in kind)
    assert p.exists() or kind == "dangling link"


def test_the_atomic_writer_writes_through_a_link_and_refuses_a_fifo(tmp_path):
    from o3d_cpun.atomic import write_text
    target = tmp_path / "target.json"
    target.write_text("old")
    (tmp_path / "link.json").symlink_to(target)
    write_text(tmp_path / "link.json", "new")
    assert (tmp_path / "link.json").is_symlink() and target.read_text() == "new"
    os.mkfifo(tmp_path / "pipe.json")
    with pytest.raises(OSError, match="not a regular file"):
        write_text(tmp_path / "pipe.json", "x")
    import stat
    assert stat.S_ISFIFO(os.stat(tmp_path / "pipe.json").st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.json", "pipe.json",
                                                          "target.json"]
