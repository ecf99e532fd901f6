"""The batch runner: many files through one configuration, on local processes or Dask.

Each input becomes one :class:`Job`; :func:`run_job` does the work of one file (read,
complete, write the cloud, write the report) and never raises for a bad file: it returns an
:class:`Outcome` with the error. :func:`run_batch` runs the jobs on local worker processes
or on a Dask cluster and writes the summary CSV.

Nothing is half-written: the cloud, the preview and the report each go to a temporary file
in the same folder and are renamed into place, and the report is written last. A report
that parses and names its output is the mark of a finished file, so ``resume=True`` skips
exactly the inputs whose output and report are both complete.

Every file uses the configuration's seed, and the torch thread count per worker is fixed
by the number of workers per machine (not by scheduling), so the same inputs give the same
outputs on ``jobs=1``, ``jobs=2`` or Dask whenever the thread count per worker is the same
(pass ``threads`` in the configuration to pin it).
"""

from __future__ import annotations

import csv
import hashlib
import io as _io
import json
import math
import multiprocessing
import os
import re
import signal
import sys
import time
import warnings
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from .atomic import write_text
from .config import CompletionConfig
from .errors import CompletionError
from .io import INPUT_SUFFIXES, OUTPUT_SUFFIXES

__all__ = ["Job", "JobOptions", "Outcome", "BatchResult", "NoInputsError", "plan_jobs",
           "run_job", "run_batch", "is_complete", "write_summary", "write_json",
           "threads_per_worker", "SUMMARY_FIELDS"]

SUMMARY_FIELDS = ("input", "output", "status", "points_in", "points_added", "seconds",
                  "error", "warnings")
#: A running batch rewrites its summary this often (unfinished files "pending").
SUMMARY_EVERY_S = 30.0
#: How often a waiting batch checks that no worker died unnoticed (seconds).
WEDGE_CHECK_S = 5.0
#: Executor manager threads still alive after their pool was torn down (see exit_status).
WEDGED_MANAGERS: list = []
_MAGIC = re.compile(r"[*?\[]")


class NoInputsError(CompletionError, ValueError):
    """The batch inputs name nothing to process (a missing path, a glob without matches)."""


@dataclass(frozen=True)
class Job:
    """One input file and where its results go.

    ``input`` is the path as the user gave it (for messages and the summary), ``path`` the
    absolute one that is read (a Dask worker's working folder is not the client's), ``rel``
    the posix path in the mirrored tree; ``output``, ``report`` and ``preview`` are absolute.
    """

    input: str
    rel: str
    output: str
    report: str
    preview: str | None = None
    path: str = ""

    @property
    def source(self) -> str:
        return self.path or self.input


@dataclass(frozen=True)
class JobOptions:
    """What every job of a batch shares (picklable: it travels to the workers)."""

    config: CompletionConfig
    sample: int | None = None
    threads: int = 0            # torch threads for the whole job; 0 = leave torch's setting


@dataclass
class Outcome:
    """The result of one job: ``status`` is "done", "skipped", "failed" or "interrupted"
    (and "pending" in the summary a running batch rewrites every SUMMARY_EVERY_S)."""

    input: str
    output: str
    status: str
    points_in: int | None = None
    points_added: int | None = None
    seconds: float | None = None
    error: str = ""
    warnings: str = ""

    def row(self) -> dict[str, Any]:
        d = asdict(self)
        if self.status not in ("done", "skipped"):
            d["output"] = ""                        # nothing was written for it
        if d["seconds"] is not None:
            d["seconds"] = f"{d['seconds']:.3f}"
        return {k: ("" if d[k] is None else d[k]) for k in SUMMARY_FIELDS}


@dataclass
class BatchResult:
    """Every job's outcome in input order, and where the summary went."""

    outcomes: list[Outcome]
    summary: Path | None
    interrupted: bool = False
    seconds: float = 0.0
    counts: dict[str, int] = field(default_factory=dict)

    def count(self, status: str) -> int:
        return sum(o.status == status for o in self.outcomes)

    @property
    def n_failed(self) -> int:
        return self.count("failed")


# --- planning ---------------------------------------------------------------------------

def plan_jobs(inputs: Sequence[str | os.PathLike], out_dir: str | os.PathLike,
              fmt: str = "ply", previews: bool = False) -> list[Job]:
    """One job per input file; the output tree mirrors the input tree.

    ``inputs`` are files, folders (searched recursively for the types in
    :data:`~o3d_cpun.io.INPUT_SUFFIXES`, hidden files and folders skipped) or globs
    (``**`` allowed). Paths are made relative to the deepest folder that holds every
    input's root (a folder itself, a file's folder, a glob's fixed part), so
    ``batch scans/ --out done/`` writes ``done/a/b.ply`` for ``scans/a/b.pcd``. Each
    output ``X.ply`` has its report ``X.report.json`` (and preview ``X.png``) beside it.
    Two inputs that would share an output (``a.xyz``, ``a.pcd``) keep their suffix in the
    name (``a.xyz.ply``, ``a.pcd.ply``). Files under ``out_dir`` are never inputs.

    Raises NoInputsError for a path that does not exist, a glob that matches nothing, or
    no input file at all.
    """
    suffix = "." + fmt.lower().lstrip(".")
    if suffix not in OUTPUT_SUFFIXES:
        raise NoInputsError(f"unsupported output format {fmt!r}; use one of "
                            f"{', '.join(s[1:] for s in OUTPUT_SUFFIXES)}")
    out = Path(out_dir).resolve()
    found: dict[Path, str] = {}          # resolved file -> the path as the user spelt it
    roots: list[Path] = []
    for arg in map(str, inputs):
        p = Path(arg)
        if _MAGIC.search(arg):
            import glob
            hits = [Path(h) for h in sorted(glob.glob(arg, recursive=True))]
            hits = [h for h in hits if h.is_file() and h.suffix.lower() in INPUT_SUFFIXES]
            if not hits:
                raise NoInputsError(f"{arg}: the pattern matches no {'/'.join(INPUT_SUFFIXES)}"
                                    " file")
            roots.append(_glob_root(arg))
        elif p.is_dir():
            hits = sorted(h for h in _walk(p) if not _under(h.resolve(), out))
            roots.append(p.resolve())
        elif p.exists() or p.is_symlink():
            hits = [p]
            roots.append(p.resolve().parent)
        else:
            raise NoInputsError(f"{arg}: no such file or folder")
        for h in hits:
            r = h.resolve()
            if not _under(r, out):
                found.setdefault(r, str(h))
    if not found:
        raise NoInputsError("no input files: the folders hold no "
                            f"{' '.join(INPUT_SUFFIXES)} file")
    base = Path(os.path.commonpath([str(r) for r in roots]))
    rels = {f: f.relative_to(base) if _under(f, base) else Path(f.name) for f in found}
    stems: dict[Path, int] = {}
    for f, rel in rels.items():
        stems[rel.with_suffix("")] = stems.get(rel.with_suffix(""), 0) + 1
    jobs = []
    for f in sorted(found, key=lambda f: rels[f].as_posix()):
        rel = rels[f]
        stem = rel.with_suffix("")
        name = rel if stems[stem] > 1 else stem          # keep the suffix when names clash
        o = out / (str(name) + suffix)
        jobs.append(Job(input=found[f], rel=rel.as_posix(), output=str(o),
                        report=str(o.with_name(o.stem + ".report.json")),
                        preview=str(o.with_suffix(".png")) if previews else None,
                        path=str(f)))
    return jobs


def _walk(folder: Path) -> Iterable[Path]:
    for dirpath, dirnames, filenames in os.walk(folder):
        dirnames[:] = sorted(d for d in dirnames if not d.startswith("."))
        for f in filenames:
            if not f.startswith(".") and Path(f).suffix.lower() in INPUT_SUFFIXES:
                yield Path(dirpath) / f


def _glob_root(pattern: str) -> Path:
    parts = Path(pattern).parts
    fixed = []
    for part in parts[:-1]:
        if _MAGIC.search(part):
            break
        fixed.append(part)
    return Path(*fixed).resolve() if fixed else Path.cwd()


def _under(p: Path, folder: Path) -> bool:
    try:
        p.relative_to(folder)
        return True
    except ValueError:
        return False


# --- one job ----------------------------------------------------------------------------

def run_job(job: Job, options: JobOptions) -> Outcome:
    """Read, complete and write one file; a bad file gives a "failed" Outcome, never raises.

    The order is: stale temporary files and the old report removed, the cloud written, the
    preview, the report last; so an interrupted job leaves no report, and therefore no
    output that counts as complete.
    """
    if not options.threads:
        return _run_job(job, options)
    import torch
    before = torch.get_num_threads()
    torch.set_num_threads(options.threads)
    try:
        return _run_job(job, options)
    finally:
        torch.set_num_threads(before)        # the caller's setting, with workers=0


def _run_job(job: Job, options: JobOptions) -> Outcome:
    t0 = time.perf_counter()
    cfg = options.config
    out = Outcome(input=job.input, output=job.output, status="failed")
    try:
        for p in (job.output, job.report, job.preview):
            if p:
                _remove_stale_temps(Path(p))
        _unlink(job.report)
        from .io import read_cloud
        from .open3d_adapter import complete, write_completed
        t = time.perf_counter()
        cloud = read_cloud(job.source, sample=options.sample, seed=cfg.seed)
        read_s = time.perf_counter() - t
        out.points_in = int(cloud.point.positions.shape[0])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            result = complete(cloud, cfg)
        notes = [str(w.message) for w in caught]
        out.warnings = " | ".join(notes)
        t = time.perf_counter()
        write_completed(job.output, result)
        if job.preview:
            from .preview import save_preview
            save_preview(result, job.preview, title=job.rel)
        write_s = time.perf_counter() - t
        report = dict(result.report)
        report["seconds"] = {**report.get("seconds", {}), "read": read_s, "write": write_s,
                             "job": time.perf_counter() - t0}
        report.update(completion_record(job, options, notes))
        write_json(Path(job.report), report)
        out.status = "done"
        out.points_in = report["points_in"]
        out.points_added = report["points_added"]
    except Exception as e:  # a bad file (or a bug) fails this job, not the batch
        out.error = one_line(e, job.input, job.source)
        for p in (job.output, job.preview):
            _unlink(p)              # no stale result from an earlier run beside a failure
    out.seconds = time.perf_counter() - t0
    return out


def completion_record(job: Job, options: JobOptions, notes: Sequence[str]) -> dict[str, Any]:
    """The report keys that tie a report to its input and output (checked on resume)."""
    import torch
    o = Path(job.output)
    return {
        "input": job.rel,
        "input_bytes": os.path.getsize(job.source),
        "sample": options.sample,
        "output": o.name,
        "output_bytes": o.stat().st_size,
        "output_sha256": sha256(o),
        "warnings": list(notes),
        "threads": torch.get_num_threads(),
    }


def is_complete(job: Job, options: JobOptions) -> bool:
    """True when the job's output and report (and preview, if wanted) exist, the report
    parses, names the output, matches its size and input, and was made with the same
    configuration (threads aside)."""
    o, r = Path(job.output), Path(job.report)
    if job.preview and not os.path.exists(job.preview):
        return False
    try:
        rep = json.loads(r.read_text())
        return (isinstance(rep, dict) and rep.get("output") == o.name
                and rep.get("output_bytes") == o.stat().st_size
                and rep.get("input_bytes") == os.path.getsize(job.source)
                and rep.get("sample") == options.sample
                and _same_config(rep.get("config"), options.config))
    except (OSError, ValueError):
        return False


def _same_config(saved: Any, cfg: CompletionConfig) -> bool:
    """Whether a report's ``config`` is ``cfg`` (threads aside). A field the report lacks
    was added after it was written and counts at its default, the behaviour of the code
    that wrote it; a field the report has and ``cfg`` lacks makes them differ."""
    if not isinstance(saved, dict):
        return False
    now = json.loads(json.dumps(_finite(cfg.to_dict())))
    defaults = json.loads(json.dumps(_finite(CompletionConfig().to_dict())))
    saved = {**{k: v for k, v in defaults.items() if k not in saved}, **saved}
    saved.pop("threads", None)
    now.pop("threads", None)
    return saved == now


def one_line(e: BaseException, path: str, source: str | None = None) -> str:
    """``Type: message`` on one line, naming the file (as ``path``, where the message has
    the absolute ``source``) when the message does not."""
    msg = " ".join(str(e).split()) or type(e).__name__
    if source and source != path:
        msg = msg.replace(source, path)
    if path not in msg:
        msg = f"{path}: {msg}"
    return f"{type(e).__name__}: {msg}"


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _unlink(p: str | None) -> None:
    if p:
        try:
            os.unlink(p)
        except FileNotFoundError:
            pass


def _remove_stale_temps(path: Path) -> None:
    """Temporary files of an earlier, killed writer of ``path`` (``.{stem}.XXXXXXXX{suffix}``,
    the names ``tempfile.mkstemp`` gives in the atomic writers)."""
    pat = re.compile(rf"^\.{re.escape(path.stem)}\.[a-z0-9_]{{8}}{re.escape(path.suffix)}$")
    try:
        names = os.listdir(path.parent)
    except FileNotFoundError:
        return
    for n in names:
        if pat.match(n):
            _unlink(str(path.parent / n))


def _finite(x: Any) -> Any:
    """JSON-safe: non-finite floats become None (strict JSON has no NaN)."""
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    return x


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write JSON through a temporary file in the same folder, then rename it into place."""
    write_text(path, json.dumps(_finite(data), indent=1, allow_nan=False) + "\n")


def write_summary(path: str | os.PathLike, outcomes: Iterable[Outcome]) -> Path:
    """The summary CSV (columns :data:`SUMMARY_FIELDS`), written atomically.

    ``output`` is relative to the summary's folder when it lies below it."""
    path = Path(path)
    here = path.parent.resolve()
    buf = _io.StringIO()
    w = csv.DictWriter(buf, fieldnames=list(SUMMARY_FIELDS), lineterminator="\n")
    w.writeheader()
    for o in outcomes:
        row = o.row()
        out = Path(o.output)
        if row["output"] and out.is_absolute() and _under(out, here):
            row["output"] = out.relative_to(here).as_posix()
        w.writerow(row)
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


def _init_worker(threads: int) -> None:
    # Ctrl-C goes to the whole process group: the parent decides, workers carry on until
    # it stops them. SIGTERM exits through SystemExit so temporary files are removed.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_term)
    if threads:
        import torch
        torch.set_num_threads(threads)


def _exit_on_term(signum: int, frame: Any) -> None:
    raise SystemExit(128 + signum)


def _dask_job(job: Job, options: JobOptions, threads: dict[str, int]) -> Outcome:
    from distributed import get_worker
    t = options.config.threads or threads.get(get_worker().address, options.threads)
    return run_job(job, JobOptions(options.config, options.sample, t))


# --- the batch --------------------------------------------------------------------------

def run_batch(jobs: Sequence[Job], config: CompletionConfig | None = None, *,
              workers: int = 1, scheduler: Any = None, resume: bool = False,
              sample: int | None = None, summary: str | os.PathLike | None = None,
              progress: str | Callable[[Outcome, int, int], None] = "auto") -> BatchResult:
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

    Returns
    -------
    BatchResult, also when interrupted by Ctrl-C (``interrupted=True``; the unfinished
    jobs are "interrupted"). A worker process that dies (killed, crashed) fails only the
    file it was working on: the files in flight with it are retried one at a time.
    """
    t0 = time.perf_counter()
    cfg = config if config is not None else CompletionConfig()
    base = JobOptions(cfg, sample)
    outcomes: dict[int, Outcome] = {}
    todo: list[int] = []
    for i, j in enumerate(jobs):
        if resume and is_complete(j, base):
            outcomes[i] = _skipped(j)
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
            write_summary(summary, table("pending"))     # a long batch shows its state
            last_write[0] = time.monotonic()

    interrupted = False
    try:
        if not todo:
            pass
        elif scheduler is not None:
            _run_dask(jobs, todo, base, scheduler, finished)
        elif workers <= 0:
            opts = JobOptions(cfg, sample, cfg.threads)
            for i in todo:
                finished(i, run_job(jobs[i], opts))
        else:
            # threads from the worker count, not from what is left to do: a resumed batch
            # computes exactly as the first run did
            opts = JobOptions(cfg, sample, cfg.threads or threads_per_worker(workers))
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
    path = write_summary(summary, final) if summary is not None else None
    res = BatchResult(final, path, interrupted, time.perf_counter() - t0)
    res.counts = {s: res.count(s) for s in ("done", "skipped", "failed", "interrupted")}
    return res


def _skipped(job: Job) -> Outcome:
    return _from_report(job, "skipped")


def _from_report(job: Job, status: str) -> Outcome:
    """The outcome of a job whose complete output and report are on disk."""
    rep = json.loads(Path(job.report).read_text())
    secs = rep.get("seconds", {})
    return Outcome(job.input, job.output, status, rep.get("points_in"),
                   rep.get("points_added"), secs.get("job", secs.get("total")),
                   warnings=" | ".join(rep.get("warnings", [])))


def _run_local(jobs: Sequence[Job], todo: list[int], opts: JobOptions, n: int,
               finished: Callable[[int, Outcome], None]) -> None:
    """At most ``n`` jobs in flight, so a broken pool costs only those; they are retried
    alone afterwards, where a second death is that file's own."""
    suspects = _pool_pass(jobs, deque(todo), opts, n, finished)
    if suspects:
        # one at a time (same threads, so the same results): a death now is this file's
        for k in _pool_pass(jobs, deque(suspects), opts, 1, finished):
            finished(k, Outcome(jobs[k].input, jobs[k].output, "failed",
                                error=f"WorkerDied: {jobs[k].input}: the worker process died "
                                      "(killed or crashed) while completing this file, twice"))


def _pool_pass(jobs: Sequence[Job], queue: deque, opts: JobOptions, n: int,
               finished: Callable[[int, Outcome], None]) -> list[int]:
    """Run the queue on pools of ``n`` processes; returns the jobs lost with a dead worker."""
    lost: list[int] = []
    while queue:
        pool = ProcessPoolExecutor(max_workers=n, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_init_worker, initargs=(opts.threads,))
        running: dict[Future, int] = {}
        broken = False
        try:
            while queue or running:
                while queue and len(running) < n:
                    i = queue.popleft()
                    running[pool.submit(run_job, jobs[i], opts)] = i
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
    return (f"{o.input}: {o.status}: {o.points_in} points + {o.points_added} completed, "
            f"{o.seconds or 0:.2f} s" + (f" (warning: {o.warnings})" if o.warnings else ""))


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
