"""The colours of augmented clouds, shared by the Open3D adapter, the writers, the previews
and the PyMeshLab filter: defined once here, passed as arguments everywhere else."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import ConfigError

if TYPE_CHECKING:
    from ..core.result import CompletionResult

__all__ = ["COMPLETED_COLOR", "OBSERVED_COLOR", "check_color", "result_colors"]

#: RGB in [0, 1] of the completed points: orange (the paper's Fig. 5).
COMPLETED_COLOR: tuple[float, float, float] = (1.0, 0.55, 0.0)
#: RGB in [0, 1] of the observed points of a cloud that has no colours: blue-grey.
OBSERVED_COLOR: tuple[float, float, float] = (0.55, 0.6, 0.68)


def check_color(name: str, value: Any) -> tuple[float, float, float]:
    """``value`` as an (r, g, b) tuple of floats in [0, 1]; ConfigError naming ``name``
    and the value otherwise."""
    try:
        vals = list(value)
        rgb = tuple(float(v) for v in vals)
        ok = len(rgb) == 3 and all(0.0 <= v <= 1.0 for v in rgb) and \
            not any(isinstance(v, (bool, np.bool_, str, bytes)) for v in vals)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ConfigError(f"{name} must be three numbers in [0, 1] (red, green, blue), got "
                          f"{value!r}")
    return rgb  # type: ignore[return-value]


def result_colors(result: CompletionResult, n_orig: int, orig_colors: np.ndarray | None,
                  *, completed_color: Any = COMPLETED_COLOR,
                  observed_color: Any = OBSERVED_COLOR) -> np.ndarray:
    """(n + m, 3) float64 RGB in [0, 1]: the input's colours (or ``observed_color`` where
    the input had none, since a cloud's colours are all-or-none), then ``completed_color``
    for the m completed points."""
    done = np.asarray(check_color("completed_color", completed_color), dtype=np.float64)
    seen = np.asarray(check_color("observed_color", observed_color), dtype=np.float64)
    m = result.n_completed
    base = (np.asarray(orig_colors, dtype=np.float64) if orig_colors is not None
            else np.tile(seen, (n_orig, 1)))
    return np.vstack([base.reshape(-1, 3), np.tile(done, (m, 1))])
