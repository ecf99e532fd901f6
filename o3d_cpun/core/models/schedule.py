"""What every trainer shares, without torch: the learning-rate schedule, the result type and
the number of threads a fit runs on.

The thread count goes through threadpoolctl (the BLAS and OpenMP pools, torch's
included where it is loaded) and :func:`fit_threads`, which a batch uses to give each
worker its share of the cores.
"""

from __future__ import annotations

import contextlib
import math
import os
from dataclasses import dataclass
from typing import Any, Iterator

import numpy as np

__all__ = ["TrainResult", "BestTracker", "linear_lr", "LR_FINAL_FRACTION", "training_threads",
           "fit_threads", "cap_threads", "thread_cap"]

#: The learning rate at the last epoch, as a fraction of the first (the paper's linear decay
#: to 1 %).
LR_FINAL_FRACTION = 0.01


def linear_lr(epoch: int, epochs: int, lr0: float, final_fraction: float) -> float:
    """Learning rate of ``epoch`` (0-based): lr0 at the first epoch, final_fraction*lr0 at
    the last."""
    if epochs <= 1:
        return lr0
    return lr0 * (1.0 - (1.0 - final_fraction) * epoch / (epochs - 1))


@dataclass
class TrainResult:
    """What a training run produced.

    Attributes
    ----------
    params : dict of (R, ...) arrays or tensors
        Per restart, the weights at its best held-out loss (fast engine) or the last
        epoch (reference).
    train_curve : (epochs_run, R) float64
        Training loss per epoch (eq. 6 for the CPUN, eq. 7 for the ReLU networks), in the
        scaled units the network sees.
    val_curve : (k, R) float64
        Held-out loss at the evaluated epochs (empty when there is no held-out set).
    val_epochs : (k,) int64
    best_val : (R,) float64
        Best held-out loss per restart (the final training loss without a held-out set);
        inf for a restart that diverged.
    diverged : (R,) bool
        The restart produced NaN or inf.
    seconds : float
    """

    params: dict[str, Any]
    train_curve: np.ndarray
    val_curve: np.ndarray
    val_epochs: np.ndarray
    best_val: np.ndarray
    diverged: np.ndarray
    seconds: float
    epochs_run: int = 0


class BestTracker:
    """The bookkeeping every trainer shares: the training loss per step and restart, which
    restarts diverged, each restart's best held-out loss and when it last improved."""

    def __init__(self, restarts: int, steps: int) -> None:
        self.curve = np.empty((steps, restarts))
        self.best_val = np.full(restarts, np.inf)
        self.last_improve = np.zeros(restarts, dtype=np.int64)
        self.diverged = np.zeros(restarts, dtype=bool)
        self.val_curve: list[np.ndarray] = []
        self.val_epochs: list[int] = []

    def record(self, step: int, loss: np.ndarray) -> None:
        """The training loss (R,) of ``step``; a non-finite one marks its restart diverged."""
        self.curve[step] = loss
        self.diverged |= ~np.isfinite(self.curve[step])

    def check(self, step: int, val: np.ndarray) -> np.ndarray:
        """The held-out loss (R,) of ``step`` (inf for a diverged restart); returns the mask
        of the restarts it improved, whose weights the caller keeps."""
        v = np.where(np.isfinite(val) & ~self.diverged, val, np.inf)
        self.val_curve.append(v)
        self.val_epochs.append(step)
        better = v < self.best_val
        self.best_val = np.where(better, v, self.best_val)
        self.last_improve[better] = step
        return better

    def should_stop(self, step: int, patience: int, early: bool = True) -> bool:
        """Every restart diverged, or (with ``early``) none improved for ``patience``."""
        alive = ~self.diverged & np.isfinite(self.best_val)
        return bool(not alive.any() or (early and np.all(step - self.last_improve[alive]
                                                         >= patience)))

    def result(self, params: dict, steps_run: int, seconds: float) -> TrainResult:
        """The :class:`TrainResult` of ``steps_run`` steps with the kept ``params``."""
        return TrainResult(params=params, train_curve=self.curve[:steps_run],
                           val_curve=np.array(self.val_curve),
                           val_epochs=np.array(self.val_epochs, dtype=np.int64),
                           best_val=self.best_val, diverged=self.diverged, seconds=seconds,
                           epochs_run=steps_run)


_CAP: list[int] = []


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def thread_cap() -> int:
    """The most threads a fit may use: the innermost :func:`fit_threads` setting, else the
    cores this process may use."""
    return _CAP[-1] if _CAP else _cores()


@contextlib.contextmanager
def fit_threads(threads: int) -> Iterator[None]:
    """Run the block with fits capped at ``threads`` threads and the BLAS and OpenMP pools
    (threadpoolctl) limited to as many; 0 leaves everything as it is. The caller's
    settings come back afterwards."""
    if not threads:
        yield
        return
    from threadpoolctl import threadpool_limits
    _CAP.append(int(threads))
    try:
        with threadpool_limits(limits=int(threads)):
            yield
    finally:
        _CAP.pop()


def cap_threads(threads: int) -> None:
    """Cap this whole process's fits and BLAS and OpenMP pools at ``threads`` (a batch
    worker's share of the cores), for good."""
    from threadpoolctl import threadpool_limits
    _CAP[:] = [int(threads)]
    threadpool_limits(limits=int(threads))


def training_threads(requested: int = 0, cores: int | None = None,
                     load: float | None = None) -> int:
    """Threads for a fit: ``requested`` where it is positive; otherwise one per core
    that other work leaves free, at least 1 and at most :func:`thread_cap`.

    The free cores are the cores this process may use (``os.sched_getaffinity``) less the
    1-minute load average beyond this process's own one runnable thread. The per-step
    work is small (4 x 1,720 x 120 values): a second thread that has to wait for a busy
    core stalls every step (on a 2-core AMD EPYC at load 3.6, 300 epochs took 8.6-10.5 s
    with 1 thread and 52-81 s with 2). The CPUN's restarts are split into that many
    groups, the other networks use torch's threads. The fitted numbers do not depend on
    the thread count (tests check it), so the choice changes the time only.
    """
    if requested > 0:
        return int(requested)
    if cores is None:
        cores = _cores()
    if load is None:
        try:
            load = os.getloadavg()[0]
        except (AttributeError, OSError):
            load = 0.0
    free = int(math.floor(cores - max(load - 1.0, 0.0) + 0.5))
    return max(1, min(free, thread_cap()))
