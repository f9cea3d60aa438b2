"""Bad configuration fails before any node starts: one line naming the file (or node), the key, the rule."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from fault_runs import base_profile, node
from rtl_common.dds import confined_env

CASES = {
    # name: (mutation of the runtime profile, words the one line must hold)
    "teacher_inconsistent": (lambda p: node(p, "teacher").update(params={"overrides": "{patch: {theta: 0.9}}"}),
                             ("theta", "chi", "eta")),
    "teacher_tau_too_short": (lambda p: node(p, "teacher").update(params={"overrides": "{patch: {tau: 5}}"}),
                              ("tau", "tau_min")),
    "bridge_unknown_key": (lambda p: node(p, "sim_bridge").update(params={"overrides": "{lockstep_timeout: 2}"}),
                           ("lockstep_timeout", "bridge.yaml with its overrides")),
    "bridge_out_of_range": (lambda p: node(p, "sim_bridge").update(params={"overrides": "{fall_height_m: 3.0}"}),
                            ("fall_height_m", "0.5", "with its overrides")),
    "leg_controller_out_of_range": (lambda p: node(p, "leg_controller").update(params={"overrides": "{swing: {kp: -1}}"}),
                                    ("swing.kp", "locomotion.yaml with its overrides")),
    "world_missing": (lambda p: p.update(world="no_such_world"), ("no_such_world",)),
    "student_config_missing": (lambda p: node(p, "student").update(params={"config": "nope"}), ("student_nope",)),
    "fault_kind": (lambda p: p["nodes"].insert(0, {"name": "relay", "module": "rtl_bringup.fault_relay_node",
                                                    "params": {"fault": "{kind: melt}"}}), ("kind", "melt")),
    "profile_wrong_type": (lambda p: p.update(duration_s="long"), ("duration_s",)),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_configuration_stops_the_launch_before_any_node(tmp_path: Path, case: str) -> None:
    mutate, words = CASES[case]
    prof = base_profile()
    mutate(prof)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(prof, sort_keys=False))
    res = subprocess.run([sys.executable, "-m", "rtl_bringup.cli", "launch", str(path), "--output-dir",
                          str(tmp_path / "runs")], env=confined_env(), text=True, capture_output=True, timeout=120,
                         stdin=subprocess.DEVNULL)
    assert res.returncode == 2, res.stdout[-2000:] + res.stderr[-2000:]
    assert "[launch] started" not in res.stdout and not (tmp_path / "runs").exists()
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("rtl launch: ") and "Traceback" not in res.stderr, res.stderr
    for w in words:
        assert w in lines[0], lines[0]
