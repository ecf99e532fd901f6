"""Many clouds from Python: :func:`complete_many`, the batch's worker pool on in-memory clouds.

>>> from o3d_cpun.batch.many import complete_many
>>> results = complete_many([points_a, pcd_b, points_c], epochs=500, jobs=2)
>>> results = complete_many(clouds, jobs=4, on_error="skip")     # a Failure where one fails

Each cloud is completed exactly as :func:`o3d_cpun.complete` completes it (the same
configuration and seed for every cloud), on ``jobs`` spawned worker processes of the
pool ``o3d-cpun batch`` uses (:func:`o3d_cpun.batch.runner.run_local`): each worker takes
``cores // jobs`` threads unless the configuration's ``threads`` pins it, a worker
that dies costs only the clouds in flight with it (retried one at a time), and the
workers end with the process that started them. ``jobs=0`` completes in this process.
"""

from __future__ import annotations

import dataclasses
import sys
import traceback
import warnings
from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np

from ..adapter.colors import COMPLETED_COLOR, OBSERVED_COLOR, check_color
from ..config import CompletionConfig
from ..core.result import CompletionResult
from ..errors import CompletionError, ConfigError, InputError, WorkerDiedError
from .job import JobOptions
from ..core.models.schedule import fit_threads
from .pool import run_local, threads_per_worker

__all__ = ["complete_many", "Failure", "ON_ERROR"]

#: What ``on_error`` may be: raise the first failure, or skip it (a :class:`Failure`).
ON_ERROR = ("raise", "skip")


@dataclass(frozen=True)
class Failure:
    """The entry of a cloud that could not be completed (``on_error="skip"``).

    ``index`` is its position in the input, ``error`` the name of the error's type
    (``"InputError"``, ``"TooFewPointsError"``, ...), ``message`` what went wrong."""

    index: int
    error: str
    message: str

    def __str__(self) -> str:
        return f"clouds[{self.index}]: {self.error}: {self.message}"


class _WorkerTraceback(Exception):
    """The traceback of an error raised in a worker process (the raised error's cause)."""

    def __init__(self, text: str) -> None:
        super().__init__(text)
        self.text = text

    def __str__(self) -> str:
        return f"\n\"\"\"\n{self.text}\"\"\""


@dataclass(frozen=True)
class _Legacy:
    """A legacy ``open3d.geometry.PointCloud`` as arrays (it cannot be pickled)."""

    points: np.ndarray
    normals: np.ndarray | None
    colors: np.ndarray | None

    @classmethod
    def of(cls, cloud: Any) -> "_Legacy":
        return cls(np.array(cloud.points, dtype=np.float64),
                   np.array(cloud.normals) if cloud.has_normals() else None,
                   np.array(cloud.colors) if cloud.has_colors() else None)

    def rebuild(self) -> Any:
        from ..optional import import_open3d
        o3d = import_open3d()
        v = o3d.utility.Vector3dVector
        pc = o3d.geometry.PointCloud(v(self.points))
        if self.normals is not None:
            pc.normals = v(self.normals)
        if self.colors is not None:
            pc.colors = v(self.colors)
        return pc


def _is_legacy(cloud: Any) -> bool:
    if not (type(cloud).__module__ or "").startswith("open3d"):
        return False
    from ..optional import import_open3d
    return isinstance(cloud, import_open3d().geometry.PointCloud)


def _complete(cloud: Any, options: JobOptions) -> CompletionResult:
    from ..adapter.clouds import complete
    return complete(cloud, options.config, completed_color=options.completed_color,
                    observed_color=options.observed_color)


def _complete_task(cloud: Any, options: JobOptions) -> tuple:
    """One cloud in a worker: ("ok", result, warnings) or ("error", exception or None,
    type name, message, traceback). A legacy cloud comes as :class:`_Legacy` and its
    result without ``cloud`` (the caller rebuilds it, as :func:`o3d_cpun.complete` would
    have); warnings are handed back to be issued in the caller."""
    legacy = isinstance(cloud, _Legacy)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = _complete(cloud.rebuild() if legacy else cloud, options)
        if legacy:
            res = dataclasses.replace(res, cloud=None)
        return "ok", res, [w.message for w in caught]
    except Exception as e:
        import pickle
        try:
            pickle.loads(pickle.dumps(e))
            portable: BaseException | None = e
        except Exception:
            portable = None                     # named by its type and message instead
        return "error", portable, type(e).__name__, _one_line(e), traceback.format_exc()


def _one_line(e: BaseException) -> str:
    return " ".join(str(e).split()) or type(e).__name__


def _named(e: BaseException, index: int) -> BaseException:
    """``e`` with its message naming the cloud (``clouds[3]: ...``): the library's own
    errors are retyped with the longer message, any other error is ``e`` itself."""
    if isinstance(e, CompletionError) and len(e.args) == 1 and isinstance(e.args[0], str):
        try:
            return type(e)(f"clouds[{index}]: {e.args[0]}")
        except Exception:
            pass
    return e


def _legacy_cloud(res: CompletionResult, source: Any, options: JobOptions) -> CompletionResult:
    """The result's legacy Open3D cloud, built as :func:`o3d_cpun.complete` builds it."""
    from ..adapter.clouds import _legacy_out
    col = np.array(source.colors) if source.has_colors() else None
    done = check_color("completed_color", options.completed_color)
    seen = check_color("observed_color", options.observed_color)
    return dataclasses.replace(res, cloud=_legacy_out(res, col, done, seen))


def complete_many(clouds: Iterable[Any], config: CompletionConfig | None = None, *,
                  jobs: int = 1, on_error: str = "raise", progress: bool = False,
                  completed_color: Any = COMPLETED_COLOR, observed_color: Any = OBSERVED_COLOR,
                  **fields: Any) -> list[CompletionResult | Failure]:
    """Complete many clouds with one configuration, on worker processes.

    Parameters
    ----------
    clouds : iterable of clouds, each an (n, 3) array, an ``open3d.geometry.PointCloud``
        or an ``open3d.t.geometry.PointCloud`` (what :func:`o3d_cpun.complete` takes).
        Never modified.
    config : CompletionConfig, optional; keyword ``fields`` (CompletionConfig fields) are
        applied on top (``complete_many(clouds, epochs=500)``). Every cloud uses its seed.
    jobs : int >= 0; worker processes (at most one per cloud). 0 completes the clouds in
        this process, one after the other.
    on_error : "raise" (default): the first cloud that fails stops the others (queued ones
        are cancelled, running ones stopped) and its error is raised, of its own type
        (:class:`~o3d_cpun.errors.InputError`, ...) with a message that starts
        ``clouds[i]:``. "skip": a cloud that fails is a :class:`Failure` in the returned
        list and the others complete.
    progress : bool; a tqdm bar over the clouds on stderr.
    completed_color, observed_color : (r, g, b) in [0, 1]; the colours of an Open3D
        result cloud, as for :func:`o3d_cpun.complete`.

    Returns
    -------
    list of CompletionResult (or Failure), one per cloud, in input order. A result is the
    one :func:`o3d_cpun.complete` gives for that cloud, bit for bit, when the thread
    count is the same (pin ``threads`` to compare across ``jobs``); warnings raised in a
    worker are issued here.

    Raises
    ------
    ConfigError : a bad ``jobs``, ``on_error``, ``progress``, setting or colour (before any
        work).
    InputError : ``clouds`` is one cloud rather than an iterable of clouds.
    CompletionError (a subclass) : with ``on_error="raise"``, the first cloud's failure;
        :class:`~o3d_cpun.batch.runner.WorkerDiedError` for a cloud whose worker process died
        twice.
    """
    if on_error not in ON_ERROR:
        raise ConfigError(f"on_error must be 'raise' or 'skip', got {on_error!r}")
    if isinstance(jobs, bool) or not isinstance(jobs, (int, np.integer)) or jobs < 0:
        raise ConfigError(f"jobs must be an int >= 0 (worker processes; 0 = this process), "
                          f"got {jobs!r}")
    if not isinstance(progress, (bool, np.bool_)):
        raise ConfigError(f"progress must be True or False, got {progress!r}")
    cfg = config if config is not None else CompletionConfig()
    if not isinstance(cfg, CompletionConfig):
        raise ConfigError(f"config must be a CompletionConfig or None, got "
                          f"{type(cfg).__name__}")
    if fields:
        cfg = cfg.replace(**fields)
    done = check_color("completed_color", completed_color)
    seen = check_color("observed_color", observed_color)
    if isinstance(clouds, (np.ndarray, str, bytes)) or _is_legacy(clouds) or \
            (type(clouds).__module__ or "").startswith("open3d"):
        raise InputError(f"clouds must be an iterable of clouds (a list), got one "
                         f"{type(clouds).__name__}; pass [cloud]")
    try:
        clouds = list(clouds)
    except TypeError:
        raise InputError(f"clouds must be an iterable of clouds (a list), got a "
                         f"{type(clouds).__name__}") from None
    n = len(clouds)
    workers = min(int(jobs), n)
    # threads from ``jobs``, not from the number of clouds: a cloud's result does not
    # depend on the list it came in
    threads = cfg.threads or (threads_per_worker(int(jobs)) if jobs else 0)
    options = JobOptions(cfg, None, threads, done, seen)
    out: list[Any] = [None] * n
    bar = _bar(n) if progress else None
    caught: list[Warning] = []

    def finished(i: int, got: tuple) -> None:
        if got[0] == "ok":
            res = got[1]
            caught.extend(got[2])
            out[i] = _legacy_cloud(res, clouds[i], options) if _is_legacy(clouds[i]) else res
        else:
            _, exc, name, message, tb = got
            if on_error == "raise":
                err = _named(exc, i) if exc is not None else \
                    CompletionError(f"clouds[{i}]: {name}: {message}")
                if tb:
                    err.__cause__ = _WorkerTraceback(tb)
                raise err
            out[i] = Failure(i, name, message)
            if bar is not None:
                bar.write(f"o3d-cpun: {out[i]}", file=sys.stderr)
        if bar is not None:
            bar.update(1)

    def died(k: int) -> tuple:
        e = WorkerDiedError(f"clouds[{k}]: the worker process died (killed or crashed) "
                            "while completing this cloud, twice")
        return "error", e, type(e).__name__, str(e), ""

    try:
        if workers == 0:
            with fit_threads(options.threads):
                for i, c in enumerate(clouds):
                    try:
                        res = _complete(c, options)
                    except Exception as e:
                        if on_error == "raise":
                            err = _named(e, i)
                            if err is e:
                                raise
                            raise err from e
                        out[i] = Failure(i, type(e).__name__, _one_line(e))
                        if bar is not None:
                            bar.write(f"o3d-cpun: {out[i]}", file=sys.stderr)
                    else:
                        out[i] = res
                    if bar is not None:
                        bar.update(1)
        else:
            tasks = [_Legacy.of(c) if _is_legacy(c) else c for c in clouds]
            run_local(tasks, range(n), options, workers, finished, died, call=_complete_task)
    finally:
        if bar is not None:
            bar.close()
        for w in caught:                  # a worker's warnings, as if raised here
            warnings.warn(w, stacklevel=2)
    return out


def _bar(total: int):
    from tqdm import tqdm
    return tqdm(total=total, unit="cloud", desc="o3d-cpun", file=sys.stderr,
                dynamic_ncols=True)
