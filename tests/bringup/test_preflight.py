"""Pre-flight of a launch profile: the teacher and the coordinator must run the same patch schedule."""
from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from rtl_bringup.launch_profile import load_profile, resolve_profile
from rtl_bringup.preflight import check_profile
from rtl_common.config import ConfigError


def _runtime_with(tmp_path: Path, teacher: dict, coordinator: dict) -> Path:
    data = yaml.safe_load(resolve_profile("runtime").read_text())
    for node in data["nodes"]:
        extra = {"teacher": teacher, "coordinator": coordinator}.get(node["name"])
        if extra:
            node.setdefault("params", {}).update(extra)
    out = tmp_path / "profile.yaml"
    out.write_text(yaml.safe_dump(data))
    return out


def test_shipped_profiles_pass() -> None:
    for name in ("default", "runtime", "stand"):
        assert check_profile(load_profile(name))


def test_the_same_teacher_profile_on_both_sides_passes(tmp_path: Path) -> None:
    path = _runtime_with(tmp_path, {"config": "wild"}, {"teacher_config": "wild"})
    assert "teacher" in check_profile(load_profile(str(path)))


@pytest.mark.parametrize("teacher, coordinator, field", [
    ({"config": "wild"}, {}, "sets"),                                                 # one side only
    ({"overrides": "{probation: {enabled: true}}"}, {}, "probation"),                 # an override on one side
    ({"overrides": "{patch: {tau: 50}}"}, {}, "tau"),
])
def test_schedules_that_would_disagree_are_refused(tmp_path: Path, teacher: dict, coordinator: dict,
                                                   field: str) -> None:
    path = _runtime_with(tmp_path, teacher, coordinator)
    with pytest.raises(ConfigError, match=f"{field}.*same patch schedule"):
        check_profile(load_profile(str(path)))
