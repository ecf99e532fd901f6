"""Heavy optional imports with an error that names the extra to install."""

from __future__ import annotations

import importlib
import sys
from types import ModuleType
from typing import Any, Callable

__all__ = ["require", "import_open3d", "import_torch", "lazy_attributes"]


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


def import_torch() -> ModuleType:
    """``import torch`` with an error that names the extra: the paper's Adam training
    (``solver="adam"``, ``preset="paper"``), ``engine="reference"`` and the ReLU
    networks need it; the default completion does not."""
    return require("torch", "torch", "torch (solver='adam' and preset='paper', "
                   "engine='reference', network='nn', 'nn-l' or 'auto')",
                   "; or the CPU wheel: pip install torch --index-url "
                   "https://download.pytorch.org/whl/cpu")


def lazy_attributes(package: str, names: dict[str, str],
                    modules: tuple[str, ...] = ()) -> Callable[[str], Any]:
    """A package's module ``__getattr__`` (PEP 562): each of ``names`` (name -> the module
    that defines it, relative to ``package``) and each submodule of ``modules`` is
    imported on first use, so that importing the package loads only what is used."""
    def __getattr__(name: str) -> Any:
        if name in names:
            value = getattr(importlib.import_module(names[name], package), name)
            setattr(sys.modules[package], name, value)
            return value
        if name in modules:
            return importlib.import_module(f".{name}", package)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")
    return __getattr__
