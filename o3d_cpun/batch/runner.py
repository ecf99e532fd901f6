"""The batch runner: many files through one configuration, on local processes or Dask.

:func:`plan_jobs` maps every input to its own outputs (the input tree mirrored under the
output folder); :func:`run_batch` checks the whole plan before the first fit (no output
replaces an input, no two outputs share a path, every output folder is writable), runs
each file through the job runner shared with ``o3d-cpun complete``
(:func:`o3d_cpun.batch.jobs.run_job`) on local worker processes or on a Dask cluster, and
writes the summary CSV. A file that fails is a failed row, never the end of the batch.

Planning lives in :mod:`o3d_cpun.batch.plan`, the summary CSV in :mod:`o3d_cpun.batch.summary` and
the local worker pool in :mod:`o3d_cpun.batch.pool`; their public names are importable from here.

Every file uses the configuration's seed, and the thread count per worker is fixed
by the number of workers per machine (not by scheduling), so the same inputs give the same
outputs on ``jobs=1``, ``jobs=2`` or Dask whenever the thread count per worker is the same
(pass ``threads`` in the configuration to pin it).
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from ..atomic import write_json
from ..config import CompletionConfig
from ..errors import WorkerDiedError
from .job import Color, Job, JobOptions, Outcome
from .jobs import (OutputPathError, cli_spelling, hole_surfaces, is_complete, median_error,
                   one_line, run_job, sha256)
from .plan import INDEX_NAME, MESH_SUFFIX, NoInputsError, check_plan, plan_jobs
from .pool import available_cores, exit_status, run_local, threads_per_worker
from .summary import SUMMARY_FIELDS, write_summary

__all__ = ["Job", "JobOptions", "Outcome", "BatchResult", "NoInputsError", "OutputPathError",
           "WorkerDiedError", "plan_jobs", "check_plan", "run_job", "run_batch", "run_local",
           "is_complete", "write_summary", "write_json", "threads_per_worker",
           "available_cores", "exit_status", "sha256", "SUMMARY_FIELDS", "MESH_SUFFIX",
           "INDEX_NAME"]

#: A running batch rewrites its summary this often (unfinished files "pending").
SUMMARY_EVERY_S = 30.0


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


def _dask_job(job: Job, options: JobOptions, threads: dict[str, int]) -> Outcome:
    from distributed import get_worker
    t = options.config.threads or threads.get(get_worker().address, options.threads)
    return run_job(job, dataclasses.replace(options, threads=t))


# --- the batch --------------------------------------------------------------------------

def run_batch(jobs: Sequence[Job], config: CompletionConfig | None = None, *,
              workers: int = 1, scheduler: Any = None, resume: bool = False,
              sample: int | None = None, summary: str | os.PathLike | None = None,
              progress: str | Callable[[Outcome, int, int], None] = "auto",
              completed_color: Color | None = None, observed_color: Color | None = None,
              also_inputs: Iterable[str | os.PathLike] = (),
              review_script: str | os.PathLike | None = None) -> BatchResult:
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
    review_script : where the jobs' review pages share plotly's script (written once,
        before the jobs; None: each page inlines it)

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
    script = None
    if review_script is not None and any(j.html for j in jobs):
        from ..review.page import write_plotly_js
        script = os.path.abspath(write_plotly_js(review_script))
    base = JobOptions(cfg, sample, 0, completed_color, observed_color, plotly_js=script)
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
        return dataclasses.replace(base, threads=threads)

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
                   warnings=" | ".join(rep.get("warnings", [])), note=rep.get("note", ""),
                   surfaces=hole_surfaces(rep), estimated_error=median_error(rep))


def _run_local(jobs: Sequence[Job], todo: list[int], opts: JobOptions, n: int,
               finished: Callable[[int, Outcome], None]) -> None:
    def died(k: int) -> Outcome:
        e = WorkerDiedError(f"{jobs[k].input}: the worker process died (killed or crashed) "
                            "while completing this file, twice")
        return Outcome(jobs[k].input, jobs[k].output, "failed", error=one_line(e, jobs[k].input))
    run_local(jobs, todo, opts, n, finished, died)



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


def printable(text: str) -> str:
    """``text`` on one line: control characters (a newline or a CR in a file name) written
    as Python escapes them, so that no name can print a line of its own."""
    return "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


def _describe(o: Outcome) -> str:
    name = printable(o.input)
    if o.status == "failed":
        return f"{name}: failed: {printable(o.error)}"
    what = (f"{o.points_in} points, {o.note}" if o.note else
            f"{o.points_in} points + {o.points_added} completed")
    return (f"{name}: {o.status}: {what}, {o.seconds or 0:.2f} s"
            + (f" (warning: {printable(cli_spelling(o.warnings))})" if o.warnings else ""))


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
