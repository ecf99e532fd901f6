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
#: The CompletionConfig fields the protocol fixes: ``--set`` of table1.py and figures.py may
#: not change them (the scripts' own options set epochs, seed, engine and validation).
PROTOCOL_FIELDS = frozenset({"network", "lr", "epochs", "seed", "engine", "restart_frames",
                             "validation"})
#: lr0 of NN and NN-L per shape (paper section 2.4); the CPUN always uses 0.01.
NN_LR = {"cone": 0.1, "cylinder": 0.1, "ellipsoid": 0.01, "cuboid": 0.01}
#: The paper's Table 1 [1e-4]: (interp, extrap, total) per shape and network.
PAPER = {
    "cone": {"cpun": (0.065, 2.939, 1.638), "nn": (1.516, 5.565, 3.732),
             "nn-l": (10.874, 17.909, 14.724)},
    "cylinder": {"cpun": (0.099, 2.061, 1.178), "nn": (5.988, 16.190, 11.601),
                 "nn-l": (32.601, 42.456, 38.024)},
    "ellipsoid": {"cpun": (0.297, 75.618, 26.052), "nn": (4.615, 947.080, 326.844),
                  "nn-l": (1.012, 639.980, 219.500)},
    "cuboid": {"cpun": (17.538, 63.950, 19.452), "nn": (74.498, 272.860, 82.660),
               "nn-l": (25.050, 178.540, 31.370)},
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
    """``--set FIELD=VALUE ...`` as CompletionConfig overrides, each value of its field's
    type: a number where the field holds one (``input_scale=3.14159``), ``true``/``false``
    (also ``1``/``0``, ``on``/``off``, ``yes``/``no``) for a switch (``strict=true``),
    comma-separated numbers for a colour or the layers (``layers=20,240``), ``none`` for a
    field whose default is None (``lr=none``), else the string. Raises ConfigError for a
    malformed item; the values themselves are validated by CompletionConfig."""
    fields = {f.name: f for f in config_fields()}
    truth = {"true": True, "1": True, "on": True, "yes": True,
             "false": False, "0": False, "off": False, "no": False}
    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set wants FIELD=VALUE, got {item!r}")
        k, v = item.split("=", 1)
        f = fields.get(k)
        if f is None:
            out[k] = v                  # CompletionConfig names the unknown field
            continue
        kind = f.metadata["kind"]
        if f.default is None and v.lower() == "none":
            out[k] = None
        elif isinstance(f.default, bool):
            if v.lower() not in truth:
                raise ConfigError(f"--set {k} wants true or false, got {v!r}")
            out[k] = truth[v.lower()]
        elif kind in ("color", "layers"):
            try:
                nums = tuple((int if kind == "layers" else float)(x) for x in v.split(","))
            except ValueError:
                raise ConfigError(f"--set {k} wants comma-separated numbers, got {v!r}") \
                    from None
            out[k] = nums
        elif (isinstance(f.default, (int, float)) or
              (f.default is None and "float" in str(f.type))):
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
