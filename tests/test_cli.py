"""The command line: options from CompletionConfig (main shown, expert on request), one
file completed through the shared job runner, outputs that never replace inputs, the
documented exit codes. The batch has its own file (test_batch.py); the helpers here are
shared with it."""

from __future__ import annotations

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
from o3d_cpun.cli.commands import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE, UsageError,
                               build_parser, config_from_args, exit_code, main)
from o3d_cpun.config import config_fields
from o3d_cpun.core.evaluation import shapes
from o3d_cpun.errors import CloudFileError, ConfigError, InputError, TrainingDivergedError
from o3d_cpun.io import check_file

from .test_jobs import read_only_folder, unprivileged

o3d = pytest.importorskip("open3d")

ROOT = Path(__file__).resolve().parents[1]
#: Few epochs, one restart, small fits, one torch thread: a completion in about a second.
FAST = ["--epochs", "30", "--restarts", "1", "--max-fit-points", "300", "--patience", "100",
        "--strict", "--threads", "1"]
#: Slower files for the tests that must catch a run mid-way.
STEADY = [a if a != "30" else "300" for a in FAST]
FAST_CFG = CompletionConfig(epochs=30, restarts=1, max_fit_points=300, patience=100,
                            strict=True, threads=1)


# --- generated inputs (also used by test_batch.py) ----------------------------------------

def cloud(i: int, n: int = 1200) -> np.ndarray:
    """(k, 3) float64: a sphere or an ellipsoid with a 45-degree cap cut away (seeded)."""
    p, _ = (shapes.sphere if i % 2 else shapes.ellipsoid)(n, seed=i)
    a = 0.7 * i
    cut = shapes.cut_cap(p, [np.cos(a), np.sin(a), 0.6], np.radians(45))
    return p[~cut]


def thick_shell(n: int = 1500, seed: int = 2) -> np.ndarray:
    """(k, 3) float64: one connected piece that is not star-shaped about its centre: a
    sphere and a smaller one inside it, both opened by a 40-degree hole, joined at the
    hole's edge by a conical band (a hollow ball with a thick-walled opening)."""
    a, _ = shapes.sphere(n, seed=seed)
    b, _ = shapes.sphere(n // 2, seed=seed + 1, radius=0.6)
    axis = np.array([0.0, 1.0, 1.0]) / np.sqrt(2)
    ang = np.radians(40)
    rng = np.random.default_rng(seed)
    k = n // 3
    t, r = rng.uniform(0, 2 * np.pi, k), rng.uniform(0.6, 1.0, k)
    e1 = np.cross(axis, [1.0, 0.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    d = np.cos(ang) * axis + np.sin(ang) * (np.cos(t)[:, None] * e1 + np.sin(t)[:, None] * e2)
    return np.vstack([a[a @ axis < np.cos(ang)], b[b @ axis / 0.6 < np.cos(ang)],
                      d * r[:, None]])


def write(path: Path, pts: np.ndarray) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    assert o3d.io.write_point_cloud(str(path), pc)
    return path


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def temp_files(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*") if p.is_file()]


def snapshot(folder: Path) -> dict[str, str]:
    """Every file below ``folder``: relative path -> SHA-256 (links by their target)."""
    return {p.relative_to(folder).as_posix(): sha(p) for p in sorted(folder.rglob("*"))
            if p.is_file()}


def _as_from_a_terminal() -> None:
    # a shell without job control starts background jobs with SIGINT ignored, and Python
    # keeps an inherited SIG_IGN (no KeyboardInterrupt): give the run a terminal's default
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def cli(*args: str, cwd: Path, prefix: list[str] | None = None, **kw) -> subprocess.Popen:
    """The command line as its own process group (so a test can signal it and its workers)."""
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.Popen([*(prefix or []), sys.executable, "-m", "o3d_cpun", *args],
                            cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True,
                            preexec_fn=_as_from_a_terminal, **kw)


def _umask() -> int:
    old = os.umask(0o022)
    os.umask(old)
    return old


def _help(command: str, flag: str, monkeypatch, capsys) -> str:
    monkeypatch.setenv("COLUMNS", "80")
    assert main([command, flag]) == 0
    return capsys.readouterr().out


def _flag(f) -> str:
    return "--" + f.name.replace("_", "-")


# --- options and configuration ------------------------------------------------------------

def test_every_config_field_is_an_option_with_no_default_of_its_own():
    sub = build_parser()._subparsers._group_actions[0].choices
    for name in ("complete", "batch", "params"):
        opts = {s for a in sub[name]._actions for s in a.option_strings}
        for f in config_fields():
            assert _flag(f) in opts, (name, f.name)
            if isinstance(f.default, bool):
                assert "--no-" + f.name.replace("_", "-") in opts
    args = build_parser().parse_args(["complete", "x.ply", "-o", "y.ply"])
    assert config_from_args(args) == CompletionConfig()     # defaults come from the config


@pytest.mark.parametrize("command", ["complete", "batch", "params"])
def test_help_is_under_100_lines_and_lists_only_the_main_settings(command, monkeypatch,
                                                                  capsys):
    text = _help(command, "--help", monkeypatch, capsys)
    assert len(text.splitlines()) < 100, len(text.splitlines())
    assert "main settings:" in text and "expert settings:" not in text
    assert "--help-all" in text
    for f in config_fields("main"):
        assert _flag(f) in text, f.name
    for f in config_fields("expert"):
        assert _flag(f) + " " not in text and _flag(f) + "\n" not in text, f.name


@pytest.mark.parametrize("command", ["complete", "batch", "params"])
def test_help_all_lists_the_expert_settings_under_their_own_heading(command, monkeypatch,
                                                                    capsys):
    text = _help(command, "--help-all", monkeypatch, capsys)
    main_part, expert_part = text.split("expert settings:")
    assert "main settings:" in main_part
    for f in config_fields("main"):
        assert _flag(f) in main_part and _flag(f) + " " not in expert_part
    for f in config_fields("expert"):
        assert _flag(f) in expert_part, f.name


def test_every_option_has_a_one_line_help_text():
    for parser in build_parser(show_all=True)._subparsers._group_actions[0].choices.values():
        for a in parser._actions:
            assert a.help and "\n" not in a.help, (parser.prog, a.dest)


def test_expert_settings_are_accepted_though_not_shown(tmp_path):
    args = build_parser().parse_args(["complete", "x.ply", "-o", "y.ply", "--max-fit-points",
                                      "300", "--layers", "4", "8", "--engine", "reference"])
    assert config_from_args(args) == CompletionConfig(max_fit_points=300, layers=(4, 8),
                                                      engine="reference")
    (tmp_path / "c.toml").write_text("max_fit_points = 300\nlr = 0.05\n")
    args = build_parser().parse_args(["params", "--config", str(tmp_path / "c.toml")])
    assert config_from_args(args) == CompletionConfig(max_fit_points=300, lr=0.05)


def test_options_parse_to_config_values():
    args = build_parser().parse_args(
        ["batch", "in", "--out", "o", "--density-threshold", "20", "--strict", "--network",
         "nn", "--lr", "0.05", "--completed-color", "0", "1", "0"])
    assert config_from_args(args) == CompletionConfig(density_threshold=20.0, strict=True,
                                                      network="nn", lr=0.05)
    assert args.completed_color == [0.0, 1.0, 0.0] and args.observed_color is None
    args = build_parser().parse_args(["params", "--strict", "--no-strict"])
    assert config_from_args(args).strict is False


def test_the_top_of_the_seed_range_is_accepted(tmp_path):
    top = 2**63 - 1
    args = build_parser().parse_args(["params", "--seed", str(top)])
    assert config_from_args(args).seed == top
    write(tmp_path / "in.ply", cloud(1))
    assert main(["complete", str(tmp_path / "in.ply"), "-o", str(tmp_path / "o.ply"),
                 "--report", str(tmp_path / "r.json"), "--seed", str(top), *FAST, "-q"]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["config"]["seed"] == top
    args = build_parser().parse_args(["params", "--seed", str(top + 1)])
    with pytest.raises(UsageError, match="--seed: CompletionConfig.seed = 9223372036854775808"):
        config_from_args(args)


def test_toml_gives_values_and_options_override_it(tmp_path):
    t = tmp_path / "c.toml"
    t.write_text("epochs = 77\ndensity_threshold = 30.0\nstrict = true\nthreads = 2\n")
    args = build_parser().parse_args(["params", "--config", str(t), "--epochs", "50"])
    cfg = config_from_args(args)
    assert (cfg.epochs, cfg.density_threshold, cfg.strict, cfg.threads) == (50, 30.0, True, 2)


def test_params_prints_the_main_settings_as_toml_that_reads_back(capsys):
    assert main(["params", "--epochs", "33", "--threads", "2"]) == 0
    text = capsys.readouterr().out
    values = tomllib.loads(text)
    # the main settings, and of the expert ones only those changed: it reads back the same
    assert set(values) == {f.name for f in config_fields("main")} | {"threads"}
    assert CompletionConfig.from_mapping(values) == CompletionConfig(epochs=33, threads=2)
    assert "# --- main settings ---" in text and "params --all" in text


def test_params_all_lists_both_groups_under_headings(capsys):
    assert main(["params", "--all", "--lr", "0.02"]) == 0
    text = capsys.readouterr().out
    head, expert = text.split("# --- expert settings ---")
    assert "# --- main settings ---" in head
    main_values, expert_values = tomllib.loads(head), tomllib.loads(expert)
    assert set(main_values) == {f.name for f in config_fields("main")}
    # None-valued settings (layers) are a comment: TOML has no None
    assert set(expert_values) == {f.name for f in config_fields("expert")} - {"layers"}
    assert CompletionConfig.from_mapping({**main_values, **expert_values}) == \
        CompletionConfig(lr=0.02)


@pytest.mark.parametrize("toml, flags, match", [
    ("epochs = 10\nfoo = 1\n", [], "unknown parameter(s) 'foo'"),
    ("epochs = -1\n", [], "CompletionConfig.epochs = -1"),
    ("epochs = [\n", [], "not valid TOML"),
    (b"epochs = 10 # \xe9t\xe9\n", [], "not UTF-8 text"),
    ("completed_color = [0, 1, 0]\n", [], "--completed-color R G B"),
    (None, ["--density-threshold", "0"], "--density-threshold: CompletionConfig"),
    (None, ["--completed-color", "2", "0", "0"], "a colour component is in [0, 1]"),
])
def test_configuration_errors_exit_2_and_say_what(tmp_path, capsys, toml, flags, match):
    write(tmp_path / "in.ply", cloud(0))
    args = ["complete", str(tmp_path / "in.ply"), "-o", str(tmp_path / "out.ply"), *flags]
    if toml is not None:
        c = tmp_path / "c.toml"
        c.write_bytes(toml if isinstance(toml, bytes) else toml.encode())
        args += ["--config", str(c)]
    assert main(args) == EXIT_USAGE
    err = capsys.readouterr().err
    assert match in err and err.startswith("o3d-cpun: error:"), err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    if toml is not None and "--" not in match:
        assert str(tmp_path / "c.toml") in err
    assert not (tmp_path / "out.ply").exists()


@pytest.mark.parametrize("args, match", [
    (["complete", "in.ply"], "nothing to write: give -o OUT"),
    (["complete", "in.ply", "-o", "out.xyz"], "unsupported output type '.xyz'"),
    (["complete", "in.ply", "-o", "out.ply", "--preview", "p.jpg"], ".png"),
    (["complete", "in.ply", "-o", "out.ply", "--epochs", "many"], "invalid int value"),
    (["complete", "in.ply", "-o", "out.ply", "--sample", "0"], "--sample"),
    (["complete", "in.ply", "-o", "out.ply", "--html", "r.txt"], "an .html (or .htm) file"),
    (["complete", "in.ply", "-o", "out.ply", "--mesh", "m.obj"], "written as .ply"),
    (["complete", "in.ply", "-o", "out.ply", "--report", "r.ply"], "a .json file"),
    (["batch", "in.ply", "--out", "o", "--summary", "s.json"], "a .csv file"),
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
    assert main(args) == EXIT_USAGE
    assert match in capsys.readouterr().err
    assert not (tmp_path / "out.ply").exists() and not (tmp_path / "o").exists()


def test_every_error_maps_to_its_documented_exit_code():
    from o3d_cpun.batch.runner import NoInputsError
    from o3d_cpun.batch.jobs import OutputPathError
    for e in (UsageError("x"), ConfigError("x"), OutputPathError("x"), NoInputsError("x")):
        assert exit_code(e) == EXIT_USAGE == 2
    for e in (CloudFileError("x"), InputError("x"), TrainingDivergedError("x"),
              RuntimeError("x"), OSError("x")):
        assert exit_code(e) == EXIT_FAILED == 1
    assert exit_code(KeyboardInterrupt()) == EXIT_INTERRUPTED == 130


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
    assert r["input_sha256"] == sha(tmp_path / "in.ply")
    assert t.point.scalar_completed.numpy().sum() == r["points_added"] > 0
    assert r["points_in"] == len(pts) and r["config"]["epochs"] == 30 and r["note"] == ""
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    said = capsys.readouterr().err
    assert f"{len(pts)} points + {r['points_added']} completed" in said
    est = 100 * r["fit"]["error_estimate"]["median"]
    assert f"estimated error {est:.2g} % of the diagonal (median)" in said
    assert oct(out.stat().st_mode & 0o777) == oct(0o666 & ~_umask())
    assert not temp_files(tmp_path)


@pytest.fixture(scope="module")
def with_extras(tmp_path_factory):
    """One completion with --report, --html and --mesh (and colours): (folder, stderr)."""
    tmp = tmp_path_factory.mktemp("extras")
    write(tmp / "in.ply", cloud(1))
    rc = main(["complete", str(tmp / "in.ply"), "-o", str(tmp / "out.ply"), "--report",
                 str(tmp / "r.json"), "--html", str(tmp / "review.html"), "--mesh",
                 str(tmp / "surface.ply"), "--observed-color", "0", "0", "1", *FAST])
    assert rc == 0
    return tmp


def test_complete_writes_a_review_page_beside_the_cloud(with_extras):
    from o3d_cpun.review.page import page_row
    tmp = with_extras
    r = json.loads((tmp / "r.json").read_text())
    page = (tmp / "review.html").read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and "<title>in.ply</title>" in page
    assert "rgb(0,0,255)" in page                          # the observed colour given
    row = page_row(tmp / "review.html")
    assert (row["points_in"], row["points_added"]) == (r["points_in"], r["points_added"])
    assert r["html"] == "review.html" and r["html_sha256"] == sha(tmp / "review.html")
    assert not temp_files(tmp)


def test_complete_writes_a_mesh_surface(with_extras):
    tmp = with_extras
    r = json.loads((tmp / "r.json").read_text())
    from o3d_cpun.adapter.colors import COMPLETED_COLOR
    mesh = o3d.io.read_triangle_mesh(str(tmp / "surface.ply"))
    v, colors = np.asarray(mesh.vertices), np.asarray(mesh.vertex_colors)
    assert len(mesh.triangles) > 0 and len(v) > 0 and np.isfinite(v).all()
    done = np.all(np.abs(colors - COMPLETED_COLOR) < 1 / 255, axis=1)
    seen = np.all(np.abs(colors - [0, 0, 1]) < 1 / 255, axis=1)   # the colour given
    assert done.any() and seen.any() and (done | seen).all()      # both sides, flagged
    assert r["mesh"] == "surface.ply" and r["mesh_sha256"] == sha(tmp / "surface.ply")
    # the cloud is the same with or without the extras: they are written beside it
    pts = o3d.t.io.read_point_cloud(str(tmp / "out.ply")).point.positions.numpy()
    assert pts[:r["points_in"]].tobytes() == cloud(1).tobytes()


def test_a_failed_mesh_is_a_failed_job_that_leaves_no_output(tmp_path, capsys, monkeypatch):
    import o3d_cpun.mesh.surface
    from o3d_cpun.errors import DegenerateCloudError

    def no_surface(result, **kw):
        raise DegenerateCloudError("the screened Poisson reconstruction has no triangles")

    monkeypatch.setattr(o3d_cpun.mesh.surface, "reconstruct_mesh", no_surface)
    write(tmp_path / "in.ply", cloud(1))
    before = snapshot(tmp_path)
    rc = main(["complete", str(tmp_path / "in.ply"), "-o", str(tmp_path / "out.ply"),
               "--report", str(tmp_path / "r.json"), "--preview", str(tmp_path / "p.png"),
               "--mesh", str(tmp_path / "m.ply"), *FAST])
    err = capsys.readouterr().err.strip().splitlines()[-1]    # after the stage lines
    assert rc == EXIT_FAILED
    assert err.startswith(f"o3d-cpun: error: {tmp_path / 'in.ply'}: the surface mesh "
                          f"{tmp_path / 'm.ply'} cannot be made: the screened Poisson"), err
    assert snapshot(tmp_path) == before                    # no cloud, report or preview


def test_colours_are_options_of_the_writer(tmp_path):
    write(tmp_path / "in.ply", cloud(1))
    out = tmp_path / "out.ply"
    assert main(["complete", str(tmp_path / "in.ply"), "-o", str(out), *FAST, "-q",
                 "--completed-color", "0", "1", "0", "--observed-color", "0", "0", "1"]) == 0
    t = o3d.t.io.read_point_cloud(str(out))
    done = t.point.scalar_completed.numpy().ravel().astype(bool)
    colors = t.point.colors.numpy()
    if np.issubdtype(colors.dtype, np.integer):             # uchar in the file
        colors = colors / np.iinfo(colors.dtype).max
    assert done.any() and (~done).any()
    assert np.allclose(colors[done], [0, 1, 0], atol=1 / 255)
    assert np.allclose(colors[~done], [0, 0, 1], atol=1 / 255)


def test_complete_a_mesh_surface_sample_to_pcd(tmp_path):
    mesh = o3d.geometry.TriangleMesh.create_sphere(1.0, 24)
    c = np.asarray(mesh.triangles)
    centre = np.asarray(mesh.vertices)[c].mean(axis=1)
    keep = shapes.cut_cap(centre, [0.2, 0.4, 1.0], np.radians(45)) == 0
    mesh.triangles = o3d.utility.Vector3iVector(c[keep])
    assert o3d.io.write_triangle_mesh(str(tmp_path / "m.obj"), mesh)
    out = tmp_path / "m.pcd"
    assert main(["complete", str(tmp_path / "m.obj"), "-o", str(out), "--sample", "1200",
                 "--report", str(tmp_path / "m.json"), *FAST, "-q"]) == 0
    r = json.loads((tmp_path / "m.json").read_text())
    assert r["points_in"] == 1200 and r["sample"] == 1200 and r["points_added"] > 0
    t = o3d.t.io.read_point_cloud(str(out))
    assert t.point.positions.shape[0] == 1200 + r["points_added"]
    assert "completed" in t.point and "confidence" in t.point


@pytest.mark.parametrize("case", ["output_is_input", "report_is_input", "report_is_output",
                                  "preview_is_config", "output_links_to_input",
                                  "output_is_a_folder", "output_below_a_file",
                                  "a_review_page_may_not_replace_an_input",
                                  "a_mesh_may_not_replace_an_input", "mesh_is_output"])
def test_complete_refuses_outputs_that_would_replace_inputs_before_any_work(tmp_path, capsys,
                                                                           case):
    inp = write(tmp_path / "in.ply", cloud(0))
    cfg = tmp_path / "c.toml"
    cfg.write_text("epochs = 30\n")
    out, extra = tmp_path / "out.ply", []
    if case == "output_is_input":
        out = inp
    elif case == "report_is_input":
        extra = ["--report", str(inp)]
    elif case == "report_is_output":
        extra = ["--report", str(tmp_path / "." / "out.ply")]
    elif case == "preview_is_config":
        cfg = tmp_path / "c.png"            # a TOML file named .png: still an input
        cfg.write_text("epochs = 30\n")
        extra = ["--preview", str(cfg)]
    elif case == "output_links_to_input":
        out.symlink_to(inp)
    elif case == "output_is_a_folder":
        out.mkdir()
    elif case == "a_review_page_may_not_replace_an_input":
        cfg = tmp_path / "c.html"           # a TOML file named .html: still an input
        cfg.write_text("epochs = 30\n")
        extra = ["--html", str(cfg)]
    elif case == "a_mesh_may_not_replace_an_input":
        extra = ["--mesh", str(tmp_path / "sub" / ".." / "in.ply")]
    elif case == "mesh_is_output":
        extra = ["--mesh", str(out)]
    else:
        out = cfg / "out.ply"
    before = snapshot(tmp_path)
    rc = main(["complete", str(inp), "-o", str(out), "--config", str(cfg), *extra, *FAST])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE, err
    assert err.startswith("o3d-cpun: error:") and len(err.strip().splitlines()) == 1
    assert any(w in err for w in ("never replaces an input", "same file", "is a folder",
                                  "is a file, not a folder")), err
    assert snapshot(tmp_path) == before                    # nothing written, nothing lost


def test_complete_refuses_a_read_only_output_folder_before_fitting(tmp_path):
    write(tmp_path / "in.ply", cloud(0))
    read_only_folder(tmp_path / "ro")
    proc = cli("complete", "in.ply", "-o", "ro/out.ply", *FAST, cwd=tmp_path,
               prefix=unprivileged([]))
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == EXIT_USAGE, err
    assert "cannot write in" in err and "ro" in err and "Traceback" not in err
    assert list((tmp_path / "ro").iterdir()) == []


def test_complete_failures_exit_1_name_the_file_and_write_nothing(tmp_path, capsys):
    rng = np.random.default_rng(0)
    write(tmp_path / "flat.ply", np.c_[rng.random((500, 2)), np.zeros(500)])
    data = write(tmp_path / "ok.ply", cloud(0)).read_bytes()
    (tmp_path / "cut.ply").write_bytes(data[:-100])
    write(tmp_path / "nested.xyz", thick_shell())                   # not star-shaped
    (tmp_path / "few.xyz").write_text("0 0 0\n1 0 0\n0 1 0\n0 0 1\n")
    nan = cloud(0)
    nan[3] = np.nan
    (tmp_path / "nan.xyz").write_text("".join(f"{x} {y} {z}\n" for x, y, z in nan))
    cases = {"missing.ply": "no such file", "cut.ply": "truncated", "flat.ply": "coplanar",
             "nested.xyz": "not star-shaped", "few.xyz": "--min-points",
             "nan.xyz": "--on-invalid drop"}
    for name, match in cases.items():
        out = tmp_path / f"out_{name}.ply"
        rc = main(["complete", str(tmp_path / name), "-o", str(out), "--report",
                   str(tmp_path / "r.json"), "--on-not-star", "raise", *FAST])
        lines = capsys.readouterr().err.strip().splitlines()
        errors = [line for line in lines if line.startswith("o3d-cpun: error:")]
        err = errors[0] if errors else "\n".join(lines)
        assert rc == EXIT_FAILED, name
        assert err.startswith(f"o3d-cpun: error: {tmp_path / name}:") and match in err, err
        assert len(errors) == 1 and lines[-1] == err and "on_invalid=" not in err
        assert not out.exists() and not (tmp_path / "r.json").exists()
    assert not temp_files(tmp_path)


def test_not_star_shaped_is_a_warning_by_default(tmp_path, capsys):
    write(tmp_path / "nested.xyz", thick_shell())
    assert main(["complete", str(tmp_path / "nested.xyz"), "-o", str(tmp_path / "o.ply"),
                 *FAST]) == 0
    err = capsys.readouterr().err
    assert f"warning: {tmp_path / 'nested.xyz'}: " in err
    assert "(--star-tolerance 10.0 %)" in err and "star_tolerance=" not in err


def test_a_cloud_without_holes_says_there_is_nothing_to_complete_and_why(tmp_path, capsys):
    p, _ = shapes.sphere(4000, seed=3)
    write(tmp_path / "whole.ply", p)
    rep = tmp_path / "r.json"
    assert main(["complete", str(tmp_path / "whole.ply"), "-o", str(tmp_path / "o.ply"),
                 "--report", str(rep), *FAST]) == 0
    err = capsys.readouterr().err
    r = json.loads(rep.read_text())
    assert r["points_added"] == 0 and r["regions"] == []
    note = r["note"]
    assert note.startswith("nothing to complete: no missing region found") and note in err
    if r.get("nothing_completed"):                     # the core's reason, word for word
        assert note == f"nothing to complete: {r['nothing_completed']}"
    else:
        assert f"({r['cells_missing']} of {r['cells_total']} cells below" in note
    assert "0 completed" not in err
    assert check_file(tmp_path / "o.ply") == r["points_in"]


def test_numpy_config_values_do_not_break_the_report(tmp_path):
    from o3d_cpun.batch.job import Job, JobOptions
    from o3d_cpun.batch.jobs import execute
    write(tmp_path / "in.ply", cloud(1))
    cfg = CompletionConfig(epochs=np.int64(30), restarts=np.int32(1), max_fit_points=300,
                           density_threshold=np.float32(35.0), threads=1)
    job = Job(str(tmp_path / "in.ply"), "in.ply", str(tmp_path / "o.ply"),
              str(tmp_path / "o.report.json"))
    o = execute(job, JobOptions(cfg))
    r = json.loads((tmp_path / "o.report.json").read_text())
    assert r["config"]["epochs"] == 30 and r["config"]["density_threshold"] == 35.0
    assert r["points_added"] == o.points_added > 0


def test_complete_and_batch_give_the_same_bytes(tmp_path):
    # one job runner: `complete x` reproduces what the batch wrote for x
    write(tmp_path / "in" / "x.ply", cloud(2))
    assert main(["complete", str(tmp_path / "in" / "x.ply"), "-o", str(tmp_path / "one.ply"),
                 "--report", str(tmp_path / "one.json"), *FAST, "-q"]) == 0
    assert main(["batch", str(tmp_path / "in"), "--out", str(tmp_path / "b"), "--jobs", "0",
                 *FAST, "-q"]) == 0
    assert (tmp_path / "one.ply").read_bytes() == (tmp_path / "b" / "x.ply").read_bytes()
    a = json.loads((tmp_path / "one.json").read_text())
    b = json.loads((tmp_path / "b" / "x.report.json").read_text())
    same = ("points_in", "points_added", "regions", "config", "input_sha256", "output_sha256")
    assert {k: a[k] for k in same} == {k: b[k] for k in same}


def test_sigterm_ends_complete_with_130_and_no_temporary_file(tmp_path):
    write(tmp_path / "in.ply", cloud(1, 3000))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    code = ("import sys; import o3d_cpun.cli.commands as c; print('ready', flush=True); "
            "sys.exit(c.main(sys.argv[1:]))")
    args = ["complete", "in.ply", "-o", "out.ply", "--report", "r.json", "--epochs", "100000",
            "--patience", "100000", "--restarts", "1", "--threads", "1"]
    proc = subprocess.Popen([sys.executable, "-c", code, *args], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        seen = []
        for line in proc.stderr:             # the log's stage lines: wait for the fit
            seen.append(line)
            if ": fit (" in line:
                break
        time.sleep(0.5)                      # into training
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)
        err = "".join(seen) + err
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == EXIT_INTERRUPTED, err
    assert "o3d-cpun: error: interrupted" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.ply"]


def test_the_progress_bar_names_each_stage_and_which_fit_it_shows(monkeypatch):
    """On a terminal the bar follows the stages by name and the fit's epochs; when the
    epochs start over (a re-centred or retried fit) it names the fit."""
    from o3d_cpun.cli.commands import _Progress
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    args = build_parser().parse_args(["complete", "in.ply", "-o", "out.ply"])
    bar = _Progress(args, CompletionConfig(epochs=50))
    with bar as progress:
        progress.stage("fit")
        for epoch in range(1, 51):
            progress(epoch, 50, 0.1)
        assert bar.bar.n == 50 and bar.bar.desc.startswith("fit")
        for epoch in range(1, 21):
            progress(epoch, 50, 0.05)
        assert bar.bar.n == 20 and bar.bar.desc.startswith("fit (2)")
        progress.stage("generate")
        assert bar.bar.desc.startswith("generate")


def test_in_a_log_every_stage_prints_a_line(tmp_path, capsys):
    write(tmp_path / "in.xyz", cloud(0))
    assert main(["complete", str(tmp_path / "in.xyz"), "-o", str(tmp_path / "o.ply"),
                 *FAST]) == 0                        # captured stderr: no terminal, a log
    err = capsys.readouterr().err
    for stage in ("read", "pose", "detect", "fit", "generate", "confidence", "merge",
                  "write"):
        assert f"{tmp_path / 'in.xyz'}: {stage} (" in err, stage
    assert main(["complete", str(tmp_path / "in.xyz"), "-o", str(tmp_path / "o.ply"),
                 "--progress", "none", *FAST]) == 0
    assert ": fit (" not in capsys.readouterr().err


def test_an_abbreviated_option_is_refused_and_a_typo_gets_the_nearest(tmp_path, capsys):
    write(tmp_path / "in.xyz", cloud(0))
    rc = main(["complete", str(tmp_path / "in.xyz"), "-o", str(tmp_path / "o.ply"),
               "--epoch", "100"])
    err = capsys.readouterr().err
    assert rc == EXIT_USAGE and "unrecognized arguments: --epoch" in err
    assert "did you mean --epochs?" in err and not (tmp_path / "o.ply").exists()


def test_the_help_points_to_each_commands_own_help(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert "o3d-cpun COMMAND --help" in out and "docs/" not in out


def test_complete_may_write_a_report_and_a_page_without_the_cloud(tmp_path, capsys):
    write(tmp_path / "in.xyz", cloud(0))
    assert main(["complete", str(tmp_path / "in.xyz"), "--report", str(tmp_path / "r.json"),
                 "--html", str(tmp_path / "r.html"), *FAST]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["in.xyz", "r.html", "r.json"]
    rep = json.loads((tmp_path / "r.json").read_text())
    assert rep["output"] is None and rep["points_added"] > 0
    assert rep["html_sha256"] == sha(tmp_path / "r.html")
    assert main(["complete", str(tmp_path / "in.xyz"), *FAST]) == EXIT_USAGE
    assert "nothing to write" in capsys.readouterr().err


def test_a_missing_output_folder_is_refused_before_the_work_unless_mkdir(tmp_path, capsys):
    write(tmp_path / "in.xyz", cloud(0))
    out = tmp_path / "new" / "deeper" / "o.ply"
    rc = main(["complete", str(tmp_path / "in.xyz"), "-o", str(out), *FAST])
    assert rc == EXIT_USAGE and "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()
    assert main(["complete", str(tmp_path / "in.xyz"), "-o", str(out), "--mkdir",
                 *FAST]) == 0
    from o3d_cpun.io import read_arrays
    assert len(read_arrays(out)) > len(cloud(0))


def test_region_on_the_command_line_completes_only_the_holes_it_touches(tmp_path):
    p, _ = shapes.sphere(3000, seed=5)
    obs = p[~shapes.cut_cap(p, [1, 0, 0], 0.5)]
    write(tmp_path / "in.xyz", obs)
    runs = {}
    for name, box in (("near", ["0.8", "-0.3", "-0.3", "1.2", "0.3", "0.3"]),
                      ("far", ["-1.2", "-0.3", "-0.3", "-0.8", "0.3", "0.3"])):
        rep = tmp_path / f"{name}.json"
        assert main(["complete", str(tmp_path / "in.xyz"), "--report", str(rep),
                     "--region", *box, *FAST]) == 0
        runs[name] = json.loads(rep.read_text())
    assert runs["near"]["points_added"] > 0 and runs["near"]["region"]["kind"] == "box"
    assert runs["far"]["points_added"] == 0 and not runs["far"]["region"]["regions_kept"]
    assert main(["complete", str(tmp_path / "in.xyz"), "--report", str(tmp_path / "x.json"),
                 "--region", "1", "0", "0", "0", "0", "0"]) == EXIT_USAGE


# --- a run that does not finish leaves every destination as it found it ---------------

def _old_outputs(tmp_path: Path) -> dict[str, Path]:
    old = {"output": tmp_path / "k.ply", "report": tmp_path / "k.json",
           "html": tmp_path / "k.html", "mesh": tmp_path / "k.mesh.ply"}
    for what, p in old.items():
        p.write_bytes(f"an earlier {what}\n".encode())
    return old


def test_a_run_that_fails_before_writing_leaves_the_old_outputs_alone(tmp_path, capsys):
    old = _old_outputs(tmp_path)
    before = snapshot(tmp_path)
    rc = main(["complete", str(tmp_path / "typo.ply"), "-o", str(old["output"]), "--report",
               str(old["report"]), "--html", str(old["html"]), *FAST])
    assert rc == EXIT_FAILED and "no such file" in capsys.readouterr().err
    assert snapshot(tmp_path) == before and not temp_files(tmp_path)


def test_a_run_that_fails_while_writing_leaves_the_old_outputs_alone(tmp_path, capsys,
                                                                     monkeypatch):
    import o3d_cpun.batch.jobs as jobs_mod
    write(tmp_path / "in.xyz", cloud(0))
    old = _old_outputs(tmp_path)
    before = snapshot(tmp_path)

    def disk_full(path, result, options, name=""):
        Path(path).write_bytes(b"half a mesh")
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(jobs_mod, "_write_mesh", disk_full)   # after the cloud is written
    rc = main(["complete", str(tmp_path / "in.xyz"), "-o", str(old["output"]), "--report",
               str(old["report"]), "--mesh", str(old["mesh"]), "--html", str(old["html"]),
               *FAST])
    assert rc == EXIT_FAILED and "No space left" in capsys.readouterr().err
    assert snapshot(tmp_path) == before and not temp_files(tmp_path)


def test_a_finished_run_replaces_every_output_and_its_report_names_them(tmp_path):
    write(tmp_path / "in.xyz", cloud(0))
    old = _old_outputs(tmp_path)
    assert main(["complete", str(tmp_path / "in.xyz"), "-o", str(old["output"]),
                 "--report", str(old["report"]), "--mesh", str(old["mesh"]), *FAST]) == 0
    rep = json.loads(old["report"].read_text())
    assert rep["output"] == "k.ply" and rep["output_sha256"] == sha(old["output"])
    assert rep["mesh"] == "k.mesh.ply" and rep["mesh_sha256"] == sha(old["mesh"])
    assert not temp_files(tmp_path)


def test_an_output_given_through_a_link_is_written_through_the_link(tmp_path):
    write(tmp_path / "in.xyz", cloud(0))
    real = tmp_path / "real"
    real.mkdir()
    (real / "k.ply").write_bytes(b"an earlier cloud")
    (tmp_path / "k.ply").symlink_to(real / "k.ply")
    assert main(["complete", str(tmp_path / "in.xyz"), "-o", str(tmp_path / "k.ply"),
                 "--report", str(tmp_path / "k.json"), *FAST]) == 0
    assert (tmp_path / "k.ply").is_symlink()
    assert json.loads((tmp_path / "k.json").read_text())["output_sha256"] == sha(real / "k.ply")
    assert not temp_files(tmp_path)


def test_a_report_that_is_a_fifo_is_refused_before_any_work(tmp_path, capsys):
    write(tmp_path / "in.xyz", cloud(0))
    os.mkfifo(tmp_path / "r.json")
    rc = main(["complete", str(tmp_path / "in.xyz"), "-o", str(tmp_path / "o.ply"),
               "--report", str(tmp_path / "r.json"), *FAST])
    assert rc == EXIT_USAGE and "is a FIFO, not a regular file" in capsys.readouterr().err
    assert not (tmp_path / "o.ply").exists()


def test_a_reader_warning_reaches_the_report_the_command_line_and_the_page(tmp_path,
                                                                           capsys):
    pts = cloud(0)
    head = ("ply\nformat ascii 1.0\nelement vertex %d\nproperty double x\nproperty double y\n"
            "property double z\nproperty list uchar int tags\nend_header\n" % len(pts))
    rows = "".join(f"{float(x)!r} {float(y)!r} {float(z)!r} 1 7\n" for x, y, z in pts)
    (tmp_path / "in.ply").write_text(head + rows)
    rc = main(["complete", str(tmp_path / "in.ply"), "-o", str(tmp_path / "o.ply"),
               "--report", str(tmp_path / "r.json"), "--html", str(tmp_path / "r.html"),
               *FAST])
    assert rc == 0
    said = "the vertex list property 'tags' is not read"
    assert said in capsys.readouterr().err
    assert any(said in w for w in json.loads((tmp_path / "r.json").read_text())["warnings"])
    import html
    assert html.escape(said) in (tmp_path / "r.html").read_text(encoding="utf-8")


@pytest.mark.parametrize("kind", ["device", "fifo", "huge"])
def test_a_config_that_is_no_settings_file_is_refused_unread(tmp_path, capsys, kind):
    write(tmp_path / "in.xyz", cloud(0))
    cfg = tmp_path / "c.toml"
    if kind == "device":
        cfg = Path("/dev/zero")
    elif kind == "fifo":
        os.mkfifo(cfg)
    else:
        cfg.write_text("# " + "x" * (2 << 20) + "\n")
    rc = main(["complete", str(tmp_path / "in.xyz"), "-o", str(tmp_path / "o.ply"),
               "--config", str(cfg), *FAST])
    said = {"device": "is a character device, not a TOML file",
            "fifo": "is a FIFO, not a TOML file", "huge": "not a settings file"}[kind]
    assert rc == EXIT_USAGE and said in capsys.readouterr().err


def test_a_config_with_a_byte_order_mark_is_read(tmp_path):
    write(tmp_path / "in.xyz", cloud(0))
    (tmp_path / "c.toml").write_bytes(b"\xef\xbb\xbfepochs = 20\n")
    assert main(["complete", str(tmp_path / "in.xyz"), "-o", str(tmp_path / "o.ply"),
                 "--report", str(tmp_path / "r.json"), "--config", str(tmp_path / "c.toml"),
                 "--restarts", "1", "--max-fit-points", "300"]) == 0
    assert json.loads((tmp_path / "r.json").read_text())["config"]["epochs"] == 20


def test_two_runs_on_the_same_outputs_leave_the_files_of_one_of_them(tmp_path, monkeypatch):
    import threading

    import o3d_cpun.batch.jobs as jobs_mod
    from o3d_cpun.batch import Job, JobOptions
    from o3d_cpun.io import read_arrays
    ins = {name: write(tmp_path / f"{name}.xyz", cloud(i)) for i, name in enumerate("ab")}
    out, rep = tmp_path / "o.ply", tmp_path / "o.json"
    barrier = threading.Barrier(2)
    real = os.replace

    def meeting(src, dst):
        # each run, its cloud in place, waits for the other before its report: without a
        # lock both clouds land first and the reports race
        real(src, dst)
        if str(dst) == str(out):
            try:
                barrier.wait(timeout=1.0)
            except threading.BrokenBarrierError:
                pass

    monkeypatch.setattr(jobs_mod.os, "replace", meeting)
    errors = []

    def run(name):
        job = Job(input=str(ins[name]), rel=f"{name}.xyz", output=str(out), report=str(rep),
                  path=str(ins[name]))
        try:
            jobs_mod.execute(job, JobOptions(FAST_CFG))
        except Exception as e:                # pragma: no cover - shown by the assert
            errors.append(e)

    threads = [threading.Thread(target=run, args=(n,)) for n in "ab"]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    r = json.loads(rep.read_text())
    assert r["output_sha256"] == sha(out)
    pts = read_arrays(out).positions
    src = read_arrays(ins[r["input"][0]]).positions
    assert pts[:src.shape[0]].tobytes() == src.tobytes()
