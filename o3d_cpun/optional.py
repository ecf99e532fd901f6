"""Heavy optional imports with an error that names the extra to install."""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["require", "import_open3d"]


def require(module: str, extra: str, what: str, note: str = "") -> ModuleType:
    """``import module``, or an ImportError saying ``pip install 'o3d-cpun[extra]'``."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"this needs {what}: pip install 'o3d-cpun[{extra}]'{note}; the "
                          f"import failed with: {e}") from e


def import_open3d() -> ModuleType:
    """``import open3d`` with an error that names the extra to install."""
    return require("open3d", "open3d", "Open3D", " (open3d-cpu on Linux)")
