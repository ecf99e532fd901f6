"""Named speed/accuracy trade-offs: sets of :class:`~o3d_cpun.config.CompletionConfig`
field overrides.

>>> from o3d_cpun.presets import apply_preset
>>> cfg = apply_preset("fast")                 # the fast preset's values
>>> cfg = apply_preset("fast", seed=3)         # explicitly given fields win

``"default"`` is the paper's settings (no overrides). ``"fast"`` trains a short schedule
on fewer points; ``python -m benchmarks.presets`` measures what it costs and gains on the
real-scan boxes against Open3D's Poisson reconstruction (docs/RESULTS.md, "Presets").
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Mapping

from .config import CompletionConfig
from .errors import ConfigError

__all__ = ["PRESETS", "apply_preset", "preset_names"]

#: Each preset's CompletionConfig field overrides (read-only).
PRESETS: Mapping[str, Mapping[str, Any]] = MappingProxyType({
    "default": MappingProxyType({}),
    # a short schedule: the held-out loss keeps falling to the last of 2500 epochs, but
    # the completed points follow the residual spline around the hole more than the
    # network's last digits; 2 restarts halve training and prediction; the confidence's
    # second model at degree 8 and the spline on 2000 points halve the stages after
    "fast": MappingProxyType({"epochs": 300, "restarts": 2, "sh_max_degree": 8,
                              "spline_points": 2000}),
})


def preset_names() -> list[str]:
    """The presets' names, in :data:`PRESETS` order."""
    return list(PRESETS)


def apply_preset(name: str, **fields: Any) -> CompletionConfig:
    """The configuration of preset ``name`` with ``fields`` (CompletionConfig field names)
    on top: a field given explicitly wins over the preset's value. Raises ConfigError for
    an unknown preset (naming the presets) and, like :class:`CompletionConfig`, for an
    unknown field or a value outside its range."""
    if not isinstance(name, str) or name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}; presets: {', '.join(PRESETS)}")
    return CompletionConfig().replace(**{**PRESETS[name], **fields})
