"""What a review page, its index and its thumbnail share: the result's arrays checked for
display, numbers and text made safe for HTML, the confidence colour scale and the pages'
stylesheet."""

from __future__ import annotations

import html
import json
import math
import os
import re
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import to_jsonable
from ..errors import ConfigError, InputError
from ..optional import require

#: The colour scale of the confidence, 0 to 1 (the one of the PNG previews).
_COLORSCALE = "Plasma"

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.2em 2em; color: #222; }
h1 { font-size: 1.35em; margin: 0 0 .3em 0; }
p.display { color: #555; margin: .2em 0 .6em 0; }
#o3d-cpun-view { height: 72vh; min-height: 420px; border: 1px solid #ddd; }
table { border-collapse: collapse; margin-top: 1em; font-size: .92em; }
th, td { border: 1px solid #ddd; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #f3f4f6; }
td.num { text-align: right; font-variant-numeric: tabular-nums; }
th[data-key] { cursor: pointer; user-select: none; }
th[aria-sort=ascending]::after { content: " \\25B2"; }
th[aria-sort=descending]::after { content: " \\25BC"; }
.warn { color: #a15c00; }
.failed { color: #b00020; }
.small { color: #666; font-size: .85em; }
"""


def _esc(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _num(x: Any) -> float | None:
    """``x`` as a finite float, or None."""
    if x is None or isinstance(x, (bool, str)):
        return None
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def _fmt_seconds(s: Any) -> str:
    v = _num(s)
    if v is None:
        return "\u2014"
    return f"{v:.2f} s" if v < 100 else f"{v:.0f} s"


def _fmt_count(n: Any) -> str:
    v = _num(n)
    return "\u2014" if v is None else f"{int(v):,}"


def _script_json(data: Any) -> str:
    """JSON that is safe inside a ``<script>`` element (no ``</script>``, no ``<!--``)."""
    text = json.dumps(to_jsonable(data), allow_nan=False, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _check_result(result: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    try:
        pts = np.asarray(result.points)
        mask = np.asarray(result.completed_mask)
        conf = np.asarray(result.confidence, dtype=np.float64)
        result.report
    except AttributeError as e:
        raise InputError(f"result must be a CompletionResult, got {type(result).__name__} "
                         f"({e})") from None
    n = pts.shape[0] if pts.ndim == 2 else -1
    if pts.ndim != 2 or pts.shape[1] != 3 or mask.shape != (n,) or conf.shape != (n,):
        raise InputError(f"result.points (n, 3), completed_mask (n,) and confidence (n,) "
                         f"must agree, got {pts.shape}, {mask.shape} and {conf.shape}")
    if n == 0:
        raise InputError("result holds no points to show")
    return pts.astype(np.float64, copy=False), mask.astype(bool, copy=False), conf


def _hex_rgb(color: str) -> tuple[int, int, int]:
    c = color.lstrip("#")
    if c.startswith("rgb"):
        return tuple(int(float(v)) for v in re.findall(r"[\d.]+", c)[:3])  # type: ignore
    return int(c[0:2], 16), int(c[2:4], 16), int(c[4:6], 16)


def _scale(colorscale: str) -> tuple[np.ndarray, np.ndarray]:
    """The stops (k,) and colours (k, 3) of a named plotly colour scale; ConfigError for
    a name plotly does not know."""
    colors = require("plotly.colors", "review", "plotly")
    try:
        pairs = colors.get_colorscale(colorscale)
    except Exception:                   # plotly raises its own PlotlyError
        raise ConfigError(f"colorscale must name a plotly colour scale (such as "
                          f"'Plasma' or 'Viridis'), got {colorscale!r}") from None
    stops = np.array([float(p) for p, _ in pairs])
    rgb = np.array([_hex_rgb(c) for _, c in pairs], dtype=np.float64)
    return stops, rgb


def _scale_rgb(values: np.ndarray, colorscale: str) -> np.ndarray:
    """(k,) values in [0, 1] -> (k, 3) uint8 colours of the plotly colour scale."""
    stops, rgb = _scale(colorscale)
    t = np.clip(np.nan_to_num(values, nan=0.0), 0.0, 1.0)
    out = np.stack([np.interp(t, stops, rgb[:, i]) for i in range(3)], axis=1)
    return np.round(out).astype(np.uint8)


def _check_destination(path: str | os.PathLike, what: str) -> Path:
    """``path`` as a Path, or ConfigError where it is a folder or another file that is not
    a regular one (a FIFO, a device): a page or figure is one file."""
    from ..io.common import special_kind
    path = Path(path)
    kind = special_kind(path)
    if kind:
        raise ConfigError(f"{path} is {kind}: {what} is written to a file; give a file "
                          "path")
    return path
