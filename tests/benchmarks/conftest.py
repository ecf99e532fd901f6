"""Shared by the benchmarks' smoke tests: each runs one maintained script of benchmarks/
on a tiny case (few points, few epochs) and checks the structure and values it prints
and returns."""

from __future__ import annotations

import pytest

#: CompletionConfig overrides that keep a smoke test's completions to about a second.
TINY = {"epochs": 5, "restarts": 1, "max_fit_points": 200}


def tiny_set(without: tuple = (), **more) -> list[str]:
    """:data:`TINY` (less the fields ``without``, with ``more``) as ``--set FIELD=VALUE``
    arguments."""
    kw = {k: v for k, v in {**TINY, **more}.items() if k not in without}
    return ["--set", *(f"{k}={v}" for k, v in kw.items())]


@pytest.fixture
def scans():
    """Skips without ../shared/data/scans (as the real-scan benchmarks need them)."""
    from benchmarks.common import SCANS
    if not SCANS.exists():
        pytest.skip(f"{SCANS} is absent: this smoke test needs ../shared/data/scans")
    return SCANS
