"""The one result type of a completion, and its typed report."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Iterator

import numpy as np

from .geometry.grid import Detection
from .frame import Frame

__all__ = ["CompletionResult", "CompletionReport"]


@dataclass(frozen=True, eq=False)
class CompletionReport(Mapping):
    """What a completion did, typed; also a read-only mapping of its JSON form
    (:meth:`to_dict`), so ``report["points_added"]`` and ``json.dump(dict(report))`` work.

    Counts are of points; ``centre``, ``mean`` and ``scale`` are in input units;
    ``seconds`` holds the time of each stage (prepare, pose, detect, fit, generate, rims,
    confidence, merge, total); ``fit`` what was fitted and how it trained (empty when
    nothing was missing); ``nothing_completed`` says why no point was added (None when
    points were added); ``warnings`` the messages of the warnings the completion gave;
    ``region`` which holes a ``region=`` restriction kept (None without one);
    ``centres`` one entry per hole found by its rim (:mod:`.centres`): completed about the
    global centre or a local one (``centre``), and why; ``pieces`` the report summary of
    each separate piece completed on its own (None for one piece); ``view`` the camera of
    a ``viewpoint=`` completion, the centre estimate and the low-confidence flag
    (:mod:`.view`; None without a viewpoint); ``stray_points`` and ``stray_rows`` the
    points far from the rest of the cloud (input rows), kept in the output as observed
    but left out of the centre, the fit and the detection (:mod:`.geometry.strays`);
    ``regions_below_scale`` the regions below the density threshold whose empty part held
    less surface than one grid cell (a density dip, not a hole: neither filled nor in
    ``regions``); ``holes`` per region the surface that filled it (``radial``, ``plane``
    or ``quadric``, :mod:`.surfaces`), each candidate's error on the hole's
    rim band (input units; the radial one only with ``hole_surfaces="radial"``) and the
    median ``estimated_error`` of its points; ``regions_left_open`` the
    labels of the regions left without points because their surface asked for over
    ``generate.SHARE_LIMIT`` times their share (a warning says so).
    """

    points_in: int
    points_valid: int
    points_dropped_invalid: int
    dropped_rows: list
    points_at_centre: int
    at_centre_rows: list
    points_observed: int
    points_added: int
    points_out: int
    centre: list
    mean: list
    scale: float
    recenter_rounds_run: int
    missing_share: float
    recenter_skipped: bool
    centre_shifts: list
    non_star_share: float
    grid: list
    cells_missing: int
    cells_total: int
    regions: list
    pose: dict
    region_density: dict
    max_extrapolation_deg: float
    fit: dict | None
    seconds: dict
    seed: int
    config: dict
    versions: dict
    nothing_completed: str | None = None
    warnings: list = field(default_factory=list)
    region: dict | None = None
    centres: list = field(default_factory=list)
    pieces: list | None = None
    view: dict | None = None
    stray_points: int = 0
    stray_rows: list = field(default_factory=list)
    regions_below_scale: int = 0
    holes: list = field(default_factory=list)
    regions_left_open: list = field(default_factory=list)
    _json: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
               if f.name != "_json"}
        object.__setattr__(self, "_json", out)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-serialisable copy (plain dicts, lists, numbers, strings)."""
        import copy
        return copy.deepcopy(self._json)

    def __getitem__(self, key: str) -> Any:
        return self._json[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._json)

    def __len__(self) -> int:
        return len(self._json)


@dataclass(frozen=True)
class CompletionResult:
    """What a completion returns (the one result type of the library).

    Attributes
    ----------
    points : (n + m, 3) array
        The augmented cloud: every original (valid) point in input order and bit-identical,
        then the m completed points, in the dtype of the input.
    completed_mask : (n + m,) bool, True for the completed points.
    confidence : (n + m,) float64 in [0, 1]; 1 for observed points: the chance that the
        point lies within 1 % of the bounding-box diagonal of the true surface, from
        ``estimated_error`` (:mod:`o3d_cpun.core.confidence`).
    estimated_error : (n + m,) float64, input units; 0 for observed points: each
        completed point's estimated distance from the true surface, its hole's error
        measured on the hole's rim band and grown with the distance into the hole.
    normals : (n + m, 3) float64 or None; the input's normals then the fitted surface's.
    source_index : (n,) int64, the input row of each original point (differs from
        ``arange`` only when invalid points were dropped).
    missing_regions : list of MissingRegion; ``direction`` in the input's axes, the angle
        ranges in the working frame (``frame``).
    model : RadialRegressor (None when nothing was missing and no fit was needed)
    report : CompletionReport: counts, regions, losses, seconds per stage, seed, versions.
    frame : Frame, the working frame (centre, scale, pose rotation).
    cloud : the augmented cloud in the caller's type (set by the adapters; the array
        ``points`` for array input).
    detection : Detection, the grid, counts and missing cells (in the working frame).
    pieces : tuple of CompletionResult, one per separate piece completed on its own (empty
        for one piece); then ``model`` and ``detection`` are None and ``frame`` is the
        whole cloud's mean and scale.
    """

    points: np.ndarray
    completed_mask: np.ndarray
    confidence: np.ndarray
    estimated_error: np.ndarray
    normals: np.ndarray | None
    source_index: np.ndarray
    missing_regions: list
    model: Any
    report: CompletionReport
    frame: Frame
    cloud: Any = None
    detection: Detection | None = field(default=None, repr=False)
    pieces: tuple = field(default=(), repr=False)

    @property
    def rotation(self) -> np.ndarray:
        """(3, 3) float64: the pose rotation the completion worked in (identity with
        ``pose="none"``)."""
        return self.frame.rotation

    @property
    def n_completed(self) -> int:
        return int(self.completed_mask.sum())

    @property
    def completed_points(self) -> np.ndarray:
        return self.points[self.completed_mask]
