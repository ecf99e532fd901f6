"""Colouring of augmented clouds, shared by the Open3D adapter and the PyMeshLab filter."""

from __future__ import annotations

import numpy as np

from .config import CompletionConfig
from .core.pipeline import CompletionResult

__all__ = ["result_colors"]


def result_colors(result: CompletionResult, n_orig: int, orig_colors: np.ndarray | None,
                  cfg: CompletionConfig) -> np.ndarray:
    """(n + m, 3) float64 RGB in [0, 1]: the input's colours (or ``cfg.observed_color``
    where the input had none, since a cloud's colours are all-or-none), then
    ``cfg.completed_color`` for the m completed points."""
    m = result.n_completed
    base = (np.asarray(orig_colors, dtype=np.float64) if orig_colors is not None
            else np.tile(np.asarray(cfg.observed_color, dtype=np.float64), (n_orig, 1)))
    return np.vstack([base, np.tile(np.asarray(cfg.completed_color, dtype=np.float64), (m, 1))])
