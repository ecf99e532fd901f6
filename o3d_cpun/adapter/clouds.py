"""The Open3D adapter: PointCloud in, the shared core, augmented PointCloud out.

Only data conversion and colouring happen here; the completion itself is
:func:`o3d_cpun.core.complete.complete_points`.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import warnings
import weakref
from pathlib import Path
from typing import Any

import numpy as np

from .colors import COMPLETED_COLOR, OBSERVED_COLOR, check_color, result_colors
from ..config import CompletionConfig
from ..core.complete import complete_points
from ..core.result import CompletionResult
from ..errors import (AttributeRenamedWarning, CloudFileError, DisplayError,
                      InputError)
from ..presets import resolve_config
from ..io import OUTPUT_SUFFIXES, check_attribute_name, storable_attribute, write_cloud
from ..optional import import_open3d

__all__ = ["complete", "write_completed", "to_tensor_cloud", "show", "import_open3d",
           "tensor_positions", "input_colors",
           "DisplayError", "AttributeRenamedWarning", "RESERVED_ATTRIBUTES"]

#: Attributes every augmented tensor cloud carries (``completed`` uint8, ``confidence``
#: and ``estimated_error`` float32) and the names a PLY file stores them under for
#: CloudCompare.
OWN_ATTRIBUTES = ("completed", "confidence", "estimated_error")
RESERVED_ATTRIBUTES = OWN_ATTRIBUTES + tuple(f"scalar_{k}" for k in OWN_ATTRIBUTES)
#: Columns of the written files that an attribute must not take.
_FILE_COLUMNS = {"x", "y", "z", "nx", "ny", "nz", "red", "green", "blue", "normal_x",
                 "normal_y", "normal_z", "rgb", "rgba", "_"}

#: Augmented clouds whose observed points got ``observed_color`` because the input had
#: no colours (so a writer given another ``observed_color`` may recolour them).
_FILLED: "weakref.WeakSet[Any]" = weakref.WeakSet()


def _kind(cloud: Any) -> str:
    if isinstance(cloud, np.ndarray):
        return "array"
    mod = type(cloud).__module__ or ""
    if mod.startswith("open3d"):
        o3d = import_open3d()
        if isinstance(cloud, o3d.geometry.PointCloud):
            return "legacy"
        if isinstance(cloud, o3d.t.geometry.PointCloud):
            return "tensor"
    if isinstance(cloud, (list, tuple)):
        return "array"
    raise InputError(f"expected an open3d.geometry.PointCloud, an "
                     f"open3d.t.geometry.PointCloud, an (n, 3) array or a file path, got "
                     f"{type(cloud).__name__}")


def complete(cloud: Any, config: CompletionConfig | None = None,
             progress: Any = None, *, region: Any = None, preset: str | None = None,
             viewpoint: Any = None,
             completed_color: Any = COMPLETED_COLOR, observed_color: Any = OBSERVED_COLOR,
             **overrides: Any) -> CompletionResult:
    """Complete an incomplete point cloud.

    Parameters
    ----------
    cloud : open3d.geometry.PointCloud, open3d.t.geometry.PointCloud, (n, 3) array, or
        the path of a file :func:`o3d_cpun.io.read_cloud` reads (then completed as the
        tensor cloud it gives). Never modified.
    config : CompletionConfig, optional
        Keyword ``overrides`` (CompletionConfig fields) are applied on top
        (``complete(pcd, epochs=500)``).
    preset : str, optional
        Start from a preset instead of the defaults (:data:`o3d_cpun.presets.PRESETS`:
        ``"fast"`` trades some accuracy for time, ``"paper"`` trains as the paper does);
        ``overrides`` still win. Not together
        with ``config``.
    progress : True for a tqdm bar over the stages, or a callable (epoch, epochs, loss)
    region : optional, complete only the holes it touches: an axis-aligned box
        ``(min, max)`` or ``open3d.geometry.AxisAlignedBoundingBox``, a boolean mask over
        the points or their indices (see :func:`o3d_cpun.complete_points`).
    viewpoint : optional, the cloud is one depth camera's view: the camera centre (3,) in
        the cloud's units, or the 4 x 4 Open3D camera extrinsic (world -> camera, as
        ``create_rays_pinhole`` and ``PinholeCameraParameters.extrinsic`` take it; the
        centre is ``-R^T t``). The object's centre is then estimated behind the visible
        side and the directions the camera could not see are completed;
        ``report["view"]`` says how (see :mod:`o3d_cpun.core.geometry.view`).
    completed_color, observed_color : (r, g, b) in [0, 1]
        The colour of the completed points, and of the observed ones where the input has
        no colours (:data:`~o3d_cpun.adapter.colors.COMPLETED_COLOR`, orange, and
        :data:`~o3d_cpun.adapter.colors.OBSERVED_COLOR`, blue-grey).

    Returns
    -------
    CompletionResult
        ``result.cloud`` is of the input's type: every original point (bit-identical, in
        order, with its colours, normals and other attributes) followed by the completed
        points in ``completed_color``, with normals from the fitted surface where the input
        had normals. A tensor cloud also carries the (n, 1) attributes ``completed``
        (uint8, 1 for a completed point), ``confidence`` (float32, 1 for an observed
        point) and ``estimated_error`` (float32, input units, 0 for an observed point);
        an input attribute of one of the names :data:`RESERVED_ATTRIBUTES` is kept
        as ``<name>_input`` (an :class:`AttributeRenamedWarning` and the report's
        ``warnings`` say so), so re-completing
        a completed cloud keeps both generations' flags. Other attributes get zeros on the
        completed points.

    Raises
    ------
    ConfigError : a bad configuration value or colour.
    InputError : the cloud's type or contents (checked before the fit, including that
        every attribute can be written to PLY and PCD).
    """
    done = check_color("completed_color", completed_color)
    seen = check_color("observed_color", observed_color)
    cfg = resolve_config(config, preset, **overrides)
    if isinstance(cloud, (str, os.PathLike)):
        from ..io import read_cloud
        cloud = read_cloud(cloud)         # a file, as the command line reads it
    kind = _kind(cloud)
    if kind == "array":
        return complete_points(np.asarray(cloud), cfg, progress=progress, region=region,
                               viewpoint=viewpoint)
    if kind == "legacy":
        pts = np.array(cloud.points, dtype=np.float64)          # a copy, never a view
        nrm = np.array(cloud.normals) if cloud.has_normals() else None
        col = np.array(cloud.colors) if cloud.has_colors() else None
        res = complete_points(pts, cfg, normals=nrm, progress=progress, region=region,
                              viewpoint=viewpoint)
        return dataclasses.replace(res, cloud=_legacy_out(res, col, done, seen))
    return _complete_tensor(cloud, cfg, progress, done, seen, region, viewpoint)


def _legacy_out(res: CompletionResult, col: np.ndarray | None, done: tuple, seen: tuple):
    o3d = import_open3d()
    out = o3d.geometry.PointCloud()
    out.points = o3d.utility.Vector3dVector(np.asarray(res.points, dtype=np.float64))
    n = res.source_index.shape[0]
    if col is not None:
        col = col[res.source_index]
    out.colors = o3d.utility.Vector3dVector(
        result_colors(res, n, col, completed_color=done, observed_color=seen))
    if res.normals is not None:
        out.normals = o3d.utility.Vector3dVector(res.normals)
    if col is None:
        _FILLED.add(out)
    return out


def _free_name(name: str, taken: set[str]) -> str:
    new, k = f"{name}_input", 2
    while new in taken:
        new, k = f"{name}_input{k}", k + 1
    return new


def _input_attributes(cloud: Any) -> tuple[dict[str, np.ndarray], list[str]]:
    """The tensor cloud's attributes (copies) other than positions, reserved names renamed
    (and the messages saying so), every one checked to be writable (so nothing fails
    after the fit)."""
    n = cloud.point.positions.shape[0]
    attrs = {k: cloud.point[k].numpy().copy() for k in cloud.point if k != "positions"}
    notes = []
    for name in RESERVED_ATTRIBUTES:
        if name in attrs:
            new = _free_name(name, set(attrs))
            notes.append(f"the input cloud has an attribute {name!r}: kept as {new!r}, "
                         f"since the completion adds its own {name!r}")
            attrs[new] = attrs.pop(name)
    for name, a in attrs.items():
        if a.shape[:1] != (n,):
            raise InputError(f"the attribute {name!r} has shape {a.shape}, not ({n}, ...)")
        if name in ("colors", "normals"):
            if a.shape != (n, 3) or a.dtype.kind not in "fiu":
                raise InputError(f"the tensor cloud's {name!r} must be ({n}, 3) numbers, got "
                                 f"{a.shape} {a.dtype}")
            continue
        if name in _FILE_COLUMNS:
            raise InputError(f"the attribute {name!r} has the name of a PLY or PCD column "
                             "(coordinates, normals, colours); rename it")
        check_attribute_name(name)
        storable_attribute(name, a[:0])           # the type check, before the fit
    return attrs, notes


def _complete_tensor(cloud: Any, cfg: CompletionConfig, progress, done: tuple,
                     seen: tuple, region: Any = None,
                     viewpoint: Any = None) -> CompletionResult:
    o3d = import_open3d()
    if "positions" not in cloud.point:
        raise InputError("the tensor point cloud has no 'positions' attribute")
    pts = cloud.point.positions.numpy().copy()
    attrs, notes = _input_attributes(cloud)
    for msg in notes:
        warnings.warn(msg, AttributeRenamedWarning, stacklevel=3)
    res = complete_points(pts, cfg, normals=attrs.get("normals"), progress=progress,
                          region=region, viewpoint=viewpoint)
    if notes:
        res = dataclasses.replace(res, report=dataclasses.replace(
            res.report, warnings=list(res.report.warnings) + notes))
    idx = res.source_index
    n, m = idx.shape[0], res.n_completed
    out = o3d.t.geometry.PointCloud(o3d.core.Tensor(tensor_positions(res.points)))
    for k, a in attrs.items():
        a = a[idx]
        if k == "normals":
            new = res.normals[n:].astype(a.dtype)
        elif k == "colors":
            new = np.tile(_color_as(done, a.dtype), (m, 1))
        else:
            # an attribute the core cannot predict (intensity, labels...): zeros for the
            # completed points, kept as-is on the originals
            new = np.zeros((m,) + a.shape[1:], dtype=a.dtype)
        out.point[k] = o3d.core.Tensor(np.concatenate([a, new], axis=0))
    if "colors" not in attrs:
        out.point["colors"] = o3d.core.Tensor(result_colors(
            res, n, None, completed_color=done, observed_color=seen).astype(np.float32))
        _FILLED.add(out)
    _own_attributes(out, res)
    return dataclasses.replace(res, cloud=out)


def _own_attributes(out, res: CompletionResult) -> None:
    """The result's ``completed``, ``confidence`` and ``estimated_error`` on the tensor
    cloud ``out`` (one row per point of the result)."""
    o3d = import_open3d()
    out.point["completed"] = o3d.core.Tensor(
        np.asarray(res.completed_mask).astype(np.uint8)[:, None])
    out.point["confidence"] = o3d.core.Tensor(
        np.asarray(res.confidence, dtype=np.float32)[:, None])
    out.point["estimated_error"] = o3d.core.Tensor(
        np.asarray(res.estimated_error, dtype=np.float32)[:, None])


def _color_as(rgb: tuple, dtype: np.dtype) -> np.ndarray:
    """An (r, g, b) in [0, 1] in the type of a cloud's colours (integers: scaled to the
    type's range, as uint8 0-255)."""
    c = np.asarray(rgb, dtype=np.float64)
    if np.issubdtype(dtype, np.integer):
        c = np.round(c * np.iinfo(dtype).max)
    return c.astype(dtype)


def input_colors(result: CompletionResult) -> np.ndarray | None:
    """(n, 3) float64 in [0, 1]: the colours the input cloud gave its n observed points, or
    None where it had none (the colours :func:`complete` filled in do not count) or the
    result's cloud is an array."""
    cloud = result.cloud
    if cloud is None or isinstance(cloud, np.ndarray) or cloud in _FILLED:
        return None
    n = int(np.count_nonzero(~np.asarray(result.completed_mask, dtype=bool)))
    kind = _kind(cloud)
    if kind == "legacy":
        if not cloud.has_colors():
            return None
        col = np.asarray(cloud.colors)[:n]
    elif kind == "tensor" and "colors" in cloud.point:
        col = cloud.point["colors"].numpy()[:n]
    else:
        return None
    return _unit_colors(col)


def _unit_colors(col: np.ndarray) -> np.ndarray:
    """A cloud's colours as float64 in [0, 1] (integers scaled from their type's range)."""
    if col.dtype.kind in "iu":
        col = col / float(np.iinfo(col.dtype).max)
    return np.array(col, dtype=np.float64)


def tensor_positions(points: Any) -> np.ndarray:
    """Positions (n, 3) in a type a tensor cloud and the PLY and PCD files hold: float32
    and float64 as they are, float16 as float32 (exactly); anything wider is refused,
    since no file type would hold it without losing digits."""
    a = np.asarray(points)
    if a.dtype == np.float16:
        return a.astype(np.float32)
    if a.dtype not in (np.float32, np.float64):
        raise InputError(f"positions of type {a.dtype} cannot be stored in a tensor cloud or "
                         "a PLY or PCD file without losing digits (float32 and float64 can; "
                         "float16 is widened): convert them, e.g. with "
                         "points.astype(np.float64)")
    return a


def to_tensor_cloud(result: CompletionResult, *, completed_color: Any = None,
                    observed_color: Any = None):
    """An ``open3d.t.geometry.PointCloud`` of the result with ``completed``,
    ``confidence`` and ``estimated_error``.

    Parameters
    ----------
    result : CompletionResult (from :func:`complete` or ``complete_points``)
    completed_color : (r, g, b) in [0, 1], optional
        Recolour the completed points; None: the colours the result's cloud has (those
        :func:`complete` gave it), or :data:`~o3d_cpun.adapter.colors.COMPLETED_COLOR`.
    observed_color : (r, g, b) in [0, 1], optional
        Recolour the observed points where the input had no colours (the input's own
        colours are never replaced); None: as the cloud has them, or
        :data:`~o3d_cpun.adapter.colors.OBSERVED_COLOR`.

    Returns
    -------
    A new tensor cloud (the result's own cloud is never modified).
    """
    o3d = import_open3d()
    done = None if completed_color is None else check_color("completed_color", completed_color)
    seen = None if observed_color is None else check_color("observed_color", observed_color)
    mask = np.asarray(result.completed_mask, dtype=bool)
    cloud = result.cloud
    kind = _kind(cloud) if cloud is not None else "array"
    if kind == "tensor":
        out = cloud.clone()
        filled = cloud in _FILLED
    else:
        out = o3d.t.geometry.PointCloud(o3d.core.Tensor(tensor_positions(result.points)))
        filled = True
        colors = None
        if kind == "legacy":
            if cloud.has_colors():
                colors = np.asarray(cloud.colors)
                filled = cloud in _FILLED
            if cloud.has_normals():
                out.point["normals"] = o3d.core.Tensor(np.asarray(cloud.normals))
        elif result.normals is not None:
            out.point["normals"] = o3d.core.Tensor(np.asarray(result.normals))
        if colors is None:
            colors = result_colors(result, int((~mask).sum()), None,
                                   completed_color=done or COMPLETED_COLOR,
                                   observed_color=seen or OBSERVED_COLOR)
        # the legacy cloud's own float64 colours as they are (uchar rounding happens once,
        # in the writer)
        out.point["colors"] = o3d.core.Tensor(
            np.asarray(colors, dtype=np.float64 if kind == "legacy" else np.float32))
        _own_attributes(out, result)
    if done is not None or (seen is not None and filled):
        col = out.point["colors"].numpy().copy()
        if done is not None:
            col[mask] = _color_as(done, col.dtype)
        if seen is not None and filled:
            col[~mask] = _color_as(seen, col.dtype)
        out.point["colors"] = o3d.core.Tensor(col)
    return out


def write_completed(path: str | os.PathLike, result: CompletionResult, *,
                    completed_color: Any = None, observed_color: Any = None) -> Path:
    """Write the augmented cloud to ``path`` (.ply or .pcd, binary), atomically.

    The file holds positions (in the result's type), normals, colours as ``uchar``
    red/green/blue (the convention Open3D, PyMeshLab and CloudCompare read), every
    attribute of the result's cloud, and ``completed`` (uchar, 1 for a completed point),
    ``confidence`` (float, in [0, 1]) and ``estimated_error`` (float, input units) per
    point. A PLY names these ``scalar_completed``, ``scalar_confidence`` and
    ``scalar_estimated_error`` (the names CloudCompare opens as the scalar fields
    "completed", "confidence" and "estimated_error"; Open3D reads them under these names)
    and adds ``quality`` = confidence, MeshLab's per-vertex scalar (unless the cloud has a
    ``quality`` of its own); :func:`o3d_cpun.io.read_cloud` returns them under their plain
    names. A PCD holds the plain names.

    ``completed_color`` / ``observed_color`` recolour as in :func:`to_tensor_cloud`
    (None: the colours :func:`complete` gave).

    Raises
    ------
    CloudFileError : an unsupported suffix or a failed write.
    ConfigError : a bad colour.
    """
    path = Path(path)
    if path.suffix.lower() not in OUTPUT_SUFFIXES:
        raise CloudFileError(f"{path}: unsupported output type {path.suffix or '(none)'!r}; "
                             "use .ply or .pcd")
    t = to_tensor_cloud(result, completed_color=completed_color, observed_color=observed_color)
    arrays = {k: t.point[k].numpy() for k in t.point}
    pos = arrays.pop("positions")
    normals = arrays.pop("normals", None)
    colors = arrays.pop("colors", None)
    ours = {k: arrays.pop(k) for k in OWN_ATTRIBUTES}
    attrs = {**dict(sorted(arrays.items())), **ours}
    return write_cloud(path, pos, normals=normals, colors=colors, attributes=attrs,
                       cloudcompare=OWN_ATTRIBUTES, quality="confidence")


def _require_display() -> None:
    if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY")
                                                 or os.environ.get("WAYLAND_DISPLAY")):
        raise DisplayError("o3d_cpun.show needs a display, and neither DISPLAY nor "
                           "WAYLAND_DISPLAY is set (a headless machine, or SSH without X "
                           "forwarding); use o3d_cpun.save_preview for a PNG or "
                           "write_completed for a file instead")


def show(result: CompletionResult, confidence: bool = False, *,
         completed_color: Any = None, observed_color: Any = None) -> None:
    """Open an Open3D window with the observed and completed points in their colours.

    With ``confidence=True`` the completed points are coloured by confidence instead
    (red = low, green = high); observed points stay as they are. The colours as in
    :func:`to_tensor_cloud`.

    Raises
    ------
    DisplayError : no display to open a window on (checked before Open3D is asked, so a
        headless machine gets this error instead of a hang), or the window did not open.
    """
    _require_display()
    o3d = import_open3d()
    t = to_tensor_cloud(result, completed_color=completed_color, observed_color=observed_color)
    cols = _unit_colors(t.point["colors"].numpy())
    if confidence:
        mask = np.asarray(result.completed_mask, dtype=bool)
        c = np.asarray(result.confidence)[mask]
        cols[mask] = np.stack([1 - c, c, np.zeros_like(c)], axis=1)
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(
        np.asarray(result.points, dtype=np.float64)))
    pcd.colors = o3d.utility.Vector3dVector(cols)
    vis = o3d.visualization.Visualizer()
    if not vis.create_window(window_name="o3d-cpun: observed and completed"):
        raise DisplayError("Open3D could not open a window (is the display "
                           f"{os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')!r} "
                           "reachable?)")
    try:                                         # pragma: no cover - needs a display
        vis.add_geometry(pcd)
        vis.run()
    finally:
        vis.destroy_window()
