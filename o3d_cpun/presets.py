"""Named speed/accuracy trade-offs: sets of :class:`~o3d_cpun.config.CompletionConfig`
field overrides.

>>> from o3d_cpun.presets import apply_preset
>>> cfg = apply_preset("fast")                 # the fast preset's values
>>> cfg = apply_preset("fast", seed=3)         # explicitly given fields win

``"default"`` is the paper's settings (no overrides). ``"fast"`` trains 300 epochs with 2
restarts and lightens the stages after the fit: on the real-scan boxes (50,000 points,
2-core AMD EPYC) it took 2.8-6.1 s where the default took 19-33 s (medians 0.6x and 3.7x
the time of Open3D's Poisson reconstruction at depth 9), with the accuracy 5-7 % worse per
box on average and a weaker confidence ranking on some boxes. ``python -m benchmarks.presets`` measures it.
There is no slower "best" preset: nothing slower was measured to be better
(``network="auto"`` is behind the better fixed choice on both box sets).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Mapping

from .config import CompletionConfig
from .errors import ConfigError

__all__ = ["PRESETS", "apply_preset", "preset_names", "resolve_config"]

#: Each preset's CompletionConfig field overrides (read-only).
PRESETS: Mapping[str, Mapping[str, Any]] = MappingProxyType({
    "default": MappingProxyType({}),
    # the held-out loss falls until the last of 2500 epochs, but the completed points
    # barely follow it (the residual spline carries the rim across the hole): 300 epochs;
    # 2 restarts halve training and prediction; the confidence's second model searches
    # degrees up to 8 (its ranking was as good or better on the real scans where that
    # changed its choice) and the residual spline is thinned to 2000 points (its solve
    # grows as the cube)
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


def resolve_config(config: Any = None, preset: str | None = None,
                   **fields: Any) -> CompletionConfig:
    """The configuration an entry point runs with: ``config`` (a CompletionConfig, or
    None for the defaults) or ``preset``, then ``fields`` (CompletionConfig field names)
    on top. Raises ConfigError for a config that is not a CompletionConfig (a preset's
    name or a dict of fields, with what to pass instead), for both a config and a preset,
    for an unknown preset or field, and for a value outside its range."""
    if config is not None and not isinstance(config, CompletionConfig):
        if isinstance(config, str):
            hint = f"for a preset pass preset={config!r}"
        elif isinstance(config, Mapping):
            hint = "pass the fields as keywords (epochs=500) or CompletionConfig(**fields)"
        else:
            hint = "pass a CompletionConfig, preset= or the fields as keywords"
        raise ConfigError(f"config must be a CompletionConfig, got {type(config).__name__}: "
                          f"{hint}")
    if preset is not None:
        if config is not None:
            raise ConfigError("give a config or a preset, not both (a config sets every "
                              "field; pass the changes as keywords: preset='fast', "
                              "epochs=500)")
        return apply_preset(preset, **fields)
    cfg = config if config is not None else CompletionConfig()
    return cfg.replace(**fields) if fields else cfg
