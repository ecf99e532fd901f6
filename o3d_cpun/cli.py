"""The command line: ``o3d-cpun complete``, ``o3d-cpun batch`` and ``o3d-cpun params``.

Every completion parameter is a flag generated from :class:`~o3d_cpun.CompletionConfig`
(``density_threshold`` is ``--density-threshold``, a bool is ``--strict/--no-strict``, a
colour three numbers), so it has one name and one default everywhere; ``--config
FILE.toml`` gives values by their Python names and flags override the file.

Exit status: 0 all done, 1 some input failed, 2 a usage or configuration error, 130
interrupted. Messages are one line and name the file and the problem.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import time
import warnings
from pathlib import Path
from typing import Any, Sequence

from .config import CompletionConfig, allowed, config_fields
from .errors import CompletionError, ConfigError

__all__ = ["main", "build_parser", "config_from_args", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE",
           "EXIT_INTERRUPTED"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
PROG = "o3d-cpun"
_DEST = "cfg_"


class UsageError(Exception):
    """Bad arguments or configuration: exit status 2."""


# --- the parser -------------------------------------------------------------------------

def _parse_type(f: dataclasses.Field) -> type:
    if isinstance(f.default, bool):
        return bool
    if f.default is None:
        return int if "int" in str(f.type) and "float" not in str(f.type) else float
    return int if isinstance(f.default, int) else float


def _fmt_default(v: Any) -> str:
    if isinstance(v, tuple):
        return " ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v)
    if isinstance(v, bool):
        return "on" if v else "off"
    return "None" if v is None else str(v)


def add_config_arguments(parser: argparse.ArgumentParser) -> None:
    """One flag per CompletionConfig field; every flag defaults to None (= not given)."""
    g = parser.add_argument_group(
        "completion parameters",
        "Defaults are CompletionConfig's; --config FILE.toml sets them by their Python names "
        "and these flags override the file.")
    g.add_argument("--config", metavar="FILE.toml", type=Path,
                   help="read parameters from a TOML file (keys as in CompletionConfig, e.g. "
                        "density_threshold = 30)")
    for f in config_fields():
        m = f.metadata
        flag = "--" + f.name.replace("_", "-")
        rng = "" if m["choices"] else f"; {allowed(f)}"       # argparse lists the choices
        text = f"{m['doc']} (default: {_fmt_default(f.default)}{rng})"
        kw: dict[str, Any] = dict(dest=_DEST + f.name, default=None,
                                  help=text.replace("%", "%%"))
        if isinstance(f.default, bool):
            g.add_argument(flag, action=argparse.BooleanOptionalAction, **kw)
            continue
        if m["kind"] == "color":
            kw.update(nargs=3, type=float, metavar=("R", "G", "B"))
        elif m["kind"] == "layers":
            kw.update(nargs=2, type=int, metavar=("FIRST", "SECOND"))
        elif m["choices"]:
            kw.update(choices=m["choices"])
        else:
            kw.update(type=_parse_type(f),
                      metavar="PERCENT" if m["kind"] == "percent" else
                      ("N" if _parse_type(f) is int else "X"))
        g.add_argument(flag, **kw)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__
    p = argparse.ArgumentParser(
        prog=PROG, description="Complete incomplete 3D point clouds with complex-valued "
        "product-unit networks (CPUN).",
        epilog="Exit status: 0 all done, 1 some input failed, 2 usage or configuration "
               "error, 130 interrupted. See docs/CLI.md.")
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--sample", type=int, metavar="N",
                        help="for a mesh input: sample N points uniformly from its surface "
                             "(seeded by --seed) instead of using its vertices")
    common.add_argument("-q", "--quiet", action="store_true", help="print only errors")

    c = sub.add_parser("complete", parents=[common], help="complete one file",
                       description="Complete one point cloud or mesh file.")
    c.add_argument("input", metavar="IN", help="a cloud (.ply .pcd .xyz .xyzn .xyzrgb .pts) "
                   "or a mesh (.ply with faces, .obj .stl .off)")
    c.add_argument("-o", "--output", metavar="OUT", required=True, type=Path,
                   help="the completed cloud, .ply (with the scalar fields completed and "
                        "confidence) or .pcd")
    c.add_argument("--report", metavar="FILE.json", type=Path, help="write the JSON report")
    c.add_argument("--preview", metavar="FILE.png", type=Path,
                   help="write a figure: observed points blue, completed orange")
    add_config_arguments(c)

    b = sub.add_parser("batch", parents=[common], help="complete many files",
                       description="Complete every input file; the output tree mirrors the "
                       "input tree, each output has its report X.report.json beside it and "
                       "a summary CSV lists every file.")
    b.add_argument("inputs", metavar="INPUT", nargs="+",
                   help="files, folders (searched recursively) or globs ('scans/**/*.ply')")
    b.add_argument("--out", metavar="DIR", required=True, type=Path, help="output folder")
    b.add_argument("--format", choices=("ply", "pcd"), default="ply",
                   help="output format (default: ply)")
    where = b.add_mutually_exclusive_group()
    where.add_argument("--jobs", "-j", type=int, metavar="N", default=1,
                       help="local worker processes (default: 1; 0 = in this process); each "
                            "gets max(1, cores // N) torch threads unless --threads is given")
    where.add_argument("--dask-scheduler", metavar="ADDRESS",
                       help="run on a Dask distributed cluster (tcp://host:8786); inputs and "
                            "--out must be at the same paths on every worker")
    b.add_argument("--resume", action="store_true",
                   help="skip inputs whose output and report are complete; redo the rest")
    b.add_argument("--summary", metavar="FILE.csv", type=Path,
                   help="the summary CSV (default: DIR/summary.csv)")
    b.add_argument("--previews", action="store_true", help="write X.png beside each output")
    b.add_argument("--progress", choices=("auto", "bar", "log", "none"), default="auto",
                   help="a bar with ETA on a terminal, log lines otherwise (default: auto)")
    add_config_arguments(b)

    q = sub.add_parser("params", help="print the parameters as TOML",
                       description="Print every parameter in force (defaults, --config, "
                       "flags) as a TOML file to edit and pass back with --config.")
    add_config_arguments(q)
    return p


# --- configuration ------------------------------------------------------------------------

def config_from_args(args: argparse.Namespace) -> CompletionConfig:
    """Defaults, then the TOML file, then the flags; raises UsageError naming the source."""
    values: dict[str, Any] = {}
    if args.config is not None:
        values.update(_read_toml(args.config))
    try:
        cfg = CompletionConfig.from_mapping(values)
    except ConfigError as e:
        raise UsageError(f"{args.config}: {e}") from e
    flags = {}
    for f in config_fields():
        v = getattr(args, _DEST + f.name)
        if v is not None:
            flags[f.name] = tuple(v) if isinstance(v, list) else v
    try:
        return cfg.replace(**flags)
    except ConfigError as e:
        raise UsageError(str(e)) from e


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        import tomllib
    except ImportError:  # pragma: no cover - Python 3.10
        try:
            import tomli as tomllib  # type: ignore[no-redef]
        except ImportError as e:
            raise UsageError("--config needs Python >= 3.11 or: pip install tomli") from e
    try:
        with open(path, "rb") as f:
            data = tomllib.load(f)
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except OSError as e:
        raise UsageError(f"{path}: cannot be read ({e.strerror or e})") from None
    except tomllib.TOMLDecodeError as e:
        raise UsageError(f"{path}: not valid TOML: {e}") from None
    return data


def to_toml(cfg: CompletionConfig) -> str:
    """The configuration as TOML, each key with its documentation as a comment."""
    lines = [f"# {PROG} parameters (pass back with --config FILE.toml)", ""]
    values = cfg.to_dict()
    for f in config_fields():
        lines.append(f"# {f.metadata['doc']} ({allowed(f)})")
        v = values[f.name]
        if v is None:
            lines.append(f"# {f.name} =   (None: unset)")
        else:
            lines.append(f"{f.name} = {json.dumps(v)}")
        lines.append("")
    return "\n".join(lines)


# --- commands -----------------------------------------------------------------------------

def _say(args: argparse.Namespace, msg: str) -> None:
    if not getattr(args, "quiet", False):
        print(f"{PROG}: {msg}", file=sys.stderr, flush=True)


def _error(msg: str) -> None:
    print(f"{PROG}: error: {' '.join(str(msg).split())}", file=sys.stderr, flush=True)


def _cmd_complete(args: argparse.Namespace, cfg: CompletionConfig) -> int:
    from . import batch
    from .io import OUTPUT_SUFFIXES, read_cloud
    from .open3d_adapter import complete, write_completed
    out: Path = args.output
    if out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise UsageError(f"{out}: unsupported output type {out.suffix or '(none)'!r}; use "
                         f"{' or '.join(OUTPUT_SUFFIXES)}")
    if args.preview is not None and args.preview.suffix.lower() != ".png":
        raise UsageError(f"{args.preview}: the preview is a .png file")
    if args.sample is not None and args.sample < 1:
        raise UsageError(f"--sample must be a positive number of points, got {args.sample}")
    t0 = time.perf_counter()
    try:
        cloud = read_cloud(args.input, sample=args.sample, seed=cfg.seed)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with _training_bar(args, cfg) as progress:
                result = complete(cloud, cfg, progress=progress)
        notes = [str(w.message) for w in caught]
        for n in notes:
            _say(args, f"warning: {args.input}: {' '.join(n.split())}")
    except (CompletionError, OSError, ValueError, RuntimeError) as e:
        _error(batch.one_line(e, args.input).split(": ", 1)[1])
        return EXIT_FAILED
    try:
        write_completed(out, result)
        if args.preview is not None:
            from .preview import save_preview
            save_preview(result, args.preview, title=Path(args.input).name)
        if args.report is not None:
            rep = dict(result.report)
            rep["seconds"] = {**rep.get("seconds", {}), "job": time.perf_counter() - t0}
            job = batch.Job(input=str(args.input), rel=Path(args.input).name, output=str(out),
                            report=str(args.report))
            rep.update(batch.completion_record(job, batch.JobOptions(cfg, args.sample), notes))
            batch.write_json(args.report, rep)
    except (CompletionError, OSError) as e:
        for p in (out, args.preview):                 # all or nothing
            if p is not None and p.exists():
                p.unlink()
        _error(" ".join(str(e).split()) if str(out) in str(e) else f"{out}: {e}")
        return EXIT_FAILED
    r = result.report
    _say(args, f"{args.input}: {r['points_in']} points + {r['points_added']} completed "
               f"in {len(r['regions'])} region(s) -> {out} ({time.perf_counter() - t0:.1f} s)")
    return EXIT_OK


class _training_bar:
    """A tqdm bar over the training epochs, on a terminal only. A completion may fit more
    than once (``recenter_rounds`` fits again about the new centre; a diverged fit is
    retried): when the epochs start over, the bar says which fit it shows."""

    def __init__(self, args: argparse.Namespace, cfg: CompletionConfig) -> None:
        self.bar = None
        self.fit, self.last = 1, 0
        if not args.quiet and sys.stderr.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=cfg.epochs, unit="epoch", desc="training", file=sys.stderr,
                            leave=False, dynamic_ncols=True)

    def __enter__(self):
        if self.bar is None:
            return None

        def progress(epoch: int, epochs: int, loss: float) -> None:
            if epoch < self.last:               # another fit has started
                self.fit += 1
                self.bar.set_description(f"training (fit {self.fit})", refresh=False)
            self.last = epoch
            self.bar.n = epoch
            self.bar.set_postfix(loss=f"{loss:.3g}", refresh=True)
        return progress

    def __exit__(self, *exc: Any) -> None:
        if self.bar is not None:
            self.bar.close()


def _cmd_batch(args: argparse.Namespace, cfg: CompletionConfig) -> int:
    from . import batch
    if args.jobs < 0:
        raise UsageError(f"--jobs must be 0 or more, got {args.jobs}")
    if args.sample is not None and args.sample < 1:
        raise UsageError(f"--sample must be a positive number of points, got {args.sample}")
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"{args.out}: --out must be a folder, this is a file")
    try:
        jobs = batch.plan_jobs(args.inputs, args.out, args.format, previews=args.previews)
    except batch.NoInputsError as e:
        raise UsageError(str(e)) from e
    summary = args.summary if args.summary is not None else args.out / "summary.csv"
    where = (f"Dask scheduler {args.dask_scheduler}" if args.dask_scheduler else
             f"{args.jobs} worker process(es)" if args.jobs else "this process")
    _say(args, f"{len(jobs)} input file(s) -> {args.out} on {where}")
    progress = "none" if args.quiet else args.progress
    previous = signal.getsignal(signal.SIGTERM)
    signal.signal(signal.SIGTERM, _term_as_interrupt)     # stop cleanly, like Ctrl-C
    try:
        res = batch.run_batch(jobs, cfg, workers=args.jobs, scheduler=args.dask_scheduler,
                              resume=args.resume, sample=args.sample, summary=summary,
                              progress=progress)
    except ImportError as e:
        raise UsageError(str(e)) from e
    except OSError as e:
        if args.dask_scheduler:
            raise UsageError(f"Dask scheduler {args.dask_scheduler}: {e}") from e
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
    c = res.counts
    n = len(jobs)
    _say(args, f"{c['done']} done, {c['skipped']} skipped, {c['failed']} failed"
               + (f", {c['interrupted']} not finished" if c["interrupted"] else "")
               + f" of {n} in {res.seconds:.1f} s; summary: {res.summary}")
    if res.interrupted:
        _error(f"interrupted: {c['interrupted']} of {n} input(s) not finished; every output "
               "written is complete; rerun with --resume to finish")
        return EXIT_INTERRUPTED
    if c["failed"]:
        _error(f"{c['failed']} of {n} input(s) failed; see {res.summary}")
        return EXIT_FAILED
    return EXIT_OK


def _term_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _cmd_params(args: argparse.Namespace, cfg: CompletionConfig) -> int:
    sys.stdout.write(to_toml(cfg))
    return EXIT_OK


_COMMANDS = {"complete": _cmd_complete, "batch": _cmd_batch, "params": _cmd_params}


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (the console script exits with it)."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:                      # --help, --version, argparse's usage errors
        return int(e.code) if isinstance(e.code, int) else EXIT_USAGE
    try:
        cfg = config_from_args(args)
        return _COMMANDS[args.command](args, cfg)
    except UsageError as e:
        _error(str(e))
        return EXIT_USAGE
    except KeyboardInterrupt:
        _error("interrupted")
        return EXIT_INTERRUPTED


def console(argv: Sequence[str] | None = None) -> None:
    """The ``o3d-cpun`` script and ``python -m o3d_cpun``: :func:`main`, then exit with its
    status (see :func:`o3d_cpun.batch.exit_status`)."""
    from .batch import exit_status
    exit_status(main(argv))


if __name__ == "__main__":  # pragma: no cover
    console()
