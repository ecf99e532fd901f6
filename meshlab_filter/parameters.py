"""The filter's parameters: every :class:`o3d_cpun.CompletionConfig` field (one source of
truth for names, defaults and ranges) plus the filter's own surface options.

Values may be given the way pymeshlab users give them: ``pymeshlab.PercentageValue`` for
percentage parameters, ``pymeshlab.PureValue`` for plain numbers, ``pymeshlab.Color`` for
colours. They are converted here, then validated once by the dataclasses.
"""

from __future__ import annotations

import dataclasses
import difflib
import sys
from dataclasses import dataclass, field
from typing import Any, Mapping

from o3d_cpun.config import CompletionConfig, allowed, config_fields
from o3d_cpun.errors import ConfigError

from .errors import FilterParameterError

__all__ = ["FilterParameter", "SurfaceOptions", "filter_parameters", "resolve_parameters"]


def _opt(default: Any, doc: str, *, lo: float | None = None, hi: float | None = None) -> Any:
    """A field with the same metadata keys as CompletionConfig's, so one lister serves both."""
    return field(default=default, metadata={"doc": doc, "lo": lo, "hi": hi, "lo_open": False,
                                            "choices": None, "kind": ""})


@dataclass(frozen=True)
class SurfaceOptions:
    """The filter's own parameters (not completion settings): the optional closed surface."""

    reconstruct_surface: bool = _opt(
        False, "after completion, run pymeshlab's screened Poisson on the new layer and add "
        "the closed surface as a further layer")
    poisson_depth: int = _opt(8, "octree depth of the screened Poisson reconstruction "
                              "(pymeshlab's 'depth'; higher = finer and slower)", lo=1, hi=16)
    poisson_threads: int = _opt(0, "threads of the screened Poisson reconstruction; 0 = "
                                "min(2, CPU cores - 1), at least 1", lo=0, hi=1024)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(f.default, bool):
                ok = isinstance(v, bool)
            else:
                import numbers
                ok = (isinstance(v, numbers.Integral) and not isinstance(v, bool)
                      and f.metadata["lo"] <= v <= f.metadata["hi"])
            if not ok:
                raise FilterParameterError(f"{f.name} = {v!r} is invalid: expected {allowed(f)}")


@dataclass(frozen=True)
class FilterParameter:
    """One parameter as listed by ``print_filter_parameter_list``.

    Attributes
    ----------
    name, type : str, the keyword and its Python type as written in the dataclass.
    default : the default value.
    description : str, one line: what it does and its allowed values.
    kind : "percent", "color", "layers", "off_or_factor" (0 = off, else a factor >= 1) or
        "" (from the field metadata).
    origin : "CompletionConfig" or "SurfaceOptions".
    """

    name: str
    type: str
    default: Any
    description: str
    kind: str
    origin: str


def _describe(f: dataclasses.Field) -> str:
    how = allowed(f)
    if f.metadata["kind"] == "percent":
        how += " (percent; or pymeshlab.PercentageValue)"
    elif f.metadata["kind"] == "color":
        how += " (RGB; or pymeshlab.Color)"
    elif _numeric(f):
        how += " (or pymeshlab.PureValue)"
    return f"{f.metadata['doc']}; {how}"


def _fields() -> list[tuple[dataclasses.Field, str]]:
    return ([(f, "CompletionConfig") for f in config_fields()]
            + [(f, "SurfaceOptions") for f in dataclasses.fields(SurfaceOptions)])


def filter_parameters() -> list[FilterParameter]:
    """Every parameter of the filter, CompletionConfig's first, in declaration order."""
    return [FilterParameter(f.name, str(f.type), f.default, _describe(f), f.metadata["kind"],
                            origin) for f, origin in _fields()]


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
                f"{f.name} is not a percentage, so pymeshlab.PercentageValue({v.value()}) is "
                f"not accepted: expected {allowed(f)}")
        return v.value()
    if isinstance(v, ml.PureValue):
        if kind == "percent":
            # ambiguous: a "pure" value of a percentage could mean 0.35 or 35 %
            raise FilterParameterError(
                f"{f.name} is a percentage: pass pymeshlab.PercentageValue({v.value()}) or "
                f"the plain number {v.value()} (meaning {v.value()} %), not a PureValue")
        if not _numeric(f):
            raise FilterParameterError(f"{f.name} is not a number, so pymeshlab.PureValue is "
                                       f"not accepted: expected {allowed(f)}")
        x = v.value()
        if _base_type(f) == "int":
            if not float(x).is_integer():
                raise FilterParameterError(f"{f.name} = PureValue({x}) is invalid: expected "
                                           f"an integer, {allowed(f)}")
            return int(x)
        return float(x)
    if isinstance(v, ml.Color):
        if kind != "color":
            raise FilterParameterError(f"{f.name} is not a colour, so pymeshlab.Color is not "
                                       f"accepted: expected {allowed(f)}")
        return (v.red_f(), v.green_f(), v.blue_f())
    return v


def resolve_parameters(params: Mapping[str, Any], filter_name: str
                       ) -> tuple[CompletionConfig, SurfaceOptions]:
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
        return CompletionConfig(**cfg_kw), SurfaceOptions(**opt_kw)
    except FilterParameterError as e:
        raise FilterParameterError(f"{filter_name}: {e}") from None
    except ConfigError as e:
        raise FilterParameterError(f"{filter_name}: {e}") from e
