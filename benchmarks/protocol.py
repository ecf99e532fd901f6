"""The fixed Table-1 protocol (docs/BENCHMARKS.md): shapes, spherical coordinates about the
centroid of the complete cloud, azimuth or polar split."""

from __future__ import annotations

import numpy as np

from o3d_cpun.config import config_fields
from o3d_cpun.core import shapes
from o3d_cpun.core.spherical import to_spherical
from o3d_cpun.errors import ConfigError

#: Training-and-interpolation share per shape (paper section 2.2).
TRAIN_FRACTION = {"cone": 0.45, "cylinder": 0.45, "ellipsoid": 0.70, "cuboid": 0.95}
#: lr0 of NN and NN-L per shape (paper section 2.4); the CPUN always uses 0.01.
NN_LR = {"cone": 0.1, "cylinder": 0.1, "ellipsoid": 0.01, "cuboid": 0.01}
#: The paper's Table 1 [1e-4]: (interp, extrap, total) per shape and network.
PAPER = {
    "cone": {"cpun": (0.065, 2.939, 1.638), "nn": (1.516, 5.565, 3.732), "nn-l": (10.874, 17.909, 14.724)},
    "cylinder": {"cpun": (0.099, 2.061, 1.178), "nn": (5.988, 16.190, 11.601), "nn-l": (32.601, 42.456, 38.024)},
    "ellipsoid": {"cpun": (0.297, 75.618, 26.052), "nn": (4.615, 947.080, 326.844), "nn-l": (1.012, 639.980, 219.500)},
    "cuboid": {"cpun": (17.538, 63.950, 19.452), "nn": (74.498, 272.860, 82.660), "nn-l": (25.050, 178.540, 31.370)},
}


def split_case(shape: str, seed: int = 0, split: str = "azimuth", n: int = 30000):
    """(train, extrap) as dicts of theta, phi, r arrays for the protocol's split."""
    pts, _ = shapes.sample_shape(shape, n, seed)
    s = to_spherical(pts)                    # about the centroid of the complete cloud
    key = s.phi if split == "azimuth" else -s.theta   # smallest phi / largest theta
    order = np.argsort(key, kind="stable")
    k = int(round(TRAIN_FRACTION[shape] * len(s)))
    tr, ex = order[:k], order[k:]
    pick = lambda i: {"theta": s.theta[i], "phi": s.phi[i], "r": s.r[i]}  # noqa: E731
    return pick(tr), pick(ex)


def losses(model, train: dict, extrap: dict) -> dict:
    """MSE of r on the interpolation set, the extrapolation set and pooled (the paper's total)."""
    ei = (model.predict(train["theta"], train["phi"]) - train["r"]) ** 2
    ee = (model.predict(extrap["theta"], extrap["phi"]) - extrap["r"]) ** 2
    return {"interp": float(ei.mean()), "extrap": float(ee.mean()),
            "total": float(np.concatenate([ei, ee]).mean())}


def parse_set(items: list[str]) -> dict:
    """``--set FIELD=VALUE ...`` as CompletionConfig overrides: a value is a number where the
    field's default is one (``input_scale=3.14159``), else the string (so on/off and tuple
    fields cannot be set this way; the command line's own flags can)."""
    numeric = {f.name for f in config_fields()
               if isinstance(f.default, (int, float)) and not isinstance(f.default, bool)
               or (f.default is None and "float" in str(f.type))}
    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set wants FIELD=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        if k in numeric:
            try:
                out[k] = int(v)
            except ValueError:
                try:
                    out[k] = float(v)
                except ValueError:
                    raise ConfigError(f"--set {k} wants a number, got {v!r}") from None
        else:
            out[k] = v
    return out
