"""The command line: ``o3d-cpun complete``, ``o3d-cpun batch`` and ``o3d-cpun params``.

Every completion setting is an option generated from :class:`~o3d_cpun.CompletionConfig`
(``density_threshold`` is ``--density-threshold``, a bool is ``--strict/--no-strict``), so
it has one name and one default everywhere; ``--config FILE.toml`` gives values by their
Python names and options override the file. ``--help`` shows the main settings,
``--help-all`` the expert settings too; every setting is accepted either way.

Exit status (:func:`exit_code`): 0 done, 1 an input could not be completed (or, for
``batch``, some input failed), 2 a usage or configuration error (nothing is run, nothing
is written), 130 interrupted (Ctrl-C or SIGTERM). Messages are one line and name the file
and the problem. The parser and the settings its options give are built in
:mod:`o3d_cpun.cli.options`.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
import time
from pathlib import Path
from typing import Any, Sequence

from .options import (EXIT_FAILED, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, PROG, UsageError,
                      build_parser, config_from_args, to_toml)
from ..config import CompletionConfig
from ..errors import CompletionError, ConfigError

__all__ = ["main", "console", "build_parser", "config_from_args", "exit_code", "to_toml",
           "UsageError", "EXIT_OK", "EXIT_FAILED", "EXIT_USAGE", "EXIT_INTERRUPTED"]


def exit_code(e: BaseException) -> int:
    """The documented exit status of an error that ends a command.

    2 for usage and configuration errors (:class:`UsageError`,
    :class:`~o3d_cpun.errors.ConfigError`, an output that would replace an input or
    cannot be written, no inputs), 130 for an interrupt, 1 for everything else (an input
    that cannot be read or completed)."""
    from ..batch.runner import NoInputsError
    from ..batch.jobs import OutputPathError
    if isinstance(e, KeyboardInterrupt):
        return EXIT_INTERRUPTED
    if isinstance(e, (UsageError, ConfigError, OutputPathError, NoInputsError)):
        return EXIT_USAGE
    return EXIT_FAILED


# --- commands -----------------------------------------------------------------------------

def _say(args: argparse.Namespace, msg: str) -> None:
    if not getattr(args, "quiet", False):
        print(f"{PROG}: {msg}", file=sys.stderr, flush=True)


def _error(msg: str) -> None:
    print(f"{PROG}: error: {' '.join(str(msg).split())}", file=sys.stderr, flush=True)


def _message(e: BaseException, path: str | None = None, source: str | None = None) -> str:
    """One line for the user: the library's own errors by their message (naming the file),
    anything else with its type."""
    from ..batch.jobs import one_line
    if path is None:
        from ..batch.jobs import cli_spelling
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
        from ..optional import require
        try:
            require("plotly.graph_objects", "review", "plotly")
        except ImportError as e:
            raise UsageError(f"--html: {e}") from e


def _cmd_complete(args: argparse.Namespace, cfg: CompletionConfig) -> int:
    from ..io import OUTPUT_SUFFIXES
    from ..batch.job import Job, JobOptions
    from ..batch.jobs import check_outputs, execute
    out: Path | None = args.output
    if out is None and all(p is None for p in (args.report, args.html, args.preview,
                                               args.mesh)):
        raise UsageError("nothing to write: give -o OUT (the completed cloud), --report, "
                         "--html, --preview or --mesh")
    if out is not None and out.suffix.lower() not in OUTPUT_SUFFIXES:
        raise UsageError(f"{out}: unsupported output type {out.suffix or '(none)'!r}; use "
                         f"{' or '.join(OUTPUT_SUFFIXES)}")
    region = None
    if args.region is not None:
        lo, hi = tuple(args.region[:3]), tuple(args.region[3:])
        if not all(math.isfinite(v) for v in args.region) or any(a > b for a, b in
                                                                   zip(lo, hi)):
            raise UsageError(f"--region {' '.join(f'{v:g}' for v in args.region)}: the box is "
                             "X0 Y0 Z0 X1 Y1 Z1, finite, the first corner at most the second")
        region = (lo, hi)
    if args.preview is not None and args.preview.suffix.lower() != ".png":
        raise UsageError(f"{args.preview}: the preview is a .png file")
    if args.html is not None and args.html.suffix.lower() not in (".html", ".htm"):
        raise UsageError(f"{args.html}: the review page is an .html (or .htm) file")
    if args.mesh is not None and args.mesh.suffix.lower() != ".ply":
        raise UsageError(f"{args.mesh}: the surface mesh is written as .ply")
    _check_sample(args)
    _check_review(args)
    inputs = [args.input] + ([args.config] if args.config is not None else [])
    named = [(w, p) for w, p in (("-o/--output", out), ("--report", args.report),
                                 ("--preview", args.preview), ("--html", args.html),
                                 ("--mesh", args.mesh)) if p is not None]
    check_outputs(inputs, named, probe=True)
    if args.report is not None and args.report.suffix.lower() != ".json":
        raise UsageError(f"{args.report}: the report is a .json file")
    if not args.mkdir:
        for what, p in named:
            folder = os.path.dirname(os.path.abspath(p))
            if not os.path.isdir(folder):
                raise UsageError(f"{what} {p}: the folder {folder} does not exist (create "
                                 "it, or pass --mkdir to have it created)")

    def opt(p: Path | None) -> str | None:
        return None if p is None else str(p)
    job = Job(input=args.input, rel=Path(args.input).name, output=opt(out) or "",
              report=opt(args.report), preview=opt(args.preview), html=opt(args.html),
              mesh=opt(args.mesh), path=os.path.abspath(args.input))
    opts = JobOptions(cfg, args.sample, cfg.threads, **_colors(args),
                      viewpoint=None if args.viewpoint is None else tuple(args.viewpoint),
                      region=region)
    try:
        with _Progress(args, cfg) as progress:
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
        from ..batch.jobs import cli_spelling
        _say(args, f"warning: {args.input}: {cli_spelling(o.warnings)}")
    wrote = ", ".join(p for _, p in job.outputs())
    if o.note:
        _say(args, f"{args.input}: {o.points_in} points, {o.note}; wrote {wrote}"
                   + (" (the input points only)" if out is not None else "")
                   + f" ({o.seconds:.1f} s)")
    else:
        holes = f"; holes: {o.surfaces}" if o.surfaces else ""
        if o.estimated_error is not None:
            holes += f"; estimated error {o.estimated_error:.2g} % of the diagonal (median)"
        _say(args, f"{args.input}: {o.points_in} points + {o.points_added} completed{holes}"
                   f" -> {wrote} ({o.seconds:.1f} s)")
    return EXIT_OK


class _Progress:
    """What ``complete`` shows while it runs (``--progress``): on a terminal a bar named
    after the stage running (the fit's epochs counted on it), in a log one line as each
    stage starts (read, pose, detect, fit, generate, confidence, merge, write) with the
    seconds since the start; nothing with ``none`` or ``--quiet``."""

    def __init__(self, args: argparse.Namespace, cfg: CompletionConfig) -> None:
        mode = "none" if args.quiet else args.progress
        if mode == "auto":
            mode = "bar" if sys.stderr.isatty() else "log"
        self.mode, self.name = mode, args.input
        self.bar = None
        self.fit, self.last, self.current = 0, 0, ""
        self.t0 = time.perf_counter()
        if mode == "bar":
            from tqdm import tqdm
            self.bar = tqdm(total=cfg.epochs, unit="epoch", desc="reading", file=sys.stderr,
                            leave=False, dynamic_ncols=True)

    def stage(self, name: str) -> None:
        if name == self.current:
            return
        self.current = name
        if self.bar is not None:
            self.bar.set_description(name, refresh=True)
        elif self.mode == "log":
            from ..batch.runner import printable
            print(f"{PROG}: {printable(self.name)}: {name} "
                  f"({time.perf_counter() - self.t0:.1f} s)", file=sys.stderr, flush=True)

    def __call__(self, epoch: int, epochs: int, loss: float) -> None:
        if self.bar is None:
            return
        if epoch < self.last or self.fit == 0:    # a fit has started (another: a retry...)
            self.fit += 1
            if self.fit > 1:
                self.bar.set_description(f"fit ({self.fit})", refresh=False)
            self.bar.reset(total=epochs)
        self.last = epoch
        self.bar.n = epoch
        self.bar.set_postfix(loss=f"{loss:.3g}", refresh=True)

    def __enter__(self):
        return None if self.mode == "none" else self

    def __exit__(self, *exc: Any) -> None:
        if self.bar is not None:
            self.bar.close()


def _cmd_batch(args: argparse.Namespace, cfg: CompletionConfig) -> int:
    from ..batch import runner as batch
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
    if summary.suffix.lower() != ".csv":
        raise UsageError(f"{summary}: the summary is a .csv file")
    where = (f"Dask scheduler {args.dask_scheduler}" if args.dask_scheduler else
             f"{args.jobs} worker process(es)" if args.jobs else "this process")
    _say(args, f"{len(jobs)} input file(s) -> {args.out} on {where}")
    try:
        res = batch.run_batch(jobs, cfg, workers=args.jobs, scheduler=args.dask_scheduler,
                              resume=args.resume, sample=args.sample, summary=summary,
                              progress="none" if args.quiet else args.progress,
                              also_inputs=also, **_colors(args),
                              review_script=args.out / PLOTLY_JS if args.html else None)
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


#: The script the review pages of a batch share, in its output folder.
PLOTLY_JS = "plotly.min.js"


def _write_index(res: Any, jobs: Sequence[Any], index: Path) -> str:
    """The review index of a batch (every input a row, the pages of the finished ones
    linked, skipped ones included); "" when written, else the error to report."""
    from ..review.page import batch_rows, write_review_index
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
    status (see :func:`o3d_cpun.batch.pool.exit_status`)."""
    status = main(argv)
    pool = sys.modules.get("o3d_cpun.batch.pool")    # no pool ran when it was never loaded
    if pool is not None:
        pool.exit_status(status)
    sys.exit(status)


if __name__ == "__main__":  # pragma: no cover
    console()
