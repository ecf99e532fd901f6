"""The package version, read once from the installed distribution's metadata."""

from __future__ import annotations

from functools import lru_cache

__all__ = ["version"]


@lru_cache(maxsize=1)
def version() -> str:
    """The installed ``o3d-cpun`` version ("0+unknown" when run from a checkout that was
    never installed)."""
    from importlib.metadata import PackageNotFoundError
    from importlib.metadata import version as _v
    try:
        return _v("o3d-cpun")
    except PackageNotFoundError:
        return "0+unknown"
