"""The command line: ``o3d-cpun complete``, ``o3d-cpun batch`` and ``o3d-cpun params``.

Every completion setting is an option generated from :class:`~o3d_cpun.CompletionConfig`
(``density_threshold`` is ``--density-threshold``, a bool is ``--strict/--no-strict``), so
it has one name and one default everywhere; ``--config FILE.toml`` gives values by their
Python names and options override the file. ``--help`` shows the main settings,
``--help-all`` the expert settings too; every setting is accepted either way.

Exit status (:func:`exit_code`): 0 done, 1 an input could not be completed (or, for
``batch``, some input failed), 2 a usage or configuration error (nothing is run, nothing
is written), 130 interrupted (Ctrl-C or SIGTERM). Messages are one line and name the file
and the problem.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import sys
import threading
from pathlib import Path
from typing import Any, Iterator, Sequence

from .config import CompletionConfig, allowed, config_fields
from .errors import CompletionError, ConfigError

__all__ = ["main", "console", "build_parser", "config_from_args", "exit_code", "to_toml",
           "UsageError", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED = 0, 1, 2, 130
PROG = "o3d-cpun"
_DEST = "cfg_"
#: Keys a configuration file may not hold because they are options of the writers.
_WRITER_OPTIONS = {"completed_color": "--completed-color R G B",
                   "observed_color": "--observed-color R G B"}


class UsageError(CompletionError, ValueError):
    """Bad arguments or configuration: exit status 2, nothing run, nothing written."""


def exit_code(e: BaseException) -> int:
    """The documented exit status of an error that ends a command.

    2 for usage and configuration errors (:class:`UsageError`,
    :class:`~o3d_cpun.errors.ConfigError`, an output that would replace an input or
    cannot be written, no inputs), 130 for an interrupt, 1 for everything else (an input
    that cannot be read or completed)."""
    from .batch import NoInputsError
    from .jobs import OutputPathError
    if isinstance(e, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(e, (UsageError, ConfigError, OutputPathError, NoInputsError)):
        return EXIT_USAGE
    return EXIT_FAILED


# --- the parser -------------------------------------------------------------------------

def _parse_type(f: dataclasses.Field) -> type:
    if f.default is None:
        return int if "int" in str(f.type) and "float" not in str(f.type) else float
    return int if isinstance(f.default, int) else float


def _fmt_default(v: Any) -> str:
    if isinstance(v, tuple):
        return " ".join(f"{x:g}" if isinstance(x, float) else str(x) for x in v)
    if isinstance(v, bool):
        return "on" if v else "off"
    if isinstance(v, float):
        return f"{v:g}"
    return "None" if v is None else str(v)


def _field_help(f: dataclasses.Field) -> str:
    m = f.metadata
    rng = ""
    if m["kind"] == "off_or_factor":
        rng = f"; 0 or [1, {_num(m['hi'])}]"
    elif m["lo"] is not None and m["hi"] is not None:
        rng = f"; {'(' if m['lo_open'] else '['}{_num(m['lo'])}, {_num(m['hi'])}]"
    return f"{m['doc']} (default: {_fmt_default(f.default)}{rng})".replace("%", "%%")


def _num(x: float) -> str:
    if isinstance(x, int):
        return str(x)
    return str(int(x)) if x.is_integer() and abs(x) < 1e15 else f"{x:g}"


def _add_field(group: Any, f: dataclasses.Field, shown: bool) -> None:
    m = f.metadata
    flag = "--" + f.name.replace("_", "-")
    kw: dict[str, Any] = dict(dest=_DEST + f.name, default=None,
                              help=_field_help(f) if shown else argparse.SUPPRESS)
    if isinstance(f.default, bool):
        group.add_argument(flag, action=argparse.BooleanOptionalAction, **kw)
        return
    if m["kind"] == "layers":
        kw.update(nargs=2, type=int, metavar=("FIRST", "SECOND"))
    elif m["choices"]:
        kw.update(choices=m["choices"], metavar="{" + ",".join(m["choices"]) + "}")
    else:
        t = _parse_type(f)
        kw.update(type=t, metavar="PERCENT" if m["kind"] == "percent" else
                  ("N" if t is int else "X"))
    group.add_argument(flag, **kw)


def add_config_arguments(parser: argparse.ArgumentParser, show_all: bool = False) -> None:
    """``--config`` and one option per CompletionConfig field (each
    defaulting to None, i.e. not given); the expert ones are listed only with
    ``show_all`` and accepted always."""
    parser.add_argument("--config", metavar="FILE.toml", type=Path,
                        help="read settings from a TOML file (keys as below with _ for -); "
                             "options override it")
    main = parser.add_argument_group("main settings")
    for f in config_fields("main"):
        _add_field(main, f, True)
    expert = parser.add_argument_group("expert settings") if show_all else main
    for f in config_fields("expert"):
        _add_field(expert, f, show_all)


class _HelpAll(argparse.Action):
    """``--help-all``: the command's help with the expert settings listed, then exit."""

    def __init__(self, option_strings: Sequence[str], dest: str = argparse.SUPPRESS,
                 default: Any = argparse.SUPPRESS, help: str | None = None,
                 command: str = "") -> None:
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)
        self.command = command

    def __call__(self, parser, namespace, values, option_string=None) -> None:
        _subparsers(build_parser(show_all=True))[self.command].print_help()
        parser.exit()


def _help_all(p: argparse.ArgumentParser, command: str) -> None:
    p.add_argument("--help-all", action=_HelpAll, command=command,
                   help="show this help with the expert settings too, and exit")


def _subparsers(p: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


class _Parser(argparse.ArgumentParser):
    """argparse with its usage errors on one line, like every other message."""

    def error(self, message: str):
        self.exit(EXIT_USAGE, f"{PROG}: error: {message} (see {self.prog} --help)\n")


def _formatter(prog: str) -> argparse.HelpFormatter:
    return argparse.HelpFormatter(prog, max_help_position=32)


def _color(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and 0.0 <= v <= 1.0):
        raise argparse.ArgumentTypeError(f"a colour component is in [0, 1], got {text}")
    return v


def _writer_options(p: argparse.ArgumentParser) -> None:
    from .colors import COMPLETED_COLOR, OBSERVED_COLOR
    p.add_argument("--completed-color", nargs=3, type=_color, metavar=("R", "G", "B"),
                   help=f"colour of the completed points, 0-1 each (default: "
                        f"{_fmt_default(tuple(COMPLETED_COLOR))})")
    p.add_argument("--observed-color", nargs=3, type=_color, metavar=("R", "G", "B"),
                   help=f"colour of observed points where the input has none (default: "
                        f"{_fmt_default(tuple(OBSERVED_COLOR))})")
    p.add_argument("--sample", type=int, metavar="N",
                   help="for a mesh input: sample N points from its surface (seeded by "
                        "--seed) instead of using its vertices")
    p.add_argument("-q", "--quiet", action="store_true", help="print only errors")


def build_parser(show_all: bool = False) -> argparse.ArgumentParser:
    """The parser of the three commands; ``show_all`` lists the expert settings in help."""
    from . import __version__
    from .io import CLOUD_SUFFIXES, MESH_SUFFIXES, OUTPUT_SUFFIXES
    p = _Parser(
        prog=PROG, formatter_class=_formatter,
        description="Complete incomplete 3D point clouds with complex-valued product-unit "
                    "networks (CPUN).",
        epilog="Exit status: 0 done, 1 an input failed, 2 usage or configuration error, "
               "130 interrupted. See docs/CLI.md.")
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", required=True)

    c = sub.add_parser("complete", help="complete one file", formatter_class=_formatter,
                       usage=f"{PROG} complete IN -o OUT [options]",
                       description="Complete one point cloud or mesh file.")
    _help_all(c, "complete")
    c.add_argument("input", metavar="IN", help=f"a cloud ({' '.join(CLOUD_SUFFIXES)}) or a "
                   f"mesh (.ply with faces, {' '.join(MESH_SUFFIXES)})")
    c.add_argument("-o", "--output", metavar="OUT", required=True, type=Path,
                   help=f"the completed cloud ({' or '.join(OUTPUT_SUFFIXES)}) with the fields "
                        "completed and confidence")
    c.add_argument("--report", metavar="FILE.json", type=Path, help="write the JSON report")
    c.add_argument("--preview", metavar="FILE.png", type=Path,
                   help="write a figure of the observed and the completed points")
    c.add_argument("--html", metavar="FILE.html", type=Path,
                   help="write a review page: an offline 3-D view of the result and its report")
    c.add_argument("--mesh", metavar="FILE.ply", type=Path,
                   help="also write a screened Poisson surface of the completed cloud")
    _writer_options(c)
    add_config_arguments(c, show_all)

    b = sub.add_parser("batch", help="complete many files", formatter_class=_formatter,
                       usage=f"{PROG} batch INPUT... --out DIR [options]",
                       description="Complete every input file into a mirrored tree under "
                       "DIR: X.ply with X.report.json beside it, and a summary CSV.")
    _help_all(b, "batch")
    b.add_argument("inputs", metavar="INPUT", nargs="+",
                   help="files, folders (searched recursively) or globs ('scans/**/*.ply')")
    b.add_argument("--out", metavar="DIR", required=True, type=Path, help="output folder")
    b.add_argument("--format", choices=tuple(s[1:] for s in OUTPUT_SUFFIXES), default="ply",
                   help="output format (default: ply)")
    where = b.add_mutually_exclusive_group()
    where.add_argument("-j", "--jobs", type=int, metavar="N", default=1,
                       help="local worker processes, 0 = in this process (default: 1)")
    where.add_argument("--dask-scheduler", metavar="ADDRESS",
                       help="run on a Dask cluster (tcp://host:8786); paths must be the same "
                            "on every worker")
    b.add_argument("--resume", action="store_true",
                   help="skip inputs whose output and report are complete and unchanged")
    b.add_argument("--summary", metavar="FILE.csv", type=Path,
                   help="the summary CSV (default: DIR/summary.csv)")
    b.add_argument("--previews", action="store_true", help="write X.png beside each output")
    b.add_argument("--html", action="store_true",
                   help="write a review page X.html beside each output and DIR/index.html")
    b.add_argument("--mesh", action="store_true",
                   help="write a surface X.mesh.ply beside each output (screened Poisson)")
    b.add_argument("--progress", choices=("auto", "bar", "log", "none"), default="auto",
                   help="a bar on a terminal, log lines otherwise (default: auto)")
    _writer_options(b)
    add_config_arguments(b, show_all)

    q = sub.add_parser("params", help="print the settings as TOML", formatter_class=_formatter,
                       usage=f"{PROG} params [--all] [--config FILE.toml] [settings]",
                       description="Print the settings in force (defaults, --config, "
                       "options) as a TOML file to edit and pass back with --config.")
    _help_all(q, "params")
    q.add_argument("--all", action="store_true", help="list the expert settings too")
    add_config_arguments(q, show_all)
    return p


# --- configuration ------------------------------------------------------------------------

def config_from_args(args: argparse.Namespace) -> CompletionConfig:
    """Defaults, then the TOML file, then the options; raises UsageError naming the source."""
    cfg = CompletionConfig()
    if args.config is not None:
        values = _read_toml(args.config)
        for key, opt in _WRITER_OPTIONS.items():
            if key in values:
                raise UsageError(f"{args.config}: {key} is not a setting of the completion; "
                                 f"give the colour on the command line: {opt}")
        try:
            cfg = CompletionConfig.from_mapping(values)
        except ConfigError as e:
            raise UsageError(f"{args.config}: {e}") from e
    for f in config_fields():
        v = getattr(args, _DEST + f.name, None)
        if v is None:
            continue
        try:
            cfg = cfg.replace(**{f.name: tuple(v) if isinstance(v, list) else v})
        except ConfigError as e:
            raise UsageError(f"--{f.name.replace('_', '-')}: {e}") from e
    return cfg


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
            data = f.read()
    except FileNotFoundError:
        raise UsageError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise UsageError(f"{path}: is a folder, not a TOML file") from None
    except OSError as e:
        raise UsageError(f"{path}: cannot be read ({e.strerror or e})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        raise UsageError(f"{path}: not UTF-8 text (byte {e.start}); a TOML file is UTF-8")\
            from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise UsageError(f"{path}: not valid TOML: {e}") from None


def to_toml(cfg: CompletionConfig, expert: bool = False) -> str:
    """The settings as TOML under a heading per group, each key with its documentation
    as a comment. Without ``expert`` only the expert settings that differ from their
    defaults are listed (so the file still gives back ``cfg``)."""
    values = cfg.to_dict()
    defaults = CompletionConfig().to_dict()
    lines = [f"# {PROG} settings (pass back with --config FILE.toml)", "",
             "# --- main settings ---", ""]
    lines += _toml_fields(config_fields("main"), values)
    changed = [f for f in config_fields("expert") if values[f.name] != defaults[f.name]]
    if expert:
        lines += ["# --- expert settings ---", ""]
        lines += _toml_fields(config_fields("expert"), values)
    elif changed:
        lines += ["# --- expert settings (those changed; params --all lists every one) ---", ""]
        lines += _toml_fields(changed, values)
    else:
        lines += ["# expert settings at their defaults: o3d-cpun params --all lists them", ""]
    return "\n".join(lines)


def _toml_fields(fields: Iterator[dataclasses.Field] | list, values: dict) -> list[str]:
    lines = []
    for f in fields:
        lines.append(f"# {f.metadata['doc']} ({allowed(f)})")
        v = values[f.name]
        lines.append(f"# {f.name} =   (None: unset)" if v is None
                     else f"{f.name} = {json.dumps(v)}")
        lines.append("")
    return lines


# --- commands -----------------------------------------------------------------------------

def _say(args: argparse.Namespace, msg: str) -> None:
    if not getattr(args, "quiet", False):
        print(f"{PROG}: {msg}", file=sys.stderr, flush=True)


def _error(msg: str) -> None:
    print(f"{PROG}: error: {' '.join(str(msg).split())}", file=sys.stderr, flush=True)


def _message(e: BaseException, path: str | None = None, source: str | None = None) -> str:
    """One line for the user: the library's own errors by their message (naming the file),
    anything else with its type."""
    from .jobs import one_line
    if path is None:
        from .jobs import cli_spelling
        text = cli_spelling(" ".join(str(e).split()) or type(e).__name__)
        return text if isinstance(e, CompletionError) else f"{type(e).__name__}: {text}"
    line = one_line(e, path, source)
    return line.split(": ", 1)[1] if isinstance(e, CompletionError) else line


def _colors(args: argparse.Namespace) -> dict[str, Any]:
    return {k: tuple(getattr(args, k)) if getattr(args, k) is not None else None
            for k in ("completed_color", "observed_color")}


def _check_sample(args: argparse.Namespace) -> None:
    if args.sample is not None and args.sample < 1:
        raise UsageError(f"--sample must be a positive number of points, got {args.sample}")


def _check_review(args: argparse.Namespace) -> None:
    """--html needs plotly: say so before any work, not after the fit."""
    if args.html:
        from .optional import require
        try:
            require("plotly.graph_objects", "review", "plotly")
        except ImportError as e:
            raise UsageError(f"--html: {e}") from e


def _cmd_complete(args: argparse.Namespace, cfg: CompletionConfig) -> int:
    from .io import OUTPUT_SUFFIXES
    from .jobs import Job, JobOptions, check_outputs, execute
    out: Path = args.output
    if out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise UsageError(f"{out}: unsupported output type {out.suffix or '(none)'!r}; use "
                         f"{' or '.join(OUTPUT_SUFFIXES)}")
    if args.preview is not None and args.preview.suffix.lower() != ".png":
        raise UsageError(f"{args.preview}: the preview is a .png file")
    if args.html is not None and args.html.suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"{args.html}: the review page is an .html (or .htm) file")
    if args.mesh is not None and args.mesh.suffix.lower() != ".ply":
        raise UsageError(f"{args.mesh}: the surface mesh is written as .ply")
    _check_sample(args)
    _check_review(args)
    inputs = [args.input] + ([args.config] if args.config is not None else [])
    named = [("-o/--output", out), ("--report", args.report), ("--preview", args.preview),
             ("--html", args.html), ("--mesh", args.mesh)]
    check_outputs(inputs, [(w, p) for w, p in named if p is not None], probe=True)

    def opt(p: Path | None) -> str | None:
        return None if p is None else str(p)
    job = Job(input=args.input, rel=Path(args.input).name, output=str(out),
              report=opt(args.report), preview=opt(args.preview), html=opt(args.html),
              mesh=opt(args.mesh), path=os.path.abspath(args.input))
    opts = JobOptions(cfg, args.sample, cfg.threads, **_colors(args))
    try:
        with _training_bar(args, cfg) as progress:
            o = execute(job, opts, progress)
    except CompletionError as e:
        if exit_code(e) == EXIT_USAGE:
            raise
        _error(_message(e, args.input, job.source))
        return EXIT_FAILED
    except (OSError, ValueError, RuntimeError, MemoryError) as e:
        _error(_message(e, args.input, job.source))
        return EXIT_FAILED
    if o.warnings:
        _say(args, f"warning: {args.input}: {o.warnings}")
    also = "".join(f", {p}" for _, p in job.extras())
    if o.note:
        _say(args, f"{args.input}: {o.points_in} points, {o.note}; wrote {out} with the input "
                   f"points only{also} ({o.seconds:.1f} s)")
    else:
        _say(args, f"{args.input}: {o.points_in} points + {o.points_added} completed -> {out}"
                   f"{also} ({o.seconds:.1f} s)")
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
    _check_sample(args)
    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"{args.out}: --out must be a folder, this is a file")
    _check_review(args)
    jobs = batch.plan_jobs(args.inputs, args.out, args.format, previews=args.previews,
                           html=args.html, meshes=args.mesh)
    summary = args.summary if args.summary is not None else args.out / "summary.csv"
    index = args.out / batch.INDEX_NAME if args.html else None
    also = [args.config] if args.config is not None else []
    batch.check_plan(jobs, summary, also, index)             # before the first line of work
    where = (f"Dask scheduler {args.dask_scheduler}" if args.dask_scheduler else
             f"{args.jobs} worker process(es)" if args.jobs else "this process")
    _say(args, f"{len(jobs)} input file(s) -> {args.out} on {where}")
    try:
        res = batch.run_batch(jobs, cfg, workers=args.jobs, scheduler=args.dask_scheduler,
                              resume=args.resume, sample=args.sample, summary=summary,
                              progress="none" if args.quiet else args.progress,
                              also_inputs=also, **_colors(args))
    except ImportError as e:
        raise UsageError(str(e)) from e
    except OSError as e:
        if args.dask_scheduler:
            raise UsageError(f"Dask scheduler {args.dask_scheduler}: {e}") from e
        raise
    index_error = "" if index is None else _write_index(res, jobs, index)
    c = res.counts
    n = len(jobs)
    nothing = f", {res.n_nothing} with nothing to complete" if res.n_nothing else ""
    _say(args, f"{c['done']} done, {c['skipped']} skipped, {c['failed']} failed"
               + (f", {c['interrupted']} not finished" if c["interrupted"] else "")
               + f" of {n}{nothing} in {res.seconds:.1f} s"
               + (f"; summary: {res.summary}" if res.summary is not None else "")
               + (f"; review: {index}" if index is not None and not index_error else ""))
    if res.summary_error:
        _error(res.summary_error)
    if index_error:
        _error(index_error)
    if res.interrupted:
        _error(f"interrupted: {c['interrupted']} of {n} input(s) not finished; every output "
               "written is complete; rerun with --resume to finish")
        return EXIT_INTERRUPTED
    if c["failed"]:
        _error(f"{c['failed']} of {n} input(s) failed; see {res.summary or 'the lines above'}")
        return EXIT_FAILED
    return EXIT_FAILED if res.summary_error or index_error else EXIT_OK


def _write_index(res: Any, jobs: Sequence[Any], index: Path) -> str:
    """The review index of a batch (every input a row, the pages of the finished ones
    linked, skipped ones included); "" when written, else the error to report."""
    from .review import batch_rows, write_review_index
    try:
        rows = batch_rows(res.outcomes, [j.html for j in jobs], [j.rel for j in jobs])
        write_review_index(rows, index)
    except OSError as e:
        return f"{index}: the review index cannot be written ({e.strerror or e})"
    except CompletionError as e:
        return f"{index}: the review index cannot be written: {e}"
    return ""


def _cmd_params(args: argparse.Namespace, cfg: CompletionConfig) -> int:
    sys.stdout.write(to_toml(cfg, expert=args.all))
    return EXIT_OK


_COMMANDS = {"complete": _cmd_complete, "batch": _cmd_batch, "params": _cmd_params}


def _term_as_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status (the console script exits with it).

    SIGTERM is handled like Ctrl-C while a command runs: temporary files are removed and
    the status is 130."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:                      # --help, --version, argparse's usage errors
        return int(e.code) if isinstance(e.code, int) else EXIT_USAGE
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.getsignal(signal.SIGTERM) if main_thread else None
    try:
        if main_thread:
            signal.signal(signal.SIGTERM, _term_as_interrupt)
        cfg = config_from_args(args)
        return _COMMANDS[args.command](args, cfg)
    except KeyboardInterrupt:
        _error("interrupted")
        return EXIT_INTERRUPTED
    except CompletionError as e:
        _error(_message(e))
        return exit_code(e)
    except Exception as e:     # an unexpected failure still ends as one documented line
        _error(_message(e))
        return EXIT_FAILED
    finally:
        if main_thread:
            signal.signal(signal.SIGTERM, previous)


def console(argv: Sequence[str] | None = None) -> None:
    """The ``o3d-cpun`` script and ``python -m o3d_cpun``: :func:`main`, then exit with its
    status (see :func:`o3d_cpun.batch.exit_status`)."""
    from .batch import exit_status
    exit_status(main(argv))


if __name__ == "__main__":  # pragma: no cover
    console()
