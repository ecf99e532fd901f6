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

__all__ = ["TrainResult", "linear_lr", "LR_FINAL_FRACTION", "training_threads",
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
