"""Shared fixtures: seeded synthetic clouds (ground truth exact) and the ../shared path."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from o3d_cpun import CompletionConfig
from o3d_cpun.core import shapes

torch.set_num_threads(max(1, min(2, torch.get_num_threads())))

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
SCANS = SHARED / "data" / "scans"


def require_scan(name: str) -> Path:
    p = SCANS / name
    if not p.exists():
        pytest.skip(f"{p} is absent: the real-scan tests need ../shared/data/scans")
    return p


#: Few epochs, small grids: the suite stays fast. Strict mode checks every result.
FAST = dict(epochs=150, restarts=2, max_fit_points=1500, strict=True, patience=100)


@pytest.fixture
def fast_config() -> CompletionConfig:
    return CompletionConfig(**FAST)


@pytest.fixture
def capped_sphere():
    """A unit sphere (6000 points) with a 35-degree cap removed: (observed, normals, removed)."""
    p, n = shapes.sphere(6000, seed=3)
    cut = shapes.cut_cap(p, [0.8, 0.5, 0.3], np.radians(35))
    return p[~cut], n[~cut], p[cut]
