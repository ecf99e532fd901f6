"""A thumbnail of a completion: a small PNG of the cloud, drawn with NumPy alone, that a
review page carries and its batch's index shows."""

from __future__ import annotations

import struct
import zlib
from typing import Sequence

import numpy as np

from ..adapter.colors import OBSERVED_COLOR, check_color
from ..core.result import CompletionResult
from ..errors import ConfigError
from .preview import view_axes
from .common import _COLORSCALE, _check_result, _scale_rgb

__all__ = ["thumbnail_png", "THUMBNAIL_SIZE"]

_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: A thumbnail's size in pixels (width, height).
THUMBNAIL_SIZE = (160, 120)


def _png(rgb: np.ndarray) -> bytes:
    """(h, w, 3) uint8 -> the bytes of an 8-bit RGB PNG."""
    h, w, _ = rgb.shape
    raw = b"".join(b"\x00" + rgb[y].tobytes() for y in range(h))

    def chunk(tag: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + tag + data
                + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF))

    return (_PNG_SIGNATURE + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b""))


def thumbnail_png(result: CompletionResult, size: tuple[int, int] = THUMBNAIL_SIZE, *,
                  observed_color: Sequence[float] = OBSERVED_COLOR,
                  colorscale: str = _COLORSCALE, max_points: int = 50_000) -> bytes:
    """A small PNG of ``result`` (the bytes), seen as :func:`o3d_cpun.review.preview.view_axes`
    orients it: observed points in ``observed_color``, lighter further back; completed
    points on top, coloured by confidence (the plotly ``colorscale``, 0 to 1). Drawn with
    NumPy alone; ``max_points`` bounds the points drawn (a seeded subsample)."""
    pts, mask, conf = _check_result(result)
    seen = np.asarray(check_color("observed_color", observed_color)) * 255.0
    w, h = (int(size[0]), int(size[1]))
    if w < 8 or h < 8 or w > 2000 or h > 2000:
        raise ConfigError(f"size must be two whole numbers from 8 to 2000, got {size!r}")
    rot = view_axes(pts, toward=pts[mask] if mask.any() else None)
    v = (pts - pts.mean(axis=0)) @ rot.T
    rng = np.random.default_rng(0)
    keep = np.sort(rng.choice(len(v), max_points, replace=False)) if len(v) > max_points \
        else np.arange(len(v))
    lo, hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
    span = np.maximum(hi - lo, 1e-300)
    scale = min((w - 4) / span[0], (h - 4) / span[1])
    px = np.clip(((v[:, 0] - lo[0]) * scale + (w - span[0] * scale) / 2).astype(int), 0, w - 1)
    py = np.clip(((hi[1] - v[:, 1]) * scale + (h - span[1] * scale) / 2).astype(int), 0, h - 1)
    dz = v[:, 2]
    depth = (dz - dz.min()) / max(float(np.ptp(dz)), 1e-300)     # 0 back, 1 front
    img = np.full((h, w, 3), 255, dtype=np.uint8)
    obs = keep[~mask[keep]]
    obs = obs[np.argsort(dz[obs], kind="stable")]                # back first
    fade = (0.55 * (1 - depth[obs]))[:, None]
    img[py[obs], px[obs]] = np.round(seen * (1 - fade) + 255.0 * fade).astype(np.uint8)
    new = keep[mask[keep]]
    new = new[np.argsort(dz[new], kind="stable")]
    if new.shape[0]:
        col = _scale_rgb(conf[new], colorscale)
        for dy in (0, 1):                                        # 2 x 2 dots, on top
            for dx in (0, 1):
                img[np.minimum(py[new] + dy, h - 1), np.minimum(px[new] + dx, w - 1)] = col
    return _png(img)
