"""The Open3D adapter: PointCloud in, the shared core, augmented PointCloud out.

Only data conversion and colouring happen here; the completion itself is
:func:`o3d_cpun.core.pipeline.complete_points`.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .config import CompletionConfig
from .core.pipeline import CompletionResult, complete_points
from .atomic import atomic_path
from .colors import result_colors
from .errors import CloudFileError, InputError
from .optional import require

__all__ = ["complete", "write_completed", "to_tensor_cloud", "show", "import_open3d"]


def import_open3d():
    """``import open3d`` with an error that names the extra to install."""
    return require("open3d", "open3d", "Open3D", " (open3d-cpu on Linux)")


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
    raise InputError(f"expected an open3d.geometry.PointCloud, an open3d.t.geometry.PointCloud "
                     f"or an (n, 3) array, got {type(cloud).__name__}")


def complete(cloud: Any, config: CompletionConfig | None = None,
             progress: Callable[[int, int, float], None] | None = None,
             **overrides: Any) -> CompletionResult:
    """Complete an incomplete point cloud.

    Parameters
    ----------
    cloud : open3d.geometry.PointCloud, open3d.t.geometry.PointCloud or (n, 3) array
        Never modified.
    config : CompletionConfig, optional
        Keyword ``overrides`` are applied on top (``complete(pcd, epochs=500)``).
    progress : callable(epoch, epochs, loss), optional

    Returns
    -------
    CompletionResult
        ``result.cloud`` is of the input's type: every original point (bit-identical, in
        order, with its colours and normals; ``observed_color`` where the input had no
        colours) followed by the completed points in ``completed_color`` with normals from
        the fitted surface where the input had normals. A tensor cloud also carries the
        (n, 1) attributes ``completed`` (uint8) and ``confidence`` (float32).
    """
    cfg = config if config is not None else CompletionConfig()
    if overrides:
        cfg = cfg.replace(**overrides)
    kind = _kind(cloud)
    if kind == "array":
        return complete_points(np.asarray(cloud), cfg, progress=progress)
    if kind == "legacy":
        pts = np.array(cloud.points, dtype=np.float64)          # a copy, never a view
        nrm = np.array(cloud.normals) if cloud.has_normals() else None
        col = np.array(cloud.colors) if cloud.has_colors() else None
        res = complete_points(pts, cfg, normals=nrm, progress=progress)
        return dataclasses.replace(res, cloud=_legacy_out(res, col, cfg))
    return _complete_tensor(cloud, cfg, progress)


def _legacy_out(res: CompletionResult, col: np.ndarray | None, cfg: CompletionConfig):
    o3d = import_open3d()
    out = o3d.geometry.PointCloud()
    out.points = o3d.utility.Vector3dVector(res.points)
    n = res.source_index.shape[0]
    if col is not None:
        col = col[res.source_index]
    out.colors = o3d.utility.Vector3dVector(result_colors(res, n, col, cfg))
    if res.normals is not None:
        out.normals = o3d.utility.Vector3dVector(res.normals)
    return out


def _complete_tensor(cloud: Any, cfg: CompletionConfig, progress) -> CompletionResult:
    o3d = import_open3d()
    if "positions" not in cloud.point:
        raise InputError("the tensor point cloud has no 'positions' attribute")
    pts = cloud.point.positions.numpy().copy()
    keys = [k for k in cloud.point if k != "positions"]
    attrs = {k: cloud.point[k].numpy().copy() for k in keys}
    nrm = attrs.get("normals")
    res = complete_points(pts, cfg, normals=nrm, progress=progress)
    idx = res.source_index
    n, m = idx.shape[0], res.n_completed
    out = o3d.t.geometry.PointCloud(o3d.core.Tensor(res.points))
    for k, a in attrs.items():
        a = a[idx]
        if k == "normals":
            new = res.normals[n:].astype(a.dtype)
        elif k == "colors":
            c = np.asarray(cfg.completed_color)
            if np.issubdtype(a.dtype, np.integer):
                c = np.round(c * np.iinfo(a.dtype).max)
            new = np.tile(c.astype(a.dtype), (m, 1))
        elif k in ("completed", "confidence"):
            continue
        else:
            # an attribute the core cannot predict (intensity, labels...): zeros for the
            # completed points, kept as-is on the originals
            new = np.zeros((m,) + a.shape[1:], dtype=a.dtype)
        out.point[k] = o3d.core.Tensor(np.concatenate([a, new], axis=0))
    if "colors" not in attrs:
        out.point["colors"] = o3d.core.Tensor(
            result_colors(res, n, None, cfg).astype(np.float32))
    out.point["completed"] = o3d.core.Tensor(res.completed_mask.astype(np.uint8)[:, None])
    out.point["confidence"] = o3d.core.Tensor(res.confidence.astype(np.float32)[:, None])
    return dataclasses.replace(res, cloud=out)


def to_tensor_cloud(result: CompletionResult, config: CompletionConfig | None = None):
    """An ``open3d.t.geometry.PointCloud`` of the result with ``completed`` and ``confidence``."""
    o3d = import_open3d()
    if result.cloud is not None and _kind(result.cloud) == "tensor":
        return result.cloud
    cfg = config if config is not None else CompletionConfig(**{
        k: tuple(v) if isinstance(v, list) else v
        for k, v in result.report.get("config", {}).items()})
    out = o3d.t.geometry.PointCloud(o3d.core.Tensor(np.asarray(result.points)))
    colors = None
    if result.cloud is not None and _kind(result.cloud) == "legacy" and result.cloud.has_colors():
        colors = np.asarray(result.cloud.colors)
    if colors is None:
        colors = result_colors(result, result.source_index.shape[0], None, cfg)
    out.point["colors"] = o3d.core.Tensor(colors.astype(np.float32))
    if result.normals is not None:
        out.point["normals"] = o3d.core.Tensor(result.normals.astype(np.float32))
    out.point["completed"] = o3d.core.Tensor(result.completed_mask.astype(np.uint8)[:, None])
    out.point["confidence"] = o3d.core.Tensor(result.confidence.astype(np.float32)[:, None])
    return out


def write_completed(path: str | os.PathLike, result: CompletionResult,
                    config: CompletionConfig | None = None) -> Path:
    """Write the augmented cloud to ``path`` (.ply or .pcd), atomically.

    A PLY holds the vertex properties ``completed`` and ``confidence`` beside positions,
    colours and normals, so CloudCompare shows them as scalar fields and
    ``open3d.t.io.read_point_cloud`` reads them back.
    """
    o3d = import_open3d()
    path = Path(path)
    if path.suffix.lower() not in (".ply", ".pcd"):
        raise CloudFileError(f"{path}: unsupported output type {path.suffix!r}; use .ply or .pcd")
    tcloud = to_tensor_cloud(result, config)
    with atomic_path(path) as tmp:
        if not o3d.t.io.write_point_cloud(tmp, tcloud):
            raise CloudFileError(f"{path}: Open3D could not write the file")
    return path


def show(result: CompletionResult, confidence: bool = False) -> None:  # pragma: no cover
    """Open an Open3D window with the observed and completed points in their colours.

    With ``confidence=True`` the completed points are coloured by confidence instead
    (red = low, green = high); observed points stay as they are.
    """
    o3d = import_open3d()
    t = to_tensor_cloud(result)
    pcd = t.to_legacy()
    if confidence:
        cols = np.asarray(pcd.colors).copy()
        c = result.confidence[result.completed_mask]
        cols[result.completed_mask] = np.stack([1 - c, c, np.zeros_like(c)], axis=1)
        pcd.colors = o3d.utility.Vector3dVector(cols)
    o3d.visualization.draw_geometries([pcd], window_name="o3d-cpun: observed and completed")
