"""CompletionConfig: one frozen, validated configuration with a main and an expert group."""

from __future__ import annotations

import json

import numpy as np
import pytest

from o3d_cpun import CompletionConfig, ConfigError
from o3d_cpun.config import GROUPS, REMOVED_FIELDS, config_fields


def test_every_field_is_in_one_group_with_a_one_line_text():
    fields = list(config_fields())
    assert {f.metadata["group"] for f in fields} == set(GROUPS)
    assert len(list(config_fields("main"))) + len(list(config_fields("expert"))) == len(fields)
    for f in fields:
        doc = f.metadata["doc"]
        assert doc and "\n" not in doc and len(doc) <= 200, f.name
        assert "session" not in doc.lower() and "BENCHMARKS" not in doc, f.name


def test_about_twenty_main_fields_and_the_rest_expert():
    main = [f.name for f in config_fields("main")]
    assert {"network", "epochs", "restarts", "seed", "density_threshold", "pose",
            "on_invalid", "strict"} <= set(main)
    assert 15 <= len(main) <= 22
    assert "engine" in [f.name for f in config_fields("expert")]


def test_an_unknown_group_is_refused():
    with pytest.raises(ValueError, match="group"):
        list(config_fields("advanced"))


@pytest.mark.parametrize("name", sorted(REMOVED_FIELDS))
def test_a_removed_field_is_a_config_error_saying_what_replaced_it(name):
    with pytest.raises(ConfigError, match=f"'{name}' \\(removed"):
        CompletionConfig(**{name: 1})
    with pytest.raises(ConfigError, match=f"'{name}' \\(removed"):
        CompletionConfig().replace(**{name: 1})


def test_an_unknown_field_is_a_config_error_listing_the_valid_ones():
    with pytest.raises(ConfigError, match="unknown parameter.*'epochz'.*valid:.*'epochs'"):
        CompletionConfig(epochz=3)


def test_numpy_values_become_plain_numbers_and_the_dict_is_json():
    cfg = CompletionConfig(epochs=np.int64(20), bending=np.float32(0.5), layers=(np.int64(4), 6),
                           density_threshold=np.float64(30.0))
    assert type(cfg.epochs) is int and type(cfg.bending) is float
    assert cfg.layers == (4, 6) and all(type(v) is int for v in cfg.layers)
    json.dumps(cfg.to_dict())


def test_integer_ranges_are_checked_exactly():
    assert CompletionConfig(seed=2**63 - 1).seed == 2**63 - 1
    with pytest.raises(ConfigError, match="seed"):
        CompletionConfig(seed=2**63)


def test_the_config_is_frozen_and_replace_validates():
    cfg = CompletionConfig()
    with pytest.raises(Exception):
        cfg.epochs = 3                                  # type: ignore[misc]
    with pytest.raises(ConfigError, match="epochs"):
        cfg.replace(epochs=0)
    assert cfg.replace(epochs=3).epochs == 3 and cfg.epochs == 50
