"""Progress over the stages of a completion (pose, fit, generate, confidence).

``complete(..., progress=...)`` takes ``True`` (a tqdm bar on stderr), a callable
``(epoch, epochs, loss)`` called during training, or an object that also has a
``stage(name)`` method, which each stage calls as it starts (the CLI's bar is one).
"""

from __future__ import annotations

import sys
from typing import Any, Callable

__all__ = ["StageBar", "as_progress", "announce"]

#: The stages a completion announces, in order (``pose`` only with ``pose="auto"``; the
#: fit, generation and confidence once per re-centring round).
STAGES = ("pose", "detect", "fit", "generate", "confidence", "merge")


class StageBar:
    """A tqdm bar over the fit's epochs, its description naming the stage running."""

    def __init__(self, file=None, desc: str = "completing") -> None:
        from tqdm.auto import tqdm
        self._bar = tqdm(total=0, desc=desc, unit="epoch", file=file or sys.stderr,
                         leave=False, dynamic_ncols=True)
        self._stage = ""

    def stage(self, name: str) -> None:
        self._stage = name
        self._bar.set_description(name)
        self._bar.refresh()

    def __call__(self, epoch: int, epochs: int, loss: float) -> None:
        if self._bar.total != epochs or epoch < self._bar.n:
            self._bar.reset(total=epochs)       # a new fit: the candidate, a retry, a round
        self._bar.update(epoch - self._bar.n)
        self._bar.set_postfix(loss=f"{loss:.3g}", refresh=False)

    def close(self) -> None:
        self._bar.close()


def as_progress(progress: Any) -> tuple[Callable | None, Any]:
    """(training callback, owned bar to close or None) for ``complete``'s ``progress``."""
    if progress is True:
        bar = StageBar()
        return bar, bar
    if progress is None or progress is False:
        return None, None
    if not callable(progress):
        from ..errors import ConfigError
        raise ConfigError(f"progress must be True, False, None or a callable (epoch, epochs, "
                          f"loss), not {type(progress).__name__}")
    return progress, None


def announce(progress: Any, name: str) -> None:
    """Tell ``progress`` that stage ``name`` starts (when it listens for stages)."""
    stage = getattr(progress, "stage", None)
    if callable(stage):
        stage(name)
