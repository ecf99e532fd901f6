"""Named speed/accuracy trade-offs: sets of :class:`~o3d_cpun.config.CompletionConfig`
field overrides.

>>> from o3d_cpun.presets import apply_preset
>>> cfg = apply_preset("fast")                 # the fast preset's values
>>> cfg = apply_preset("fast", seed=3)         # explicitly given fields win

``"default"`` is the configuration's own defaults (no overrides): the separable solver
(``solver="varpro"``: the output layer solved at every step, Adam on the inner weights)
for 50 steps x 4 restarts. ``"fast"`` takes 30 steps with 2 restarts and thins the
residual spline to 1,000 points. ``"paper"`` is the paper's schedule: Adam on every
weight (``solver="adam"``) for 2,500 epochs x 4 restarts at learning rate 0.01 decayed
linearly to 1 %, with the residual spline on 4,000 points and harmonics up to degree 16
(the library's earlier default, which Table 1 and Fig. 4 are run with).
``python -m benchmarks.presets`` measures them against Open3D's Poisson reconstruction
(docs/RESULTS.md, "Presets").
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
    # fewer steps and restarts; the residual spline's solve grows as the cube of its points
    "fast": MappingProxyType({"epochs": 30, "restarts": 2, "spline_points": 1000}),
    # the paper's training (sec. 2.4: Adam, lr 0.01 decayed linearly to 1 %, 2500 epochs;
    # four restarts), the spline and harmonics budgets it was measured with
    "paper": MappingProxyType({"hole_surfaces": "radial", "solver": "adam", "epochs": 2500, "restarts": 4, "lr": 0.01,
                               "sh_max_degree": 16, "spline_points": 4000}),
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
