"""Discovery in pymeshlab's manner: ``filter_list``, ``print_filter_parameter_list`` and
``apply_filter(ms, name, **params)`` mirroring ``MeshSet.apply_filter``.

pymeshlab offers no supported way to register a Python filter under
``MeshSet.apply_filter``, so the mirror lives here instead of patching pymeshlab. A name
that is not ours but is one of pymeshlab's own filters is handed to pymeshlab, so a script
can list its steps by name through one function.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable

from .errors import UnknownFilterError
from .filter import FILTER_NAME, generate_cpun_shape_completion, import_pymeshlab
from .parameters import FilterParameter, filter_parameters

if TYPE_CHECKING:  # pragma: no cover
    import pymeshlab

__all__ = ["filter_list", "filter_parameter_list", "format_filter_parameter_list",
           "print_filter_parameter_list", "apply_filter"]

_FILTERS: dict[str, Callable[..., dict]] = {FILTER_NAME: generate_cpun_shape_completion}


def filter_list() -> list[str]:
    """The names of this package's filters (pymeshlab's own: ``pymeshlab.filter_list()``)."""
    return list(_FILTERS)


def _unknown(name: str) -> UnknownFilterError:
    return UnknownFilterError(f"unknown filter {name!r}; valid: {filter_list()} (and "
                              "pymeshlab's own, listed by pymeshlab.filter_list())")


def _is_pymeshlab_filter(name: str) -> bool:
    return name in import_pymeshlab().filter_list()


def filter_parameter_list(name: str, expert: bool = False) -> list[FilterParameter]:
    """The parameters of one of this package's filters: the main ones, and with
    ``expert=True`` the expert ones after them."""
    if name not in _FILTERS:
        raise _unknown(name)
    return filter_parameters() if expert else filter_parameters("main")


#: One line under the header: which value types each kind of parameter takes.
VALUE_TYPES_NOTE = ("(numbers also as pymeshlab.PureValue, a PercentageValue also as its "
                    "plain number, a Color also as RGB in [0, 1])")


def _lines(params: list[FilterParameter]) -> list[str]:
    out = []
    for p in params:
        out.append(f"\t{p.name} : {p.type} = {p.shown_default}")
        out.append(f"\t\t{p.description}")
    return out


def format_filter_parameter_list(name: str, expert: bool = False) -> str:
    """The text :func:`print_filter_parameter_list` prints: pymeshlab's layout plus one
    description line per parameter; the expert parameters under their own heading."""
    params = filter_parameter_list(name, expert=True)
    main = [p for p in params if p.group == "main"]
    rest = [p for p in params if p.group == "expert"]
    lines = [f"{name} filter - list of parameter names:", VALUE_TYPES_NOTE, *_lines(main)]
    if expert:
        lines += [f"{name} filter - expert parameters:", *_lines(rest)]
    else:
        lines.append(f"({len(rest)} expert parameters: print_filter_parameter_list({name!r}, "
                     "expert=True) or python -m meshlab_filter --params --all)")
    return "\n".join(lines)


def print_filter_parameter_list(name: str, expert: bool = False) -> None:
    """Print a filter's parameters with their defaults, like
    ``pymeshlab.print_filter_parameter_list`` (to which pymeshlab's own names go); the main
    ones, and with ``expert=True`` the expert ones too."""
    if name not in _FILTERS and _is_pymeshlab_filter(name):
        import_pymeshlab().print_filter_parameter_list(name)
        return
    print(format_filter_parameter_list(name, expert=expert))


def apply_filter(ms: "pymeshlab.MeshSet", filter_name: str, **params: Any) -> dict:
    """Apply a filter by name, like ``ms.apply_filter(filter_name, **params)``.

    Raises
    ------
    UnknownFilterError : neither this package's nor pymeshlab's filter (lists ours).
    FilterParameterError, MeshSetError : see :func:`generate_cpun_shape_completion`.
    """
    fn = _FILTERS.get(filter_name)
    if fn is not None:
        return fn(ms, **params)
    if _is_pymeshlab_filter(filter_name):
        return ms.apply_filter(filter_name, **params)
    raise _unknown(filter_name)
