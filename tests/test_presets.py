"""Presets (o3d_cpun/presets.py): named sets of CompletionConfig overrides."""

import dataclasses

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, ConfigError, complete_points
from o3d_cpun.config import field_names
from o3d_cpun.presets import PRESETS, apply_preset, preset_names

from .conftest import capped


@pytest.mark.parametrize("name", list(PRESETS))
def test_apply_preset_gives_the_presets_values_and_the_defaults_elsewhere(name):
    cfg, default = apply_preset(name), CompletionConfig()
    for f in dataclasses.fields(CompletionConfig):
        want = PRESETS[name].get(f.name, getattr(default, f.name))
        assert getattr(cfg, f.name) == want, f.name


def test_the_default_preset_is_the_configurations_own_defaults():
    assert dict(PRESETS["default"]) == {} and apply_preset("default") == CompletionConfig()


def test_the_fast_preset_changes_something():
    fast = apply_preset("fast")
    assert PRESETS["fast"] and fast != CompletionConfig()
    assert all(getattr(fast, k) != getattr(CompletionConfig(), k) for k in PRESETS["fast"])


@pytest.mark.parametrize("name", list(PRESETS))
def test_each_presets_overrides_are_fields_with_valid_values(name):
    assert set(PRESETS[name]) <= set(field_names())
    assert CompletionConfig(**PRESETS[name]) == apply_preset(name)   # validates on construction


def test_explicitly_given_fields_win_over_the_presets():
    key, value = next((k, v) for k, v in PRESETS["fast"].items() if type(v) is int)
    cfg = apply_preset("fast", **{key: value + 1}, seed=11)
    assert getattr(cfg, key) == value + 1 and cfg.seed == 11
    for k, v in PRESETS["fast"].items():
        if k != key:
            assert getattr(cfg, k) == v      # the preset's other values stay


def test_an_unknown_preset_raises_config_error_naming_the_presets():
    with pytest.raises(ConfigError, match="unknown preset 'quick'") as e:
        apply_preset("quick")
    for name in preset_names():
        assert repr(name) not in str(e.value) and name in str(e.value)
    with pytest.raises(ConfigError, match="unknown preset None"):
        apply_preset(None)


def test_an_unknown_field_or_a_bad_value_raises_config_error():
    with pytest.raises(ConfigError, match="unknown parameter.*'epoch'"):
        apply_preset("fast", epoch=10)
    with pytest.raises(ConfigError, match="CompletionConfig.restarts = 0 is invalid"):
        apply_preset("fast", restarts=0)


def test_the_presets_cannot_be_changed_in_place():
    with pytest.raises(TypeError):
        PRESETS["fast"]["epochs"] = 1          # type: ignore[index]
    with pytest.raises(TypeError):
        PRESETS["slow"] = {}                   # type: ignore[index]


def test_a_preset_gives_bit_identical_completions_for_the_same_seed():
    obs, _, _ = capped("sphere", 1500, seed=5)
    cfg = apply_preset("fast", epochs=20, max_fit_points=300, sh_max_degree=8, strict=True)
    a, b = complete_points(obs, cfg), complete_points(obs, cfg)
    assert a.report["points_added"] > 0
    assert a.points.tobytes() == b.points.tobytes()
    assert a.confidence.tobytes() == b.confidence.tobytes()
    assert a.report["config"] == b.report["config"] == cfg.to_dict()
    c = complete_points(obs, cfg.replace(seed=1))      # and the seed does matter
    assert c.points.shape != a.points.shape or not np.array_equal(c.points, a.points)


def test_complete_and_the_command_line_take_a_preset(tmp_path):
    """complete(pcd, preset=...) and --preset start from the preset's values, and explicit
    fields still win; a config and a preset together are refused."""
    import numpy as np

    import o3d_cpun
    from o3d_cpun.cli.options import build_parser, config_from_args
    from o3d_cpun.core.evaluation import shapes
    pts, _ = shapes.sample_shape("ellipsoid", 1200, 0)
    obs = pts[pts[:, 2] < np.quantile(pts[:, 2], 0.8)]
    res = o3d_cpun.complete(obs, preset="fast", epochs=5, max_fit_points=200)
    cfg = res.report["config"]
    assert cfg["epochs"] == 5 and cfg["restarts"] == PRESETS["fast"]["restarts"]
    with pytest.raises(ConfigError, match="not both"):
        o3d_cpun.complete(obs, o3d_cpun.CompletionConfig(), preset="fast")
    args = build_parser().parse_args(["complete", "in.ply", "-o", "out.ply",
                                      "--preset", "fast", "--epochs", "7"])
    got = config_from_args(args)
    assert got.epochs == 7 and got.restarts == PRESETS["fast"]["restarts"]
