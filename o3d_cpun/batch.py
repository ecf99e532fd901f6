"""The batch runner: many files through one configuration, on local processes or Dask.

:func:`plan_jobs` maps every input to its own outputs (the input tree mirrored under the
output folder); :func:`run_batch` checks the whole plan before the first fit (no output
replaces an input, no two outputs share a path, every output folder is writable), runs
each file through the job runner shared with ``o3d-cpun complete``
(:func:`o3d_cpun.jobs.run_job`) on local worker processes or on a Dask cluster, and
writes the summary CSV. A file that fails is a failed row, never the end of the batch.

Every file uses the configuration's seed, and the torch thread count per worker is fixed
by the number of workers per machine (not by scheduling), so the same inputs give the same
outputs on ``jobs=1``, ``jobs=2`` or Dask whenever the thread count per worker is the same
(pass ``threads`` in the configuration to pin it).
"""

from __future__ import annotations

import csv
import ctypes
import io as _io
import json
import multiprocessing
import os
import re
import signal
import sys
import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path, PurePosixPath
from typing import Any, Callable, Iterable, Sequence

from .atomic import write_json, write_text
from .config import CompletionConfig
from .errors import CompletionError, WorkerDiedError
from .io import INPUT_SUFFIXES, OUTPUT_SUFFIXES
from .jobs import (Color, Job, JobOptions, Outcome, OutputPathError, check_outputs,
                   is_complete, one_line, run_job, sha256)

__all__ = ["Job", "JobOptions", "Outcome", "BatchResult", "NoInputsError", "OutputPathError",
           "WorkerDiedError", "plan_jobs", "check_plan", "run_job", "run_batch", "run_local",
           "is_complete", "write_summary", "write_json", "threads_per_worker",
           "available_cores", "exit_status", "sha256", "SUMMARY_FIELDS", "MESH_SUFFIX",
           "INDEX_NAME"]

#: What ``X.ply``'s surface mesh is called (``batch --mesh``): ``X.mesh.ply``.
MESH_SUFFIX = ".mesh.ply"
#: The review index of ``batch --html``, in the output folder.
INDEX_NAME = "index.html"
SUMMARY_FIELDS = ("input", "output", "status", "points_in", "points_added", "seconds",
                  "error", "warnings", "note")
#: A running batch rewrites its summary this often (unfinished files "pending").
SUMMARY_EVERY_S = 30.0
#: How often a waiting batch checks that no worker died unnoticed (seconds).
WEDGE_CHECK_S = 5.0
#: How often a worker checks that the batch that started it is still alive (seconds).
PARENT_CHECK_S = 1.0
#: Executor manager threads still alive after their pool was torn down (see exit_status).
WEDGED_MANAGERS: list = []
_MAGIC = re.compile(r"[*?\[]")
#: A spreadsheet reads a cell starting with one of these as a formula.
_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
_PR_SET_PDEATHSIG = 1


class NoInputsError(CompletionError, ValueError):
    """The batch inputs name nothing to process (a missing path, a glob without matches)."""


@dataclass
class BatchResult:
    """Every job's outcome in input order, and where the summary went (``summary`` None and
    ``summary_error`` set when the final summary could not be written)."""

    outcomes: list[Outcome]
    summary: Path | None
    interrupted: bool = False
    seconds: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)
    summary_error: str = ""

    def count(self, status: str) -> int:
        return sum(o.status == status for o in self.outcomes)

    @property
    def n_failed(self) -> int:
        return self.count("failed")

    @property
    def n_nothing(self) -> int:
        """Files done (or skipped) with nothing to complete."""
        return sum(bool(o.note) and o.status in ("done", "skipped") for o in self.outcomes)


# --- planning ---------------------------------------------------------------------------

def plan_jobs(inputs: Sequence[str | os.PathLike], out_dir: str | os.PathLike,
              fmt: str = "ply", previews: bool = False, html: bool = False,
              meshes: bool = False) -> list[Job]:
    """One job per input file; the output tree mirrors the input tree.

    ``inputs`` are files, folders (searched recursively for the types in
    :data:`~o3d_cpun.io.INPUT_SUFFIXES`; hidden files and folders skipped, links to
    folders not followed) or globs (``**`` allowed). Each input is named by its path
    relative to the deepest folder that holds every input's root (a folder itself, a
    file's folder, a glob's fixed part), as spelt, never by where a symbolic link points:
    ``batch scans/ --out done/`` writes ``done/a/b.ply`` for ``scans/a/b.pcd``. An output
    is the relative path without its suffix plus ``.ply`` (or ``.pcd``); inputs that would
    share an output keep their whole name (``a.xyz`` and ``a.pcd`` give ``a.xyz.ply`` and
    ``a.pcd.ply``), and so on until every output is distinct. Each output ``X.ply`` has its
    report ``X.report.json`` beside it, and where asked for its preview ``X.png``
    (``previews``), review page ``X.html`` (``html``; the batch's index is then
    ``out_dir/index.html``) and surface ``X.mesh.ply`` (``meshes``). Names are chosen so
    that no two of all these files share a path: an input whose files would meet another
    input's (``x.mesh.xyz`` gives ``x.mesh.ply``, the mesh of ``x.ply``) or the index
    keeps its whole name too.

    Files under ``out_dir`` (also through a link) are never inputs, so ``out_dir`` may lie
    inside an input folder; an input folder at or inside ``out_dir``, or a file named
    explicitly there, is refused.

    Raises NoInputsError for a path that does not exist, a glob that matches nothing, or
    no input file at all; OutputPathError for an input at or inside ``out_dir``.
    """
    suffix = "." + fmt.lower().lstrip(".")
    if suffix not in OUTPUT_SUFFIXES:
        raise NoInputsError(f"unsupported output format {fmt!r}; use one of "
                            f"{', '.join(s[1:] for s in OUTPUT_SUFFIXES)}")
    outs = {os.path.abspath(out_dir), os.path.realpath(out_dir)}

    def in_out(p: str) -> bool:
        return any(_inside(q, o) for q in (os.path.abspath(p), os.path.realpath(p))
                   for o in outs)

    found: dict[str, str] = {}            # absolute path (links kept) -> as spelt
    roots: list[str] = []
    for arg in map(os.fspath, inputs):
        if _MAGIC.search(arg):
            import glob
            hits = [h for h in sorted(glob.glob(arg, recursive=True))
                    if os.path.isfile(h) and Path(h).suffix.lower() in INPUT_SUFFIXES]
            if not hits:
                raise NoInputsError(f"{arg}: the pattern matches no {'/'.join(INPUT_SUFFIXES)}"
                                    " file")
            hits = [h for h in hits if not in_out(h)]
            roots.append(_glob_root(arg))
        elif os.path.isdir(arg):
            if in_out(arg):
                raise OutputPathError(f"{arg}: the input folder is --out {out_dir} or lies "
                                      "inside it; choose an output folder outside the inputs")
            hits = sorted(h for h in _walk(arg) if not in_out(h))
            roots.append(os.path.abspath(arg))
        elif os.path.lexists(arg):
            if in_out(arg):
                raise OutputPathError(f"{arg}: the input lies inside --out {out_dir}; choose "
                                      "an output folder outside the inputs")
            hits = [arg]
            roots.append(os.path.dirname(os.path.abspath(arg)))
        else:
            raise NoInputsError(f"{arg}: no such file or folder")
        for h in hits:
            found.setdefault(os.path.abspath(h), h)
    if not found:
        raise NoInputsError("no input files: the inputs hold no "
                            f"{' '.join(INPUT_SUFFIXES)} file outside --out")
    try:
        base = os.path.commonpath(roots)
    except ValueError:                    # different drives: names alone
        base = ""
    rels: dict[str, PurePosixPath] = {}
    for f in found:
        rel = os.path.relpath(f, base) if base else os.path.basename(f)
        if rel.startswith(".."):
            rel = os.path.basename(f)
        rels[f] = PurePosixPath(Path(rel).as_posix())
    extras = [(".report.json", True), (".png", previews), (".html", html),
              (MESH_SUFFIX, meshes)]
    suffixes = [suffix] + [s for s, wanted in extras if wanted]
    names = _output_names(list(rels.values()), suffixes, {INDEX_NAME} if html else set())
    out = Path(os.path.abspath(out_dir))

    def beside(name: str, ending: str, wanted: bool = True) -> str | None:
        return str(out / (name + ending)) if wanted else None

    jobs = []
    for f in sorted(found, key=lambda f: rels[f].as_posix()):
        name = names[rels[f]]
        jobs.append(Job(input=found[f], rel=rels[f].as_posix(), output=beside(name, suffix),
                        report=beside(name, ".report.json"),
                        preview=beside(name, ".png", previews), path=f,
                        html=beside(name, ".html", html),
                        mesh=beside(name, MESH_SUFFIX, meshes)))
    return jobs


def _output_names(rels: list[PurePosixPath], suffixes: Sequence[str] = (".ply",),
                  reserved: set[str] = frozenset()) -> dict[PurePosixPath, str]:
    """Each relative path's output name without the suffix: the path less its suffix, or
    the whole path where one of the files it names (the name plus each of ``suffixes``)
    is named by another input too or is one of ``reserved`` (repeated until no file is
    named twice; whole paths are distinct and end in an input suffix, which no suffix of
    ``suffixes`` is followed by, so this ends)."""
    whole: set[PurePosixPath] = set()
    while True:
        names = {r: r.as_posix() if r in whole else r.with_suffix("").as_posix() for r in rels}
        claims: dict[str, set[PurePosixPath]] = {}
        for r, name in names.items():
            for s in suffixes:
                claims.setdefault(name + s, set()).add(r)
        shared = [rs for f, rs in claims.items() if len(rs) > 1 or f in reserved]
        if not shared:
            return names
        promote = {r for rs in shared for r in rs} - whole
        if not promote:                     # cannot happen: see above
            raise OutputPathError(f"inputs {sorted(r.as_posix() for r in shared[0])} would "
                                  "share one output")
        whole |= promote


def _walk(folder: str) -> Iterable[str]:
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for f in filenames:
            if not f.startswith(".") and Path(f).suffix.lower() in INPUT_SUFFIXES:
                yield os.path.join(dirpath, f)


def _glob_root(pattern: str) -> str:
    parts = Path(pattern).parts
    fixed = []
    for part in parts[:-1]:
        if _MAGIC.search(part):
            break
        fixed.append(part)
    return os.path.abspath(os.path.join(*fixed)) if fixed else os.getcwd()


def _inside(p: str, folder: str) -> bool:
    """``p`` is ``folder`` or lies below it (lexically)."""
    try:
        return os.path.commonpath([p, folder]) == folder
    except ValueError:
        return False


def check_plan(jobs: Sequence[Job], summary: str | os.PathLike | None = None,
               also_inputs: Iterable[str | os.PathLike] = (),
               index: str | os.PathLike | None = None) -> None:
    """Everything :func:`run_batch` checks before the first fit: no output, report,
    mesh, preview, review page, summary or review ``index`` replaces an input (or
    ``also_inputs``: a configuration file), no two share a path, and every one of their
    folders is (or can be made) a writable folder. Raises OutputPathError naming the
    first problem."""
    inputs = [j.source for j in jobs] + [os.fspath(p) for p in also_inputs]
    outputs = [(what, p) for j in jobs for what, p in j.outputs()]
    if summary is not None:
        outputs.append(("--summary", os.fspath(summary)))
    if index is not None:
        outputs.append(("the review index", os.fspath(index)))
    check_outputs(inputs, outputs, probe=True)


# --- the summary ------------------------------------------------------------------------

def _cell(v: Any) -> Any:
    """A spreadsheet never runs a cell as a formula: text starting with = + - @ (or a tab
    or carriage return) gets a leading single quote."""
    if isinstance(v, str) and v.startswith(_FORMULA_START):
        return "'" + v
    return v


def _row(o: Outcome, here: Path) -> dict[str, Any]:
    d = o.as_dict()
    if o.status not in ("done", "skipped"):
        d["output"] = ""                        # nothing was written for it
    elif d["output"]:
        out = Path(d["output"])
        if out.is_absolute() and _inside(str(out), str(here)):
            d["output"] = out.relative_to(here).as_posix()
    if d["seconds"] is not None:
        d["seconds"] = f"{d['seconds']:.3f}"
    return {k: _cell("" if d[k] is None else d[k]) for k in SUMMARY_FIELDS}


def write_summary(path: str | os.PathLike, outcomes: Iterable[Outcome]) -> Path:
    """The summary CSV (columns :data:`SUMMARY_FIELDS`), written atomically.

    ``output`` is relative to the summary's folder when it lies below it; text cells
    that a spreadsheet would read as a formula start with a single quote."""
    path = Path(path)
    here = Path(os.path.abspath(path.parent))
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(SUMMARY_FIELDS), lineterminator="\n")
    w.writeheader()
    for o in outcomes:
        w.writerow(_row(o, here))
    write_text(path, buf.getvalue())
    return path


# --- workers ----------------------------------------------------------------------------

def available_cores() -> int:
    """CPU cores this process may use (the affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def threads_per_worker(workers: int, cores: int | None = None) -> int:
    """Torch threads per worker so that ``workers`` processes do not oversubscribe."""
    cores = available_cores() if cores is None else cores
    return max(1, cores // max(1, workers))



def _init_worker(threads: int, parent: int) -> None:
    # Ctrl-C goes to the whole process group: the parent decides, workers carry on until
    # it stops them. SIGTERM ends the job through SystemExit so temporary files are removed.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_term)
    _die_with(parent)
    if threads:
        import torch
        torch.set_num_threads(threads)


def _die_with(parent: int) -> None:
    """End this worker when the batch process ``parent`` ends, even by SIGKILL: on Linux
    the kernel sends SIGKILL (PR_SET_PDEATHSIG); everywhere a watchdog thread sees the
    parent process id change (the orphan is adopted) and exits."""
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent:                # it died before the line above
        os._exit(1)
    threading.Thread(target=_watch_parent, args=(parent,), daemon=True,
                     name="o3d-cpun-parent-watch").start()


def _watch_parent(parent: int) -> None:
    while True:
        time.sleep(PARENT_CHECK_S)
        if os.getppid() != parent:
            os._exit(1)


_IN_JOB = False


def _exit_on_term(signum: int, frame: Any) -> None:
    if _IN_JOB:
        raise SystemExit(128 + signum)        # through the job's cleanup, then _pool_job
    os._exit(128 + signum)


def _pool_job(call: Callable[[Any, JobOptions], Any], task: Any, options: JobOptions) -> Any:
    """``call(task, options)`` (:func:`run_job` for a batch) in a worker process; a
    SIGTERM (the batch stopping it) ends the process once the job's temporary files are
    removed, instead of the pool's worker loop carrying on."""
    global _IN_JOB
    _IN_JOB = True
    try:
        return call(task, options)
    except SystemExit as e:
        os._exit(e.code if isinstance(e.code, int) else 1)
    finally:
        _IN_JOB = False


def _dask_job(job: Job, options: JobOptions, threads: dict[str, int]) -> Outcome:
    from distributed import get_worker
    t = options.config.threads or threads.get(get_worker().address, options.threads)
    return run_job(job, JobOptions(options.config, options.sample, t,
                                   options.completed_color, options.observed_color))


# --- the batch --------------------------------------------------------------------------

def run_batch(jobs: Sequence[Job], config: CompletionConfig | None = None, *,
              workers: int = 1, scheduler: Any = None, resume: bool = False,
              sample: int | None = None, summary: str | os.PathLike | None = None,
              progress: str | Callable[[Outcome, int, int], None] = "auto",
              completed_color: Color | None = None, observed_color: Color | None = None,
              also_inputs: Iterable[str | os.PathLike] = ()) -> BatchResult:
    """Run ``jobs`` and write the summary CSV.

    Parameters
    ----------
    jobs : from :func:`plan_jobs`
    config : CompletionConfig; every file uses its seed
    workers : local worker processes (0 = in this process); ignored with ``scheduler``
    scheduler : a Dask scheduler address ("tcp://host:8786") or a ``distributed.Client``
    resume : skip the jobs whose output and report are complete (:func:`is_complete`)
    sample : points to sample from each mesh's surface (None = its vertices)
    summary : path of the summary CSV (None = none)
    progress : "auto" (a bar on a terminal, log lines otherwise), "bar", "log", "none", or
        a callable(outcome, finished, total)
    completed_color, observed_color : the writer's colours (None = the defaults)
    also_inputs : other files the run reads (a configuration file): never replaced

    Returns
    -------
    BatchResult, also when interrupted by Ctrl-C (``interrupted=True``; the unfinished
    jobs are "interrupted"). A worker process that dies (killed, crashed) fails only the
    file it was working on: the files in flight with it are retried one at a time.

    Raises
    ------
    OutputPathError : before any work, when :func:`check_plan` refuses the plan.
    """
    t0 = time.perf_counter()
    cfg = config if config is not None else CompletionConfig()
    check_plan(jobs, summary, also_inputs)
    base = JobOptions(cfg, sample, 0, completed_color, observed_color)
    outcomes: dict[int, Outcome] = {}
    todo: list[int] = []
    for i, j in enumerate(jobs):
        if resume and is_complete(j, base):
            outcomes[i] = _from_report(j, "skipped")
        else:
            todo.append(i)
    report = _reporter(progress, len(jobs), len(outcomes))
    last_write = [time.monotonic()]

    def table(rest: str) -> list[Outcome]:
        return [outcomes.get(i) or Outcome(j.input, j.output, rest) for i, j in enumerate(jobs)]

    def finished(i: int, o: Outcome) -> None:
        outcomes[i] = o
        report(o, len(outcomes), len(jobs))
        if summary is not None and time.monotonic() - last_write[0] > SUMMARY_EVERY_S:
            last_write[0] = time.monotonic()
            try:
                write_summary(summary, table("pending"))     # a long batch shows its state
            except OSError:
                pass                # the final write reports it; the work goes on

    def with_threads(threads: int) -> JobOptions:
        return JobOptions(cfg, sample, threads, completed_color, observed_color)

    interrupted = False
    try:
        if not todo:
            pass
        elif scheduler is not None:
            _run_dask(jobs, todo, base, scheduler, finished)
        elif workers <= 0:
            opts = with_threads(cfg.threads)
            for i in todo:
                finished(i, run_job(jobs[i], opts))
        else:
            # threads from the worker count, not from what is left to do: a resumed batch
            # computes exactly as the first run did
            opts = with_threads(cfg.threads or threads_per_worker(workers))
            _run_local(jobs, todo, opts, min(workers, len(todo)), finished)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        close = getattr(report, "close", None)
        if close:
            close()
    if interrupted:
        # a worker may have finished a file (its report is written last) after the
        # interrupt reached this process and before its result did: what is on disk counts
        for i in todo:
            if i not in outcomes and is_complete(jobs[i], base):
                outcomes[i] = _from_report(jobs[i], "done")
    final = table("interrupted")
    path, problem = None, ""
    if summary is not None:
        try:
            path = write_summary(summary, final)
        except OSError as e:
            problem = f"{summary}: the summary cannot be written ({e.strerror or e})"
    res = BatchResult(final, path, interrupted, time.perf_counter() - t0,
                      summary_error=problem)
    res.counts = {s: res.count(s) for s in ("done", "skipped", "failed", "interrupted")}
    return res


def _from_report(job: Job, status: str) -> Outcome:
    """The outcome of a job whose complete output and report are on disk."""
    try:
        rep = json.loads(Path(job.report).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        rep = {}
    secs = rep.get("seconds", {})
    return Outcome(job.input, job.output, status, rep.get("points_in"),
                   rep.get("points_added"), secs.get("job", secs.get("total")),
                   warnings=" | ".join(rep.get("warnings", [])), note=rep.get("note", ""))


def _run_local(jobs: Sequence[Job], todo: list[int], opts: JobOptions, n: int,
               finished: Callable[[int, Outcome], None]) -> None:
    def died(k: int) -> Outcome:
        e = WorkerDiedError(f"{jobs[k].input}: the worker process died (killed or crashed) "
                            "while completing this file, twice")
        return Outcome(jobs[k].input, jobs[k].output, "failed", error=one_line(e, jobs[k].input))
    run_local(jobs, todo, opts, n, finished, died)


def run_local(tasks: Sequence[Any], todo: Iterable[int], opts: JobOptions, n: int,
              finished: Callable[[int, Any], None], died: Callable[[int], Any], *,
              call: Callable[[Any, JobOptions], Any] = run_job) -> None:
    """``call(tasks[i], opts)`` for each ``i`` of ``todo`` on spawned worker processes,
    each result handed to ``finished(i, result)`` as it comes (in this process).

    The pool of the batch, shared with :func:`o3d_cpun.many.complete_many`: ``call`` is a
    module-level function (it is pickled by name); each worker takes ``opts.threads``
    torch threads, ignores Ctrl-C (this process decides) and ends when this process ends,
    even by SIGKILL. At most ``n`` tasks are in flight, so a dead worker (killed, crashed)
    costs only those: they are retried one at a time afterwards, where a second death is
    that task's own and ``finished(i, died(i))`` records it. An exception raised by
    ``finished`` (or a KeyboardInterrupt) stops every worker, cancels what is queued and
    propagates."""
    suspects = _pool_pass(tasks, deque(todo), opts, n, finished, call)
    if suspects:
        # one at a time (same threads, so the same results): a death now is this task's
        for k in _pool_pass(tasks, deque(suspects), opts, 1, finished, call):
            finished(k, died(k))


def _pool_pass(tasks: Sequence[Any], queue: deque, opts: JobOptions, n: int,
               finished: Callable[[int, Any], None],
               call: Callable[[Any, JobOptions], Any] = run_job) -> list[int]:
    """Run the queue on pools of ``n`` processes; returns the tasks lost with a dead worker."""
    lost: list[int] = []
    while queue:
        pool = ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_init_worker,
                                   initargs=(opts.threads, os.getpid()))
        running: dict[Future, int] = {}
        broken = False
        try:
            while queue or running:
                while queue and len(running) < n:
                    i = queue.popleft()
                    running[pool.submit(_pool_job, call, tasks[i], opts)] = i
                done, _ = wait(running, timeout=WEDGE_CHECK_S, return_when=FIRST_COMPLETED)
                if not done and _a_worker_died(pool):
                    # the executor normally fails the futures of a dead worker within
                    # milliseconds; its manager thread can also wedge (cpython gh-125451),
                    # so a death with nothing finishing counts as a broken pool here
                    time.sleep(WEDGE_CHECK_S)
                    done = {f for f in running if f.done()}
                    if not done:
                        lost.extend(running.values())
                        running.clear()
                        broken = True
                        break
                for f in done:
                    i = running.pop(f)
                    try:
                        finished(i, f.result())
                    except BrokenProcessPool:
                        lost.append(i)
                        broken = True
                if broken:
                    lost.extend(running.values())
                    running.clear()
                    break
        except BaseException:
            broken = True
            raise
        finally:
            if broken:
                # a broken pool's shutdown(wait=True) can deadlock on Python 3.11 (cpython
                # gh-125451, fixed in later 3.12/3.13 releases; seen here as a batch that
                # never ended after a worker was killed): stop the survivors first, then
                # reap them with a deadline
                procs = _workers(pool)
                manager = getattr(pool, "_executor_manager_thread", None)
                _terminate(pool)
                pool.shutdown(wait=False, cancel_futures=True)
                _reap(procs)
                if manager is not None:
                    manager.join(WEDGE_CHECK_S)
                    if manager.is_alive():
                        # it would block the interpreter's exit: see exit_status()
                        WEDGED_MANAGERS.append(manager)
            else:
                pool.shutdown(wait=True, cancel_futures=True)
    return lost


def exit_status(status: int) -> None:
    """Exit the process with ``status``; immediately (``os._exit``, after flushing the
    standard streams) when a torn-down pool's manager thread is still alive.

    Python joins those threads at exit, and after a killed worker one can be deadlocked
    (cpython gh-125451, fixed in later 3.12/3.13 releases), which would hang a finished
    batch forever. Every output is already written atomically and the summary is
    written."""
    if any(t.is_alive() for t in WEDGED_MANAGERS):
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(status)
    sys.exit(status)


def _workers(pool: ProcessPoolExecutor) -> list:
    """The pool's worker processes (a private attribute: empty if it is not there)."""
    return list((getattr(pool, "_processes", None) or {}).values())


def _a_worker_died(pool: ProcessPoolExecutor) -> bool:
    return any(p.exitcode is not None for p in _workers(pool))


def _reap(procs: list, timeout: float = 30.0) -> None:
    """Join terminated worker processes; SIGKILL any still alive at the deadline."""
    deadline = time.monotonic() + timeout
    for p in procs:
        p.join(max(0.0, deadline - time.monotonic()))
    for p in procs:
        if p.is_alive():
            p.kill()
            p.join(5.0)


def _terminate(pool: ProcessPoolExecutor) -> None:
    """Stop the workers now (SIGTERM: they exit through SystemExit, removing temp files)."""
    stop = getattr(pool, "terminate_workers", None)      # Python >= 3.14
    if stop is not None:
        stop()
        return
    for p in _workers(pool):
        if p.is_alive():
            p.terminate()


def _run_dask(jobs: Sequence[Job], todo: list[int], base: JobOptions, scheduler: Any,
              finished: Callable[[int, Outcome], None]) -> None:
    try:
        import distributed
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("--dask-scheduler needs Dask: pip install 'o3d-cpun[dask]'; the "
                          f"import failed with: {e}") from e
    own = not isinstance(scheduler, distributed.Client)
    client = distributed.Client(scheduler) if own else scheduler
    try:
        threads = _dask_threads(client)
        futures = {client.submit(_dask_job, jobs[i], base, threads, pure=False): i
                   for i in todo}
        try:
            for f in distributed.as_completed(futures):
                i = futures[f]
                try:
                    finished(i, f.result())
                except Exception as e:      # KilledWorker, a lost connection...
                    finished(i, Outcome(jobs[i].input, jobs[i].output, "failed",
                                        error=one_line(e, jobs[i].input)))
        except BaseException:
            client.cancel(list(futures))
            raise
    finally:
        if own:
            client.close()


def _dask_threads(client: Any) -> dict[str, int]:
    """Torch threads for each Dask worker: its machine's cores over the task slots there."""
    cores = client.run(available_cores)
    workers = client.scheduler_info().get("workers", {})
    slots: dict[str, int] = {}
    for info in workers.values():
        slots[info["host"]] = slots.get(info["host"], 0) + int(info.get("nthreads", 1))
    return {addr: max(1, cores.get(addr, 1) // max(1, slots.get(info["host"], 1)))
            for addr, info in workers.items()}


# --- progress ---------------------------------------------------------------------------

def _reporter(progress: str | Callable, total: int, skipped: int) -> Callable:
    if callable(progress):
        return progress
    if progress == "auto":
        progress = "bar" if sys.stderr.isatty() else "log"
    if progress == "bar":
        return _Bar(total, skipped)
    if progress == "log":
        return _Log(total, skipped)
    if progress == "none":
        return lambda o, k, n: None
    raise ValueError(f"progress must be 'auto', 'bar', 'log', 'none' or a callable, got "
                     f"{progress!r}")


def _describe(o: Outcome) -> str:
    if o.status == "failed":
        return f"{o.input}: failed: {o.error}"
    what = (f"{o.points_in} points, {o.note}" if o.note else
            f"{o.points_in} points + {o.points_added} completed")
    return (f"{o.input}: {o.status}: {what}, {o.seconds or 0:.2f} s"
            + (f" (warning: {o.warnings})" if o.warnings else ""))


class _Log:
    """Plain lines on stderr (for logs and pipes): one per file, with an ETA."""

    def __init__(self, total: int, skipped: int) -> None:
        self.t0 = time.perf_counter()
        self.skipped = skipped
        if skipped:
            print(f"o3d-cpun: {skipped} of {total} file(s) already complete, skipped (resume)",
                  file=sys.stderr, flush=True)

    def __call__(self, o: Outcome, k: int, n: int) -> None:
        rate = (k - self.skipped) / max(time.perf_counter() - self.t0, 1e-9)
        eta = (n - k) / rate if rate > 0 else 0.0
        print(f"o3d-cpun: [{k}/{n}] {_describe(o)} (eta {_hms(eta)})", file=sys.stderr,
              flush=True)


class _Bar:
    """A tqdm bar with ETA on a terminal; failures are printed above it."""

    def __init__(self, total: int, skipped: int) -> None:
        from tqdm import tqdm
        self.bar = tqdm(total=total, initial=skipped, unit="file", desc="o3d-cpun",
                        file=sys.stderr, dynamic_ncols=True)
        self.failed = 0

    def __call__(self, o: Outcome, k: int, n: int) -> None:
        if o.status == "failed":
            self.failed += 1
            self.bar.write(f"o3d-cpun: {_describe(o)}", file=sys.stderr)
            self.bar.set_postfix(failed=self.failed)
        self.bar.update(1)

    def close(self) -> None:
        self.bar.close()


def _hms(s: float) -> str:
    s = int(round(s))
    return f"{s // 3600}:{s // 60 % 60:02d}:{s % 60:02d}"
