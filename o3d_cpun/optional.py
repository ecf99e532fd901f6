"""Heavy optional imports with an error that names the extra to install."""

from __future__ import annotations

import importlib
from types import ModuleType

__all__ = ["require"]


def require(module: str, extra: str, what: str, note: str = "") -> ModuleType:
    """``import module``, or an ImportError saying ``pip install 'o3d-cpun[extra]'``."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(f"this needs {what}: pip install 'o3d-cpun[{extra}]'{note}; the "
                          f"import failed with: {e}") from e
