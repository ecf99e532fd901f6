"""The filter's parameters: every :class:`o3d_cpun.CompletionConfig` field (one source of
truth for names, defaults, ranges and the main / expert split) plus the filter's own
options (the vertex selection, the colours, the Poisson surface).

Values may be given the way pymeshlab users give them: ``pymeshlab.PercentageValue`` for
percentages, ``pymeshlab.PureValue`` for other numbers, ``pymeshlab.Color`` for colours.
They are converted here, then validated once by the dataclasses.
"""

from __future__ import annotations

import dataclasses
import difflib
import numbers
import sys
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping

from o3d_cpun import CompletionConfig
from o3d_cpun.adapter.colors import COMPLETED_COLOR, OBSERVED_COLOR, check_color
from o3d_cpun.config import GROUPS, allowed, config_fields
from o3d_cpun.errors import ConfigError
from o3d_cpun.presets import PRESETS, apply_preset

from .errors import FilterParameterError

__all__ = ["FilterParameter", "FilterOptions", "filter_parameters", "resolve_parameters"]

Color = tuple[float, float, float]


def _opt(default: Any, doc: str, *, lo: float | None = None, hi: float | None = None,
         kind: str = "", group: str = "main", choices: tuple | None = None) -> Any:
    """A field with the same metadata keys as CompletionConfig's, so one lister serves both."""
    return field(default=default, metadata={"doc": doc, "lo": lo, "hi": hi, "lo_open": False,
                                            "choices": choices, "kind": kind, "group": group})


@dataclass(frozen=True)
class FilterOptions:
    """The filter's own parameters, which are not completion settings."""

    preset: str = _opt("default", "start from a preset ('fast' trades some accuracy for "
                       "time, 'paper' trains as the paper does); the settings given win",
                       choices=tuple(PRESETS))
    selected: bool = _opt(False, "complete only the holes that meet the current vertex "
                          "selection; the whole cloud still informs the fit")
    completed_color: Color = _opt(COMPLETED_COLOR, "colour of the completed vertices",
                                  kind="color")
    observed_color: Color = _opt(OBSERVED_COLOR, "colour of the original vertices when the "
                                 "layer has no vertex colours", kind="color")
    reconstruct_surface: bool = _opt(False, "also add a screened Poisson surface of the "
                                     "completed cloud as a further layer")
    poisson_depth: int = _opt(8, "octree depth of the screened Poisson surface (finer and "
                              "slower when higher)", lo=1, hi=16)
    poisson_threads: int = _opt(0, "threads of the screened Poisson surface; 0 = min(2, "
                                "available cores - 1), at least 1", lo=0, hi=1024,
                                group="expert")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.metadata["kind"] == "color":
                try:
                    object.__setattr__(self, f.name, check_color(f.name, v))
                except ConfigError as e:
                    raise FilterParameterError(str(e)) from None
                continue
            if f.metadata["choices"]:
                ok = isinstance(v, str) and v in f.metadata["choices"]
            elif isinstance(f.default, bool):
                ok = isinstance(v, bool)
            else:
                ok = (isinstance(v, numbers.Integral) and not isinstance(v, bool)
                      and f.metadata["lo"] <= v <= f.metadata["hi"])
            if not ok:
                raise FilterParameterError(f"{f.name} = {v!r} is invalid: expected "
                                           f"{_allowed(f)}")


@dataclass(frozen=True)
class FilterParameter:
    """One parameter as listed by ``print_filter_parameter_list``.

    Attributes
    ----------
    name : str, the keyword.
    type : str, as pymeshlab lists it: ``"PercentageValue"``, ``"Color"`` or the Python type.
    default : the default value (a percentage as its plain number, a colour as RGB in [0, 1]).
    description : str, one line: what it does and its allowed values.
    group : ``"main"`` (listed by default) or ``"expert"`` (listed with ``expert=True``).
    origin : ``"CompletionConfig"`` or ``"FilterOptions"``.
    """

    name: str
    type: str
    default: Any
    description: str
    group: str
    origin: str

    @property
    def shown_default(self) -> str:
        """The default as pymeshlab prints it (``35%`` for a percentage)."""
        if self.type == "PercentageValue":
            return f"{self.default:g}%"
        return repr(self.default)


def _allowed(f: dataclasses.Field) -> str:
    if f.metadata["kind"] == "color":
        return "three numbers in [0, 1] or a pymeshlab.Color"
    if f.metadata["kind"] == "percent":
        return allowed(f).replace("a number in", "a percentage in")
    return allowed(f)


def _shown_type(f: dataclasses.Field) -> str:
    kind = f.metadata["kind"]
    if kind == "percent":
        return "PercentageValue"
    if kind == "color":
        return "Color"
    return str(f.type)


def _fields(group: str | None = None) -> Iterator[tuple[dataclasses.Field, str]]:
    """Main fields first (the config's, then the filter's), then the expert ones."""
    for g in GROUPS if group is None else (group,):
        yield from ((f, "CompletionConfig") for f in config_fields(g))
        yield from ((f, "FilterOptions") for f in dataclasses.fields(FilterOptions)
                    if f.metadata["group"] == g)


def filter_parameters(group: str | None = None) -> list[FilterParameter]:
    """The filter's parameters, main then expert; only ``group``'s when given.

    Raises
    ------
    FilterParameterError : ``group`` is neither None, ``"main"`` nor ``"expert"``.
    """
    if group not in (None, *GROUPS):
        raise FilterParameterError(f"group must be None or one of {GROUPS}, not {group!r}")
    return [FilterParameter(f.name, _shown_type(f), f.default, _describe(f),
                            f.metadata["group"], origin) for f, origin in _fields(group)]


def _describe(f: dataclasses.Field) -> str:
    """One line: the field's doc and its allowed values (unless the doc names every choice)."""
    doc, choices = f.metadata["doc"], f.metadata["choices"]
    if choices and all(repr(c) in doc for c in choices):
        return doc
    return f"{doc}; {_allowed(f)}"


def _base_type(f: dataclasses.Field) -> str:
    return str(f.type).split("|")[0].strip()


def _numeric(f: dataclasses.Field) -> bool:
    return f.metadata["kind"] in ("", "off_or_factor") and _base_type(f) in ("int", "float")


def _coerce(f: dataclasses.Field, v: Any) -> Any:
    """pymeshlab value types to plain Python; anything else is passed on to validation."""
    ml = sys.modules.get("pymeshlab")   # a pymeshlab value implies pymeshlab is imported
    if ml is None:
        return v
    kind = f.metadata["kind"]
    if isinstance(v, ml.PercentageValue):
        if kind != "percent":
            raise FilterParameterError(
                f"{f.name} is not a percentage, so pymeshlab.PercentageValue({v.value():g}) is "
                f"not accepted: expected {_allowed(f)}")
        return float(v.value())
    if isinstance(v, ml.PureValue):
        if kind == "percent":
            # MeshLab's PureValue is an absolute length; these percentages are of counts
            # that differ per cloud and per cell, so no absolute value exists
            raise FilterParameterError(
                f"{f.name} is a percentage with no absolute counterpart: pass "
                f"pymeshlab.PercentageValue({v.value():g}) or the plain number {v.value():g} "
                "(both meaning that many percent), not a PureValue")
        if not _numeric(f):
            raise FilterParameterError(f"{f.name} is not a number, so pymeshlab.PureValue is "
                                       f"not accepted: expected {_allowed(f)}")
        x = v.value()
        if _base_type(f) == "int":
            if not float(x).is_integer():
                raise FilterParameterError(f"{f.name} = PureValue({x:g}) is invalid: expected "
                                           f"an integer, {_allowed(f)}")
            return int(x)
        return float(x)
    if isinstance(v, ml.Color):
        if kind != "color":
            raise FilterParameterError(f"{f.name} is not a colour, so pymeshlab.Color is not "
                                       f"accepted: expected {_allowed(f)}")
        return (v.red_f(), v.green_f(), v.blue_f())
    return v


def resolve_parameters(params: Mapping[str, Any], filter_name: str
                       ) -> tuple[CompletionConfig, FilterOptions]:
    """Validate the keyword parameters of a filter call (before anything is touched).

    Raises
    ------
    FilterParameterError : an unknown name (the message lists the valid ones and the
        closest match) or a value outside its allowed range.
    """
    by_name = {f.name: (f, origin) for f, origin in _fields()}
    unknown = sorted(set(params) - set(by_name))
    if unknown:
        close = [m for u in unknown for m in difflib.get_close_matches(u, by_name, n=1)]
        hint = f" (did you mean {', '.join(close)}?)" if close else ""
        raise FilterParameterError(f"{filter_name}: unknown parameter(s) {unknown}{hint}; "
                                   f"valid: {list(by_name)}")
    cfg_kw: dict[str, Any] = {}
    opt_kw: dict[str, Any] = {}
    try:
        for k, v in params.items():
            f, origin = by_name[k]
            (cfg_kw if origin == "CompletionConfig" else opt_kw)[k] = _coerce(f, v)
        opts = FilterOptions(**opt_kw)
        return apply_preset(opts.preset, **cfg_kw), opts
    except FilterParameterError as e:
        raise FilterParameterError(f"{filter_name}: {e}") from None
    except ConfigError as e:
        raise FilterParameterError(f"{filter_name}: {e}") from e
