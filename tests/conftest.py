"""Shared test settings (few epochs, strict mode), shared cases and the ../shared path."""

from __future__ import annotations

import os

# One thread for BLAS (set before NumPy loads it; subprocesses inherit it) and for torch:
# the tests' problems are small (a few hundred points to fit, least squares on a few
# thousand), where a second thread gains little, and on a shared machine threads that wait
# for each other are several times slower.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
SCANS = SHARED / "data" / "scans"


def require_scan(name: str) -> Path:
    p = SCANS / name
    if not p.exists():
        pytest.skip(f"{p} is absent: the real-scan tests need ../shared/data/scans")
    return p


#: A small budget whose completions still land near the known surface (a 2,000-point
#: sphere with a 35-degree cap cut: 0.2 % of the radius on average). The harmonics
#: (network="sh") stop at degree 8, where their least squares is cheap.
QUICK = dict(epochs=40, restarts=2, max_fit_points=300, patience=100, sh_max_degree=8,
             strict=True)


def capped(shape: str = "sphere", n: int = 2000, seed: int = 0, direction=(0.8, 0.5, 0.3),
           angle_deg: float = 35.0):
    """A seeded cloud of ``shape`` with a cap cut away: ``(observed, removed, normals of
    the observed)``."""
    from o3d_cpun.core.evaluation import shapes
    p, nrm = shapes.sample_shape(shape, n, seed)
    cut = shapes.cut_cap(p, list(direction), np.radians(angle_deg))
    return p[~cut], p[cut], nrm[~cut]


def fitted_stages(points: np.ndarray, config):
    """The stages before generation, as a completion runs them with ``pose="none"``: the
    observed samples about the mean in the unit frame, their detection and the fitted
    model, ``(sph, det, model)``."""
    from o3d_cpun.core.detect import detect_holes
    from o3d_cpun.core.fit import fit_model
    from o3d_cpun.core.frame import unit_frame
    from o3d_cpun.core.geometry.spherical import to_spherical
    _, _, q = unit_frame(points)
    sph = to_spherical(q, centre=np.zeros(3))
    det = detect_holes(sph, config)
    model, _ = fit_model(sph, det, config)
    return sph, det, model
