"""Launch profiles (ROS-free): which nodes, their parameters, world, seed, mode, health check.

A profile is a YAML file (`config/profiles/*.yaml`, or any path) loaded into
:class:`LaunchProfile`; the launcher injects ``world``, ``seed`` and ``mode`` into the nodes that
take them, so one profile line changes the whole graph consistently.
"""
from __future__ import annotations

import importlib.util
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rtl_common.config import ConfigError, load_yaml, spec

PROFILE_DIR = Path(__file__).with_name("config") / "profiles"


TAKES = ("world", "seed", "mode", "log_dir")
BRIDGE_MODULE = "rtl_sim_bridge.bridge_node"
LEG_CONTROLLER_MODULE = "rtl_locomotion.leg_controller_node"


@dataclass
class NodeSpec:
    """One node process: ``python -m module --ros-args -p k:=v ... -r from:=to ...``."""

    name: str = spec(doc="process name (log prefix)")
    module: str = spec(doc="Python module with a main(), e.g. rtl_sim_bridge.bridge_node")
    params: dict[str, Any] = spec(default_factory=dict, doc="ROS parameters")
    takes: list[str] = spec(default_factory=list, doc="profile keys injected as parameters: world, seed, mode; "
                                                                "log_dir = <output_dir>/<run stamp>-<node name>")
    required: bool = spec(True, doc="its death stops the launch (non-zero exit); false: logged, the rest runs on")
    remaps: dict[str, str] = spec(default_factory=dict, doc="topic remappings {from: to} (e.g. to put a fault "
                                                            "relay between a node and its consumers)")


@dataclass
class HealthConfig:
    """Topics that must be live, at their rate measured in sim time, before the robot is armed."""

    timeout_s: float = spec(60.0, gt=0.0, le=3600.0, doc="wall seconds to wait for the check to pass")
    window_s: float = spec(1.0, gt=0.0, le=60.0, doc="sim seconds over which rates are measured")
    tolerance: float = spec(0.2, ge=0.0, lt=1.0, doc="accepted relative shortfall of a rate")
    topics: dict[str, float] = spec(default_factory=dict, doc="topic -> expected rate, Hz of sim time")


@dataclass
class LaunchProfile:
    world: str = spec("wild", doc="world name or YAML path")
    seed: int = spec(0, ge=0, le=2**31 - 1)
    mode: str = spec("lockstep", choices=("realtime", "lockstep"))
    duration_s: float = spec(0.0, ge=0.0, le=86400.0, doc="sim seconds to run after arming; 0: until stopped")
    stop_when_done: bool = spec(True, doc="stop when /nav/status reports the course done")
    arm: bool = spec(True, doc="arm the leg controller once the health check passes")
    start: str = spec("running", choices=("running", "paused"),
                      doc="running: the sim runs from its start, arming once the health check passes (on a "
                          "tick that depends on wall-clock timing); paused (lockstep only): the sim waits until "
                          "every health topic has a publisher and every node matched its peers, and the leg controller "
                          "is armed from tick 0: the run "
                          "is repeatable if no node decides on the wall clock (inline teacher, frozen student)")
    record: bool = spec(True, doc="start the recorder node (every topic to MCAP in output_dir)")
    output_dir: str = spec("runs", doc="bags go to <output_dir>/<timestamp>/")
    health: HealthConfig = field(default_factory=HealthConfig)
    nodes: list[NodeSpec] = spec(default_factory=list)

    def validate(self) -> None:
        if not self.nodes:
            raise ValueError("nodes: at least one node is needed")
        names = [n.name for n in self.nodes]
        if len(set(names)) != len(names):
            raise ValueError(f"nodes: duplicate names {sorted({n for n in names if names.count(n) > 1})}")
        for i, n in enumerate(self.nodes):
            if importlib.util.find_spec(n.module.split(".")[0]) is None:
                raise ValueError(f"nodes[{i}].module: package of '{n.module}' is not installed")
            bad = [k for k in n.takes if k not in TAKES]
            if bad:
                raise ValueError(f"nodes[{i}].takes: unknown key '{bad[0]}' (allowed: {', '.join(TAKES)})")
        if self.start == "paused":
            if self.mode != "lockstep":
                raise ValueError("start: 'paused' needs mode: lockstep (in realtime the run cannot wait for the graph)")
            if not any(n.module == BRIDGE_MODULE for n in self.nodes):
                raise ValueError(f"start: 'paused' needs the sim bridge ({BRIDGE_MODULE}) among the nodes")

    def node_params(self, node: NodeSpec, run_stamp: str = "") -> dict[str, Any]:
        """The node's parameters with the ``takes`` keys filled in (``run_stamp``: the run's directory name)."""
        params = dict(node.params)
        for key in node.takes:
            if key == "log_dir":
                params[key] = str(Path(self.output_dir) / f"{run_stamp or 'run'}-{node.name}")
            else:
                params[key] = getattr(self, key)
        return params


def resolve_profile(name_or_path: str | None) -> Path:
    """A profile name in `config/profiles/` (without .yaml) or a path."""
    if not name_or_path:
        return PROFILE_DIR / "default.yaml"
    path = Path(name_or_path)
    if path.suffix in (".yaml", ".yml") or path.exists():
        return path
    candidate = PROFILE_DIR / f"{name_or_path}.yaml"
    if not candidate.exists():
        known = ", ".join(sorted(p.stem for p in PROFILE_DIR.glob("*.yaml")))
        raise ConfigError(str(name_or_path), "<profile>", f"no such profile (known: {known})")
    return candidate


def load_profile(name_or_path: str | None = None, overrides: dict[str, Any] | None = None) -> LaunchProfile:
    return load_yaml(LaunchProfile, resolve_profile(name_or_path), overrides)
