"""A bad value named by its source: the file, or the file with the overrides that brought it."""
from __future__ import annotations

from pathlib import Path

import pytest

from rtl_common.config import ConfigError
from rtl_sim_bridge.sim_config import load_sim_config


def test_a_bad_override_is_named_as_one() -> None:
    with pytest.raises(ConfigError) as err:
        load_sim_config(overrides={"lockstep_timeout": 2})
    assert "bridge.yaml with its overrides: lockstep_timeout: unknown key" in str(err.value)


def test_a_bad_value_in_the_file_is_named_by_the_file(tmp_path: Path) -> None:
    from rtl_sim_bridge.sim_config import CONFIG_DIR

    bad = tmp_path / "bridge.yaml"
    bad.write_text((CONFIG_DIR / "bridge.yaml").read_text() + "\nlockstep_timeout: 2\n")
    with pytest.raises(ConfigError) as err:
        load_sim_config(bad, overrides={"seed": 3})        # overrides that do not name the bad key
    assert str(err.value).startswith(f"{bad}: lockstep_timeout: unknown key"), str(err.value)


def test_a_config_error_survives_pickling() -> None:
    """A worker process's config error reaches its parent whole (``rtl teacher stress --jobs``,
    ``rtl eval``): before, unpickling it raised a TypeError and broke the process pool."""
    import pickle

    with pytest.raises(ConfigError) as err:
        load_sim_config(overrides={"lockstep_timeout": 2})
    back = pickle.loads(pickle.dumps(err.value))
    assert type(back) is ConfigError
    assert (back.source, back.key, back.rule, str(back)) == (err.value.source, err.value.key, err.value.rule,
                                                             str(err.value))


@pytest.mark.parametrize("text, expect", [("", {}), ("{seed: 3}", {"seed": 3}), ("~", {}),
                                          ("balance_stand: {enabled: true}", {"balance_stand": {"enabled": True}})])
def test_a_nodes_overrides_parameter_is_a_yaml_mapping(text: str, expect: dict) -> None:
    from rtl_common.config import overrides_parameter

    assert overrides_parameter(text) == expect


@pytest.mark.parametrize("text, rule", [("[1, 2]", "must be a YAML mapping"), ("{seed: [", "not YAML")])
def test_a_bad_overrides_parameter_says_what_is_wrong(text: str, rule: str) -> None:
    from rtl_common.config import overrides_parameter

    with pytest.raises(ConfigError) as err:
        overrides_parameter(text)
    assert str(err.value).startswith("parameter 'overrides': <value>: " + rule), str(err.value)


def test_command_line_overrides_become_sections() -> None:
    from rtl_common.config import dotted_overrides

    assert dotted_overrides(["reward.energy=0.01", "reward.P=[[1, 0], [0, 1]]", "agent.seed=3"]) == \
        {"reward": {"energy": 0.01, "P": [[1, 0], [0, 1]]}, "agent": {"seed": 3}}
    for bad, words in (("energy=1", "wants SECTION.KEY=VALUE"), ("reward.energy", "wants SECTION.KEY=VALUE"),
                       ("reward.P=[1, 2", "not YAML")):
        with pytest.raises(ValueError, match=words):
            dotted_overrides([bad], "--set")
