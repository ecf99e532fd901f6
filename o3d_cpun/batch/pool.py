"""The worker pool of ``o3d-cpun batch`` and :func:`o3d_cpun.batch.many.complete_many`.

:func:`run_local` runs tasks on spawned worker processes: each worker takes a fixed
number of threads (:func:`threads_per_worker`), ignores Ctrl-C and ends when the
process that started it ends, even by SIGKILL; a dead worker costs only the tasks in
flight with it. :func:`exit_status` ends a process whose torn-down pool left a wedged
manager thread behind.
"""

from __future__ import annotations

import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Callable, Iterable, Sequence

from .job import JobOptions
from .jobs import run_job

__all__ = ["run_local", "threads_per_worker", "available_cores", "exit_status",
           "WEDGED_MANAGERS"]

#: How often a waiting batch checks that no worker died unnoticed (seconds).
WEDGE_CHECK_S = 5.0
#: How often a worker checks that the batch that started it is still alive (seconds).
PARENT_CHECK_S = 1.0
#: Executor manager threads still alive after their pool was torn down (see exit_status).
WEDGED_MANAGERS: list = []
_PR_SET_PDEATHSIG = 1


def available_cores() -> int:
    """CPU cores this process may use (the affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def threads_per_worker(workers: int, cores: int | None = None) -> int:
    """Threads per worker so that ``workers`` processes do not oversubscribe."""
    cores = available_cores() if cores is None else cores
    return max(1, cores // max(1, workers))


def _init_worker(threads: int, parent: int) -> None:
    # Ctrl-C goes to the whole process group: the parent decides, workers carry on until
    # it stops them. SIGTERM ends the job through SystemExit so temporary files are removed.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _exit_on_term)
    _die_with(parent)
    if threads:
        from ..core.models.schedule import cap_threads
        cap_threads(threads)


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



def run_local(tasks: Sequence[Any], todo: Iterable[int], opts: JobOptions, n: int,
              finished: Callable[[int, Any], None], died: Callable[[int], Any], *,
              call: Callable[[Any, JobOptions], Any] = run_job) -> None:
    """``call(tasks[i], opts)`` for each ``i`` of ``todo`` on spawned worker processes,
    each result handed to ``finished(i, result)`` as it comes (in this process).

    The pool of the batch, shared with :func:`o3d_cpun.batch.many.complete_many`: ``call`` is a
    module-level function (it is pickled by name); each worker takes ``opts.threads``
    threads, ignores Ctrl-C (this process decides) and ends when this process ends,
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
