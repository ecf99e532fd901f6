"""benchmarks/common.py: the protocol's split, the ``--set`` parser and the machine line."""

import numpy as np
import pytest

from benchmarks.common import (PAPER, TRAIN_FRACTION, cpu_model, losses, parse_set,
                               split_case)
from o3d_cpun import CompletionConfig
from o3d_cpun.errors import ConfigError


@pytest.mark.parametrize("split", ["azimuth", "polar"])
def test_split_case_trains_on_the_protocols_share_at_one_end_of_the_angle(split):
    train, extrap = split_case("cone", 0, split, n=1000)
    k = int(round(TRAIN_FRACTION["cone"] * 1000))
    assert train["r"].shape == (k,) and extrap["r"].shape == (1000 - k,)
    if split == "azimuth":
        assert train["phi"].max() <= extrap["phi"].min()
    else:
        assert train["theta"].min() >= extrap["theta"].max()
    with pytest.raises(ConfigError, match="split"):
        split_case("cone", 0, "radial", n=100)


def test_losses_pool_interpolation_and_extrapolation_errors():
    train, extrap = split_case("cylinder", 0, n=400)

    class Const:
        def predict(self, theta, phi):
            return np.ones_like(theta)

    got = losses(Const(), train, extrap)
    ei, ee = (train["r"] - 1) ** 2, (extrap["r"] - 1) ** 2
    assert got["interp"] == pytest.approx(ei.mean()) and got["extrap"] == pytest.approx(ee.mean())
    assert got["total"] == pytest.approx(np.concatenate([ei, ee]).mean())
    assert set(PAPER) == set(TRAIN_FRACTION)


def test_set_overrides_take_the_field_types():
    got = parse_set(["restarts=8", "lr=0.1", "network=spline", "strict=true",
                     "layers=20,240", "lr=none", "strict=Off", "density_threshold=40"])
    assert got == {"restarts": 8, "lr": None, "network": "spline", "strict": False,
                   "layers": (20, 240), "density_threshold": 40}
    assert CompletionConfig(**got).layers == (20, 240)
    for bad, said in ((["restarts"], "FIELD=VALUE"), (["strict=maybe"], "true or false"),
                      (["layers=a,b"], "integers"), (["epochs=many"], "a number")):
        with pytest.raises(ConfigError, match=said):
            parse_set(bad)


def test_cpu_model_names_the_processor():
    name = cpu_model()
    assert isinstance(name, str) and name.strip() and "\n" not in name
