"""The one configuration type, shared by the Python API, the PyMeshLab filter and the CLI.

Every field carries its documentation and its allowed values in ``dataclasses.field``
metadata, so the filter's parameter list and the command line's ``--help`` are generated
from here and a parameter has one name and one default everywhere.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Iterator, Mapping

from .errors import ConfigError

__all__ = ["CompletionConfig", "NETWORKS", "ENGINES", "PAPER_LAYERS", "config_fields"]

NETWORKS = ("cpun", "nn", "nn-l", "sh", "spline", "auto")
ENGINES = ("fast", "reference")
#: Hidden layer sizes of section 2.4: (first layer, second layer).
PAPER_LAYERS = {"cpun": (10, 120), "nn": (10, 120), "nn-l": (20, 240),
                "sh": (0, 0),   # spherical harmonics: no hidden layers
                "spline": (0, 0),   # thin-plate spline: no hidden layers
                "auto": (10, 120)}  # auto: each candidate uses its own (core/select.py)


def _f(default: Any, doc: str, *, lo: float | None = None, hi: float | None = None,
       lo_open: bool = False, choices: tuple | None = None, kind: str = "") -> Any:
    """A dataclass field with its documentation and allowed range in metadata."""
    meta = {"doc": doc, "lo": lo, "hi": hi, "lo_open": lo_open, "choices": choices, "kind": kind}
    if isinstance(default, (list, dict)):
        raise TypeError("mutable defaults are not allowed")
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class CompletionConfig:
    """Every parameter of a completion, with the paper's defaults.

    Construct with keywords; a value outside its range raises :class:`ConfigError`
    naming the field and the allowed values. Use :meth:`replace` to derive a variant.
    """

    # --- the model (paper section 2.4) ---
    network: str = _f("cpun", "radial model: complex product-unit network ('cpun'), a ReLU "
                      "baseline ('nn', 'nn-l'), spherical-harmonics least squares ('sh'), a "
                      "thin-plate spline on the directions around the holes ('spline', the "
                      "classical hole filler; it completes the real scans best: "
                      "docs/BENCHMARKS.md), or 'auto': the one that best predicts a "
                      "pseudo-hole of observed points (see auto_margin)",
                      choices=NETWORKS)
    auto_margin: float = _f(2.0, "network='auto': a candidate replaces the CPUN only when its "
                            "squared error on the pseudo-hole is lower by more than this many "
                            "standard errors of the paired difference, taken over the "
                            "pseudo-hole's grid cells (a hole's points are not independent); "
                            "0 = the lowest score wins (the default until session 18). Over "
                            "11 real-scan boxes 2 tied with 0 under the session-14 defaults "
                            "and was better under the session-17 ones, where 0 let noise "
                            "pick the harmonics on one box (docs/BENCHMARKS.md, "
                            "'auto_margin')",
                            lo=0.0, hi=100.0)
    auto_shift: float = _f(1.0, "network='auto': the pseudo-hole is each detected hole's "
                           "cells moved along phi by this many times the hole's width: 1 "
                           "puts the copy against the hole, 2 leaves a hole's width of "
                           "observed surface between them; a hole too wide for its copy "
                           "to keep clear of it on the other side gets none (the band "
                           "along the rim is hidden when no hole has one). 2 measured no "
                           "better (docs/BENCHMARKS.md, 'auto_shift')", lo=1.0, hi=10.0)
    layers: tuple[int, int] | None = _f(
        None, "hidden layer sizes (first, second); None = the paper's for the network",
        kind="layers")
    sh_max_degree: int = _f(16, "network='sh': the highest degree tried; the degree is chosen "
                            "on the held-out points", lo=0, hi=60)
    spline_band: float = _f(8.0, "network='spline' and rim_model='spline': observed "
                            "points within this angle (degrees) of a missing cell support "
                            "the spline (doubled, up to six times, until it holds 32; else "
                            "every point)", lo=0.0, hi=180.0, lo_open=True)
    spline_points: int = _f(4000, "network='spline' and rim_model='spline': the support is "
                            "thinned to at most this many points (one per cell of a grid of "
                            "directions); the solve is dense: its time grows as the cube "
                            "(about 2 s at 4000), its memory as the square (3.2 GB at the "
                            "most, 20000)", lo=8, hi=20000)
    spline_smoothing: float = _f(1e-4, "network='spline' and rim_model='spline': 0 "
                                 "interpolates the support points, which two surfaces seen "
                                 "along nearly one direction make oscillate wildly; larger "
                                 "values smooth (scipy RBFInterpolator's smoothing, on radii "
                                 "divided by their median). 1e-4 costs the real scans "
                                 "nothing measurable", lo=0.0, hi=1e6)
    engine: str = _f("fast", "training engine: 'fast' (real arithmetic, subsampled, restarts, "
                     "early stopping) or 'reference' (the paper's full-batch complex training)",
                     choices=ENGINES)
    epochs: int = _f(2500, "Adam epochs (the paper's 2500)", lo=1, hi=1_000_000)
    lr: float | None = _f(None, "initial learning rate; None = 0.01 (the paper's for the CPUN "
                          "and for NN on real scans)", lo=0.0, hi=10.0, lo_open=True)
    lr_final_fraction: float = _f(0.01, "learning rate at the last epoch, as a fraction of lr "
                                  "(linear decay)", lo=0.0, hi=1.0)
    seed: int = _f(0, "random seed: the same seed gives the same completion", lo=0,
                   hi=2**63 - 1)
    restarts: int = _f(4, "independent initialisations trained together (fast engine); they "
                       "predict together as 'combine' says (by default their median), and "
                       "their spread feeds the confidence",
                       lo=1, hi=64)
    restart_frames: str = _f("rotated", "the coordinate frame each restart sees (fast "
                             "engine): 'rotated' (restart k sees the directions turned by a "
                             "fixed rotation, the first the identity, so the poles and the phi "
                             "seam lie elsewhere for each and the median outvotes one frame's "
                             "artefacts: benchmarks/scan_recipe.py), 'clear' (as rotated, "
                             "the rotations chosen per cloud to keep the detected holes away "
                             "from each frame's poles and seam; worse on the bottle and the "
                             "real-scan boxes without bunny 2, docs/BENCHMARKS.md; as "
                             "'rotated' within network='auto'), 'all_rotated' (as rotated "
                             "without the identity: no restart in the pose frame itself; on "
                             "the bottle the same accuracy at higher coverage, worse on the "
                             "bunny, docs/BENCHMARKS.md) or 'same' (every restart in the one "
                             "frame)", choices=("rotated", "clear", "all_rotated", "same"))
    combine: str = _f("median", "how restarts predict: 'median' of those whose held-out loss is "
                      "within 10x the best (robust to one that extrapolates wildly) or 'best'",
                      choices=("median", "best"))
    plausible_radius: float = _f(1.5, "how restarts predict: a restart's radius above this "
                                 "multiple of the largest observed radius is left out of the "
                                 "median where another restart stays below it, since two "
                                 "restarts running away together carry a median of four with "
                                 "them; the restart spread, and so the confidence, still counts "
                                 "them. One restart below the limit is enough, so an object "
                                 "whose missing part truly reaches beyond it (a removed tip) "
                                 "wants a larger value or 0 (off; "
                                 "benchmarks/stress_rim_sampling.py)",
                                 lo=0.0, hi=100.0, kind="off_or_factor")
    input_scale: float = _f(1.0, "cpun, nn, nn-l see theta / pi and phi / pi times this (pi: "
                            "radians, which fits the observed points closer; measured, it "
                            "extrapolates better on Table 1's ellipsoid and cuboid, worse on "
                            "its cone and cylinder and on the real scans: docs/BENCHMARKS.md)",
                            lo=0.0, hi=100.0, lo_open=True)
    inputs: str = _f("angles", "what cpun, nn, nn-l see of a direction, times input_scale: "
                     "'angles' (theta / pi and phi / pi, the paper's), 'periodic' (theta / "
                     "pi, cos phi, sin phi: no phi seam, so phi = -pi and pi are one input) "
                     "or 'directions' (the unit vector: no seam and no pole). Measured: "
                     "without the seam Table 1's ellipsoid and cuboid errors fall 3.5-83x "
                     "for every network; on the real scans a draw at lower coverage "
                     "(docs/BENCHMARKS.md)", choices=("angles", "periodic", "directions"))
    exponent_l1: float = _f(0.0, "network='cpun' only (nn, nn-l and sh ignore it; 'auto' "
                            "applies it to its CPUN candidate): weight of an L1 penalty on "
                            "the product units' exponents, sum(|Re W2| + |Im W2|), added to "
                            "the loss (in the scaled units the network sees); it drives "
                            "exponents to zero, "
                            "so each unit is a power law of few factors. 3e-4 with "
                            "input_scale=pi is the best Table-1 recipe measured; on the real "
                            "scans it completes no better: docs/BENCHMARKS.md",
                            lo=0.0, hi=1.0)
    bending: float = _f(1e-3, "cpun, nn and nn-l: weight of a penalty on how much the "
                        "predicted radius bends, the mean squared second derivative of "
                        "r / r_scale along two tangent directions (per radian squared) at "
                        "random directions (bending_region), added to the loss: where no "
                        "point constrains the network it continues the surface with little "
                        "bending instead of as its power laws run. 0: off (the paper; the "
                        "default until session 17). With 1e-3 and fill_surface='completed' "
                        "the real-scan boxes complete better on every seed (held out, "
                        "seeds 0-2: 3.71 -> 2.80 % of the diagonal); the network's own "
                        "surface in a hole is smoother and the residual spline carries the "
                        "shape into it: docs/BENCHMARKS.md, 'Least bending'", lo=0.0, hi=1.0)
    bending_region: str = _f("empty", "where bending is penalised: every direction of the "
                             "sphere ('all') or only directions farther than bending_gap from "
                             "every observed direction ('empty': the holes and what lies beyond "
                             "the data)", choices=("all", "empty"))
    bending_gap: float = _f(3.0, "bending_region='empty': the angular distance in degrees from "
                            "the nearest observed direction beyond which a direction counts as "
                            "empty", lo=0.0, hi=90.0, lo_open=True)
    bending_points: int = _f(128, "bending: how many random directions the penalty is "
                             "evaluated at (each with four neighbours bending_step away)",
                             lo=8, hi=1_000_000)
    bending_step: float = _f(3.0, "bending: the finite-difference step in degrees", lo=0.0,
                             hi=30.0, lo_open=True)
    fit_sample: str = _f("shared", "fast engine, more observed points than max_fit_points: "
                         "every restart fits the one random subsample ('shared') or each "
                         "draws its own ('per_restart', a bagged ensemble; measured worse on "
                         "the bottle and the real scans: docs/BENCHMARKS.md)",
                         choices=("shared", "per_restart"))
    max_fit_points: int = _f(1200, "the fast engine fits on at most this many observed points "
                             "(a random subsample)", lo=16, hi=100_000_000)
    validation_fraction: float = _f(0.1, "share of the fitting points held out for early "
                                    "stopping and restart selection (fast engine)",
                                    lo=0.0, hi=0.5)
    validation: str = _f("auto", "how the fast engine holds points out for early stopping and "
                         "for ranking restarts: 'random' points, 'rim' (the points nearest the "
                         "edge of the observed directions, which favours fits that extrapolate "
                         "but stops the networks before they fit: benchmarks/scan_recipe.py) or "
                         "'auto': 'random' for the networks, 'rim' for the spherical harmonics' "
                         "degree (chosen on 'random' points they extrapolate wildly)",
                         choices=("auto", "rim", "random"))
    checkpoint: str = _f("best", "fast engine: keep each restart's weights at its best held-out "
                         "loss ('best', with early stopping) or its final weights ('last')",
                         choices=("best", "last"))
    checkpoint_after: float = _f(0.0, "fast engine: percentage of the epochs before which no "
                                 "checkpoint counts (and no early stop happens)", lo=0.0,
                                 hi=100.0, kind="percent")
    patience: int = _f(300, "fast engine: stop when the held-out loss has not improved for this "
                       "many epochs", lo=1, hi=1_000_000)
    max_retries: int = _f(3, "retries with a new seed and half the learning rate when training "
                          "diverges (NaN or inf)", lo=0, hi=20)
    precision: str = _f("float32", "floating-point precision of the fast engine (the reference "
                        "engine always uses float64)", choices=("float32", "float64"))
    threads: int = _f(0, "torch threads for training; 0 = leave torch's setting", lo=0, hi=1024)

    # --- detection of the missing part (paper section 2.5) ---
    grid_theta: int = _f(0, "rows of the (theta, phi) grid in equal-area bands; 0 = from the "
                         "point count", lo=0, hi=2000)
    points_per_cell: float = _f(30.0, "with an automatic grid: the mean number of observed "
                                "points per cell", lo=2.0, hi=1e6)
    density_threshold: float = _f(
        35.0, "a cell is missing when its density is below this percentage of its "
        "neighbourhood's mean density", lo=0.0, hi=100.0, lo_open=True, kind="percent")
    min_region_cells: int = _f(2, "connected missing regions smaller than this many cells are "
                               "ignored (noise)", lo=1, hi=1_000_000)

    pose: str = _f("auto", "orientation before the spherical transform: 'auto' (principal "
                   "axes, turned so that the missing part keeps away from the poles and the "
                   "phi = +-pi seam; undone on output) or 'none' (the paper's: the input's "
                   "axes)",
                   choices=("none", "auto"))
    recenter_rounds: int = _f(0, "re-centre on the completed cloud and complete again, at most "
                              "this many times, when enough is missing (recenter_min_missing; "
                              "each round is another fit); 0 = never, the paper's mean centre "
                              "(the default: re-centring helped the generated cone and "
                              "cylinder but was worse on real scans seen from one side and on "
                              "the smaller real-scan holes: docs/BENCHMARKS.md, The unbiased "
                              "centre)", lo=0, hi=10)
    recenter_tolerance: float = _f(0.5, "stop re-centring when the centre moves less than this "
                                   "percentage of the cloud's RMS radius", lo=0.0, hi=100.0,
                                   kind="percent")
    recenter_min_missing: float = _f(
        25.0, "re-centre only when the detected regions cover at least this percentage of the "
        "directions (solid angle): a small hole barely pulls the mean, and each round is "
        "another fit", lo=0.0, hi=100.0, kind="percent")

    confidence: str = _f("estimate", "confidence of completed points: 'estimate' (an "
                         "estimated error: disagreement with an independent "
                         "spherical-harmonics fit, plus the spread of the restarts, plus the "
                         "fit error on the nearest observed points, plus the arc from "
                         "the nearest observed direction; 1/e at 5 % of the "
                         "bounding-box diagonal; docs/BENCHMARKS.md, Confidence), "
                         "'agreement' (the harmonics disagreement and the fit error on the "
                         "nearest observed points, relative to r) or 'extrapolation' (angle "
                         "from the nearest observed direction and the relative spread of "
                         "restarts)",
                         choices=("estimate", "agreement", "extrapolation"))

    # --- generation ---
    rim_correction: float = _f(180.0, "continue the model's misfit at the rim into each "
                               "hole (see rim_model), fading with the angle from the nearest "
                               "observed direction over this many degrees (exp(-angle / "
                               "rim_correction); 0 = off: the network's prediction alone, the "
                               "paper's; 25 measured best with rim_model='nearest'; "
                               "benchmarks/rim_correction.py)", lo=0.0, hi=180.0)
    rim_model: str = _f("spline", "how rim_correction carries the misfit into a hole: "
                        "'spline' (a thin-plate spline through the signed residuals of the "
                        "observed points within spline_band of the holes, thinned and "
                        "smoothed as network='spline' is: the model gives the shape, the "
                        "spline its departure from it around the hole) or 'nearest' (the "
                        "inverse-angle mean of the 20 nearest observed points' residuals, "
                        "the default before 2026-12-14; docs/BENCHMARKS.md, 'The model "
                        "plus a spline of its residuals')", choices=("nearest", "spline"))
    fill_surface: str = _f("completed", "the surface on which the completed points are "
                           "counted (per unit area, density_scale) and whose normals they "
                           "take: 'completed' (the network plus the rim correction, where the "
                           "points are put; the default since session 17) or 'model' (the "
                           "network's, before the rim correction moves the points; the "
                           "behaviour until then). Measured: docs/BENCHMARKS.md, section "
                           "'Least bending'", choices=("model", "completed"))
    density_scale: float = _f(1.0, "completed points per unit area, relative to the observed "
                              "surface density", lo=0.0, hi=100.0, lo_open=True)
    max_new_points: int = _f(2_000_000, "upper bound on the number of completed points",
                             lo=0, hi=1_000_000_000)
    prediction_chunk: int = _f(65536, "points per chunk when predicting", lo=1, hi=100_000_000)

    # --- colours (adapters) ---
    completed_color: tuple[float, float, float] = _f(
        (1.0, 0.55, 0.0), "RGB in [0, 1] of the completed points (a clear orange)", kind="color")
    observed_color: tuple[float, float, float] = _f(
        (0.55, 0.6, 0.68), "RGB in [0, 1] given to the original points when the input has no "
        "colours (a neutral blue-grey)", kind="color")

    # --- input handling ---
    min_points: int = _f(50, "fewer usable points than this is an error", lo=4,
                         hi=1_000_000_000)
    on_invalid: str = _f("raise", "NaN or inf coordinates: 'raise' an error or 'drop' the points",
                         choices=("raise", "drop"))
    star_tolerance: float = _f(
        10.0, "percentage of occupied directions whose observed radii disagree above which the "
        "cloud is not star-shaped", lo=0.0, hi=100.0, kind="percent")
    on_not_star: str = _f("warn", "a cloud that is not star-shaped: 'warn' or 'raise'",
                          choices=("warn", "raise"))
    strict: bool = _f(False, "check the result's invariants on every call (finite, original "
                      "points bit-identical, completed points only in detected regions)")

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.metadata["kind"] in ("color", "layers") and isinstance(v, list):
                # TOML and JSON give lists; the frozen config holds tuples (hashable).
                v = tuple(v)
                object.__setattr__(self, f.name, v)
            _validate(f, v)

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
        unknown = sorted(set(changes) - set(field_names()))
        if unknown:
            raise ConfigError(f"unknown parameter(s) {unknown}; valid: {sorted(field_names())}")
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


def field_names() -> list[str]:
    return [f.name for f in dataclasses.fields(CompletionConfig)]


def config_fields() -> Iterator[dataclasses.Field]:
    """The dataclass fields with their metadata (doc, lo, hi, choices, kind)."""
    return iter(dataclasses.fields(CompletionConfig))


def allowed(f: dataclasses.Field) -> str:
    """Human-readable allowed values of a field."""
    m = f.metadata
    if m["choices"]:
        return "one of " + ", ".join(repr(c) for c in m["choices"])
    if m["kind"] == "color":
        return "three numbers in [0, 1]"
    if m["kind"] == "layers":
        return "None or two positive integers"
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
    if m["kind"] == "color":
        try:
            ok = len(v) == 3 and all(_is_real(c) and 0.0 <= float(c) <= 1.0 for c in v)
        except TypeError:
            ok = False
        if not ok:
            raise bad()
        return
    if m["kind"] == "layers":
        if v is None:
            return
        try:
            ok = len(v) == 2 and all(_is_int(c) and c >= 1 for c in v)
        except TypeError:
            ok = False
        if not ok:
            raise bad()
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
    x = float(v)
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
