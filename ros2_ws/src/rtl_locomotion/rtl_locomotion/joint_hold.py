"""Joint PD hold (ROS-free): a fixed pose with fixed gains, the simplest motor command."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rtl_common.config import load_yaml, spec
from rtl_sim_bridge.go2_model import JOINT_NAMES, Go2Config

CONFIG = Path(__file__).with_name("config") / "joint_hold.yaml"


@dataclass
class JointHoldConfig:
    pose: str = spec("stand", choices=("stand", "home"), doc="named pose of the robot description")
    kp: float = spec(50.0, ge=0.0, le=500.0, doc="N m/rad")
    kd: float = spec(3.5, ge=0.0, le=50.0, doc="N m s/rad")


@dataclass
class JointTargets:
    """Per-joint command arrays (JOINT_NAMES order)."""

    names: tuple[str, ...]
    q: np.ndarray
    dq: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    tau_ff: np.ndarray


def load_joint_hold_config(path: str | Path | None = None) -> JointHoldConfig:
    return load_yaml(JointHoldConfig, path or CONFIG)


def hold_targets(cfg: JointHoldConfig, robot: Go2Config) -> JointTargets:
    """The constant command that holds ``cfg.pose``."""
    q = np.asarray(robot.stand_pose if cfg.pose == "stand" else robot.home_pose, dtype=float)
    n = len(JOINT_NAMES)
    return JointTargets(tuple(JOINT_NAMES), q, np.zeros(n), np.full(n, cfg.kp), np.full(n, cfg.kd), np.zeros(n))
