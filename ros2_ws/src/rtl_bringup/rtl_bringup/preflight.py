"""Pre-flight: load every configuration a launch profile's nodes will load, before any node starts.

Each node module we ship has a check here that reads the same parameters the node reads and loads
the same YAML files through the same typed loaders, so an unknown key, a wrong type, an
out-of-range value or an inconsistent teacher profile (``theta + chi*eta < 1``, ``tau >= tau_min``)
stops ``rtl launch`` with one line naming the file, the key and the rule, and no process is started.
The teacher and the coordinator must also run the same patch schedule (sets, tau, early hand-back,
probation: each side decides from ``e`` alone when a patch starts), else that is refused too.
Modules without a check (a user's own node) are started as they are.
"""
from __future__ import annotations

from typing import Any, Callable

from rtl_common.config import ConfigError, overrides_parameter


def _mapping(params: dict[str, Any], key: str, node: str) -> dict[str, Any] | None:
    """A node's YAML-mapping parameter (text, as the node gets it, or already a mapping); None if unset."""
    text = params.get(key, "")
    if isinstance(text, dict):
        return text
    return overrides_parameter(str(text or ""), "{key: value}", f"node '{node}' parameter '{key}'") or None


def _bridge(p: dict[str, Any], node: str) -> None:
    from rtl_sim_bridge.sim_config import load_sim_config
    from rtl_sim_bridge.world import load_world_config

    over = dict(_mapping(p, "overrides", node) or {})
    over.update({k: p[k] for k in ("world", "mode", "seed") if p.get(k) not in (None, "", -1)})
    cfg = load_sim_config(p.get("config") or None, over)
    load_world_config(cfg.world)


def _sensing(p: dict[str, Any], node: str) -> None:
    from rtl_sensing.cloud import load_cloud_config
    from rtl_sensing.estimator import load_estimator_config

    load_estimator_config(p.get("estimator_config") or None)
    load_cloud_config(p.get("cloud_config") or None)


def _navigation(p: dict[str, Any], node: str) -> None:
    from rtl_navigation.nav_config import load_navigation_config
    from rtl_sim_bridge.world import load_world_config

    load_navigation_config(p.get("config") or None)
    load_world_config(p.get("world") or "wild")


def _teacher(p: dict[str, Any], node: str) -> Any:  # noqa: ANN401 - a TeacherConfig
    from rtl_locomotion.teacher_model import load_teacher_config

    return load_teacher_config(p.get("config") or None, overrides=_mapping(p, "overrides", node))


def _coordinator(p: dict[str, Any], node: str) -> Any:  # noqa: ANN401 - a TeacherConfig
    from rtl_locomotion.coordinator import load_coordinator_config
    from rtl_locomotion.teacher_model import load_teacher_config

    load_coordinator_config(p.get("config") or None)
    tcfg = load_teacher_config(p.get("teacher_config") or None)
    _student({"config": p.get("student_config")}, node)       # the reward of its /locomotion/transitions
    return tcfg


def _same_schedule(teachers: dict[str, Any], coordinators: dict[str, Any]) -> None:
    from rtl_locomotion.coordinator import PatchSchedule

    for t_name, t_cfg in teachers.items():
        for c_name, c_cfg in coordinators.items():
            a, b = PatchSchedule.inputs(t_cfg), PatchSchedule.inputs(c_cfg)
            diff = [k for k in a if a[k] != b[k]]
            if diff:
                raise ConfigError(f"nodes '{t_name}' and '{c_name}'", ", ".join(diff),
                                  "the teacher's profile (config, overrides) and the coordinator's "
                                  "(teacher_config) must give the same patch schedule")


def _student(p: dict[str, Any], node: str) -> None:
    from rtl_locomotion.student.config import config_path, load_student_config

    load_student_config(config_path(str(p.get("config") or "")))


def _leg_controller(p: dict[str, Any], node: str) -> None:
    from rtl_locomotion.locomotion_config import load_locomotion_config

    load_locomotion_config(p.get("config") or None, _mapping(p, "overrides", node))


def _fault_relay(p: dict[str, Any], node: str) -> None:
    from rtl_bringup.faults import fault_spec

    fault_spec(_mapping(p, "fault", node), f"node '{node}' parameter 'fault'")


CHECKS: dict[str, Callable[[dict[str, Any], str], Any]] = {
    "rtl_sim_bridge.bridge_node": _bridge,
    "rtl_sensing.sensing_node": _sensing,
    "rtl_navigation.navigation_node": _navigation,
    "rtl_locomotion.teacher_node": _teacher,
    "rtl_locomotion.coordinator_node": _coordinator,
    "rtl_locomotion.student_node": _student,
    "rtl_locomotion.leg_controller_node": _leg_controller,
    "rtl_bringup.fault_relay_node": _fault_relay,
}


def check_profile(profile: Any) -> list[str]:
    """Load every node's configuration (ConfigError on the first bad one); return the checked node names."""
    checked = []
    teachers: dict[str, Any] = {}
    coordinators: dict[str, Any] = {}
    for spec in profile.nodes:
        check = CHECKS.get(spec.module)
        if check is None:
            continue
        try:
            loaded = check(profile.node_params(spec), spec.name)
        except ConfigError:
            raise                                 # already one line naming the file, key and rule
        except (ValueError, OSError) as err:      # a loader's own error that is not a ConfigError
            raise ConfigError(f"node '{spec.name}'", spec.module, str(err).splitlines()[0] if str(err) else
                              type(err).__name__) from None
        checked.append(spec.name)
        if spec.module == "rtl_locomotion.teacher_node":
            teachers[spec.name] = loaded
        elif spec.module == "rtl_locomotion.coordinator_node":
            coordinators[spec.name] = loaded
    _same_schedule(teachers, coordinators)
    return checked
