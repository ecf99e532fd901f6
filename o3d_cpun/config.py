"""The one configuration type, shared by the Python API, the PyMeshLab filter and the CLI.

Every field carries its documentation and its allowed values in ``dataclasses.field``
metadata, so the filter's parameter list and the command line's ``--help`` are generated
from here and a parameter has one name and one default everywhere.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping

from .errors import ConfigError

__all__ = ["CompletionConfig", "NETWORKS", "ENGINES", "SOLVERS", "GROUPS", "PAPER_LAYERS",
           "config_fields"]

NETWORKS = ("cpun", "nn", "nn-l", "sh", "spline", "auto")
ENGINES = ("fast", "reference")
SOLVERS = ("varpro", "adam")
#: The field groups: the settings users have a reason to set, and the engine's knobs.
GROUPS = ("main", "expert")
#: Hidden layer sizes of section 2.4: (first layer, second layer).
PAPER_LAYERS = {"cpun": (10, 120), "nn": (10, 120), "nn-l": (20, 240),
                "sh": (0, 0),   # spherical harmonics: no hidden layers
                "spline": (0, 0),   # thin-plate spline: no hidden layers
                "auto": (10, 120)}  # auto: each candidate uses its own (core/models/select.py)


def _f(default: Any, doc: str, *, lo: float | None = None, hi: float | None = None,
       lo_open: bool = False, choices: tuple | None = None, kind: str = "",
       group: str = "main") -> Any:
    """A dataclass field with its one-line documentation, allowed range and group
    (``"main"``: shown by default; ``"expert"``: engine and budget knobs, listed apart)."""
    meta = {"doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices, "kind": kind,
            "group": group}
    if isinstance(default, (list, dict)):
        raise TypeError("mutable defaults are not allowed")
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class CompletionConfig:
    """Every parameter of a completion, with the paper's defaults.

    Construct with keywords; a value outside its range raises :class:`ConfigError`
    naming the field and the allowed values. Use :meth:`replace` to derive a variant.
    """

    # --- main: what to fit (paper section 2.4) ---
    network: str = _f("cpun", "radial model: 'cpun' (the paper's), 'nn' and 'nn-l' (ReLU "
                      "baselines), 'sh' (spherical harmonics), 'spline' (thin-plate spline "
                      "around the holes) or 'auto' (the one that best predicts a pseudo-hole)",
                      choices=NETWORKS)
    hole_surfaces: str = _f("select", "what fills each hole: 'radial' (the network's) or "
                            "'select' (what predicts its rim best)",
                            choices=("radial", "select"))
    epochs: int = _f(50, "training steps per restart (the paper's: 2500 Adam epochs)", lo=1,
                     hi=1_000_000)
    restarts: int = _f(4, "independent initialisations fitted together, each in its own frame; "
                       "their median predicts", lo=1, hi=64)
    seed: int = _f(0, "random seed: the same seed gives the same completion", lo=0,
                   hi=2**63 - 1)
    bending: float = _f(1e-3, "weight of the penalty on the network's bending where nothing is "
                        "observed; 0 = off (the paper's networks)", lo=0.0, hi=1.0)

    # --- main: how holes are found (paper section 2.5) ---
    density_threshold: float = _f(
        35.0, "a grid cell is missing below this percentage of its neighbourhood's mean "
        "density", lo=0.0, hi=100.0, lo_open=True, kind="percent")
    min_region_cells: int = _f(2, "missing regions smaller than this many grid cells are "
                               "ignored as noise", lo=1, hi=1_000_000)
    grid_theta: int = _f(0, "rows of the equal-area (theta, phi) grid; 0 = from the point count",
                         lo=0, hi=2000, group="expert")
    points_per_cell: float = _f(30.0, "automatic grid: mean observed points per cell",
                                lo=2.0, hi=1e6)
    pose: str = _f("auto", "orientation before the spherical transform: 'auto' (principal axes, "
                   "holes kept off the poles and the seam) or 'none' (the input's axes)",
                   choices=("none", "auto"))
    recenter_rounds: int = _f(0, "re-centre on the completed cloud and complete again at most "
                              "this many times when much is missing; 0 = never", lo=0, hi=10)

    # --- main: what is added ---
    density_scale: float = _f(1.0, "completed points per unit area, relative to the observed "
                              "density", lo=0.0, hi=100.0, lo_open=True)
    max_new_points: int = _f(2_000_000, "upper bound on the number of completed points",
                             lo=0, hi=1_000_000_000, group="expert")

    # --- main: input handling ---
    min_points: int = _f(50, "fewer usable points than this is an error", lo=4,
                         hi=1_000_000_000)
    on_invalid: str = _f("raise", "points with NaN or inf coordinates: 'raise' an error or "
                         "'drop' them", choices=("raise", "drop"))
    star_tolerance: float = _f(
        10.0, "percentage of occupied directions that see two surfaces above which the cloud "
        "is not star-shaped", lo=0.0, hi=100.0, kind="percent")
    on_not_star: str = _f("warn", "a cloud that is not star-shaped: 'warn' or 'raise'",
                          choices=("warn", "raise"))
    strict: bool = _f(False, "check the result's invariants (finite, originals bit-identical, "
                      "points only in holes) on every call")

    # --- expert: engine and budget ---
    engine: str = _f("fast", "training engine: 'fast' (real arithmetic, restarts, early "
                     "stopping) or 'reference' (the paper's full-batch complex training)",
                     choices=ENGINES, group="expert")
    solver: str = _f("varpro", "how the fast engine fits the CPUN: 'varpro' (output layer solved "
                     "each step, Adam on the rest) or 'adam' (Adam on every weight, the paper's)",
                     choices=SOLVERS, group="expert")
    precision: str = _f("float32", "floating-point precision of the fast engine",
                        choices=("float32", "float64"), group="expert")
    threads: int = _f(0, "threads for training; 0 = one per core other work leaves free", lo=0,
                      hi=1024, group="expert")
    max_fit_points: int = _f(1200, "the fast engine fits a random subsample of at most this "
                             "many observed points", lo=16, hi=100_000_000, group="expert")
    validation_fraction: float = _f(0.1, "share of the fitting points held out for early "
                                    "stopping and ranking restarts", lo=0.0, hi=0.5,
                                    group="expert")
    patience: int = _f(300, "stop when the held-out loss has not improved for this many "
                       "epochs", lo=1, hi=1_000_000, group="expert")
    lr: float | None = _f(None, "initial Adam learning rate, decayed linearly to 1 %; None = "
                          "0.01 (the paper's)", lo=0.0, hi=10.0, lo_open=True, group="expert")
    layers: tuple[int, int] | None = _f(
        None, "hidden layer sizes (first, second); None = the paper's for the network",
        kind="layers", group="expert")
    inputs: str = _f("angles", "what the networks see of a direction: 'angles' (the paper's), "
                     "'periodic' (no phi seam) or 'directions' (unit vectors)",
                     choices=("angles", "periodic", "directions"), group="expert")
    plausible_radius: float = _f(1.5, "a restart predicting above this multiple of the largest "
                                 "observed radius is outvoted, and no point is added beyond "
                                 "it; 0 = off", lo=0.0, hi=100.0,
                                 kind="off_or_factor", group="expert")
    sh_max_degree: int = _f(8, "network='sh': the highest degree tried", lo=0, hi=60,
                            group="expert")
    spline_band: float = _f(8.0, "degrees around the holes whose observed points support the "
                            "spline", lo=0.0, hi=180.0, lo_open=True, group="expert")
    spline_points: int = _f(2000, "the spline's support is thinned to at most this many points "
                            "(time grows as the cube)", lo=8, hi=20000, group="expert")
    auto_margin: float = _f(2.0, "network='auto': standard errors by which another model must "
                            "beat the CPUN on the pseudo-hole", lo=0.0, hi=100.0,
                            group="expert")
    local_centres: bool = _f(True, "complete a hole hidden from the centre (behind another "
                             "part) about a local centre behind its rim", group="expert")
    recenter_min_missing: float = _f(
        25.0, "re-centre only when the holes cover at least this percentage of the directions",
        lo=0.0, hi=100.0, kind="percent", group="expert")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.metadata["kind"] == "layers" and isinstance(v, list):
                # TOML and JSON give lists; the frozen config holds tuples (hashable).
                v = tuple(v)
                object.__setattr__(self, f.name, v)
            _validate(f, v)
            # NumPy scalars (np.int64 from an array, say) become plain Python numbers, so
            # the report stays JSON and hashing and equality behave
            if _is_real(v) and type(v) not in (int, float):
                object.__setattr__(self, f.name, int(v) if isinstance(f.default, int)
                                   else float(v))
            elif f.metadata["kind"] == "layers" and v is not None:
                object.__setattr__(self, f.name, tuple(int(c) for c in v))

    # convenience ---------------------------------------------------------------------
    @property
    def hidden_layers(self) -> tuple[int, int]:
        """The layer sizes in force: ``layers`` or the paper's for ``network``."""
        return self.layers if self.layers is not None else PAPER_LAYERS[self.network]

    @property
    def initial_lr(self) -> float:
        """The learning rate in force: ``lr`` or 0.01 (the paper's)."""
        return self.lr if self.lr is not None else 0.01

    def replace(self, **changes: Any) -> "CompletionConfig":
        """A copy with some fields changed (validated); unknown names raise ConfigError."""
        unknown = set(changes) - set(field_names())
        if unknown:
            raise _unknown(unknown)
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python dict of every field (tuples become lists), for reports and TOML."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any]) -> "CompletionConfig":
        """Build from a mapping (a TOML table, a dict of CLI values); unknown keys raise."""
        return cls().replace(**dict(values))


#: Settings of earlier versions that 1.0 removed, and what replaces each.
REMOVED_FIELDS = {
    **{k: "removed: its measured alternatives lost on every benchmark (docs/RESULTS.md, "
          "'What did not work')"
       for k in ("auto_shift", "restart_frames", "combine", "input_scale", "exponent_l1",
                 "fit_sample", "validation", "checkpoint", "checkpoint_after", "confidence",
                 "rim_model", "fill_surface", "bending_region", "bending_gap",
                 "bending_points", "bending_step", "rim_correction")},
    **{k: "removed: now a fixed constant of the library"
       for k in ("lr_final_fraction", "max_retries", "recenter_tolerance",
                 "prediction_chunk", "spline_smoothing")},
    "completed_color": "removed from the configuration: pass completed_color= to the "
                       "writer (write_completed, the CLI's --completed-color, the filter)",
    "observed_color": "removed from the configuration: pass observed_color= to the writer "
                      "(write_completed, the CLI's --observed-color, the filter)",
}


def _unknown(names: set[str] | list[str]) -> ConfigError:
    """The error for parameter names the configuration does not have."""
    parts = [f"{k!r} ({REMOVED_FIELDS[k]})" if k in REMOVED_FIELDS else repr(k)
             for k in sorted(names)]
    return ConfigError(f"unknown parameter(s) {', '.join(parts)}; valid: "
                       f"{sorted(field_names())}")


_dataclass_init = CompletionConfig.__init__


def _init(self, *args: Any, **kwargs: Any) -> None:
    unknown = set(kwargs) - set(field_names())
    if unknown:
        raise _unknown(unknown)
    _dataclass_init(self, *args, **kwargs)


_init.__doc__ = _dataclass_init.__doc__
_init.__signature__ = inspect.signature(_dataclass_init)  # type: ignore[attr-defined]
CompletionConfig.__init__ = _init  # type: ignore[method-assign]


def field_names() -> list[str]:
    return [f.name for f in dataclasses.fields(CompletionConfig)]


def config_fields(group: str | None = None) -> Iterator[dataclasses.Field]:
    """The dataclass fields with their metadata (doc, lo, hi, choices, kind, group); only
    those of ``group`` (``"main"`` or ``"expert"``) when given."""
    if group not in (None, *GROUPS):
        raise ValueError(f"group must be one of {GROUPS} or None, not {group!r}")
    return (f for f in dataclasses.fields(CompletionConfig)
            if group is None or f.metadata["group"] == group)


#: The widest hidden layer: a 10-120 network's weights are 1,400 numbers, 4096 x 4096
#: would already take a fit's matrices past 1 GB.
MAX_LAYER = 4096


def allowed(f: dataclasses.Field) -> str:
    """Human-readable allowed values of a field."""
    m = f.metadata
    if m["choices"]:
        return "one of " + ", ".join(repr(c) for c in m["choices"])
    if m["kind"] == "layers":
        return f"None or two integers in [1, {MAX_LAYER}] (a tuple or list)"
    if f.type in ("bool",) or isinstance(f.default, bool):
        return "True or False"
    lo, hi = m["lo"], m["hi"]
    if m["kind"] == "off_or_factor":
        return f"0 (off) or a number in [1, {hi:g}]"
    if lo is None and hi is None:
        return "any value"
    left = "(" if m["lo_open"] else "["
    return f"a number in {left}{lo}, {hi}]"


def _validate(f: dataclasses.Field, v: Any) -> None:
    m = f.metadata
    name = f.name

    def bad(why: str = "") -> ConfigError:
        return ConfigError(f"CompletionConfig.{name} = {v!r} is invalid{why}: expected "
                           f"{allowed(f)}")

    if m["choices"]:
        if v not in m["choices"]:
            raise bad()
        return
    if m["kind"] == "layers":
        if v is None:
            return
        if not isinstance(v, (tuple, list)):
            raise bad(" (not a sequence: a set has no order)")
        try:
            ok = len(v) == 2 and all(_is_int(c) and c >= 1 for c in v)
        except TypeError:
            ok = False
        if not ok:
            raise bad()
        if any(c > MAX_LAYER for c in v):
            raise bad(f" (a layer above {MAX_LAYER} units)")
        return
    if isinstance(f.default, bool):
        if not isinstance(v, bool):
            raise bad(" (not a bool)")
        return
    if v is None and f.default is None:
        return
    want_int = isinstance(f.default, int)
    if want_int and not _is_int(v):
        raise bad(" (not an integer)")
    if not want_int and not _is_real(v):
        raise bad(" (not a number)")
    # integers are compared exactly (2**63 - 1 is no float)
    x = int(v) if want_int else float(v)
    if not math.isfinite(x):
        raise bad(" (not finite)")
    lo, hi = m["lo"], m["hi"]
    if lo is not None and (x < lo or (m["lo_open"] and x == lo)):
        raise bad()
    if hi is not None and x > hi:
        raise bad()
    if m["kind"] == "off_or_factor" and 0.0 < x < 1.0:
        raise bad()


def _is_int(v: Any) -> bool:
    import numbers
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _is_real(v: Any) -> bool:
    import numbers
    return isinstance(v, numbers.Real) and not isinstance(v, bool)
