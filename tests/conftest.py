"""Shared test settings (few epochs, strict mode) and the ../shared path."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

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
