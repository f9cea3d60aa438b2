"""HP-Student node: answers every `/state/error` with `/locomotion/student/action`, stamped like it.

Observation ``o = [d_wp, psi_wp, e]`` (rtl_locomotion.student.normalization): ``e`` from the error
message, the pose from the latest `/state/odom`, the current waypoint from the latest `/nav/status`
(before the first status: d_wp = psi_wp = 0). The action comes from a numpy snapshot of the actor
(``ActingPolicy``: no torch on the control path, no lock shared with learning).

Parameters: ``checkpoint`` (path; empty: the shipped ``rtl_bringup/models/student.pt`` when present,
else an untrained actor, which asks for ~0 acceleration), ``config`` (student YAML), ``explore``
(Gaussian exploration as in training; default false). A checkpoint whose normalisation differs from the
configuration is refused (exit 2): a policy must run in the units it learned in. Learning on the robot
runs in the fast loop (``rtl train``) in this version; this node acts frozen.
"""
from __future__ import annotations

import math
import time
from pathlib import Path

from rtl_common.dds import confine

confine()

import numpy as np  # noqa: E402
from geometry_msgs.msg import AccelStamped  # noqa: E402
from nav_msgs.msg import Odometry  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from rtl_common.config import ConfigError  # noqa: E402
from rtl_common.geometry import quat_to_rpy  # noqa: E402
from rtl_common.ros import run_node  # noqa: E402
from rtl_common.ros_convert import array_to_accel, odom_arrays  # noqa: E402
from rtl_interfaces.msg import NavStatus, TrackingError  # noqa: E402
from rtl_locomotion.student.checkpoint import CheckpointError, load_checkpoint  # noqa: E402
from rtl_locomotion.student.config import CONFIG, load_student_config  # noqa: E402
from rtl_locomotion.student.normalization import Normalization, build_observation, wrap_angle  # noqa: E402

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


def shipped_checkpoint() -> Path | None:
    """The checkpoint shipped with the repository (built by `rtl train`, see README), if installed."""
    try:
        from rtl_bringup.runtime_learning import DEFAULT_CHECKPOINT
    except ImportError:
        return None
    return DEFAULT_CHECKPOINT if DEFAULT_CHECKPOINT.is_file() else None


class StudentNode(Node):
    def __init__(self) -> None:
        super().__init__("student")
        import torch

        from rtl_locomotion.student.agent import Agent

        cfg_path = self.declare_parameter("config", "").value or CONFIG
        self.cfg = load_student_config(cfg_path)
        torch.set_num_threads(int(self.cfg.agent.torch_threads))
        self.norm = Normalization.from_config(self.cfg)
        agent = Agent(self.cfg.agent)
        ckpt = self.declare_parameter("checkpoint", "").value or shipped_checkpoint()
        self.checkpoint = str(ckpt or "")
        if ckpt:
            try:
                load_checkpoint(ckpt, agent, self.norm)
            except (CheckpointError, OSError) as err:
                raise ConfigError(f"parameter 'checkpoint' ({ckpt})", "<file>", str(err)) from None
        self.policy = agent.acting_policy(np.random.default_rng(int(self.cfg.agent.seed) + 11))
        self.explore = bool(self.declare_parameter("explore", False).value)
        self._pose: tuple[float, float, float] | None = None
        self._goal: tuple[float, float] | None = None
        self.inference_s: list[float] = []
        self.pub = self.create_publisher(AccelStamped, "/locomotion/student/action", QOS)
        self.create_subscription(TrackingError, "/state/error", self.on_error, QOS)
        self.create_subscription(Odometry, "/state/odom", self.on_odom, QOS)
        self.create_subscription(NavStatus, "/nav/status", self.on_status, QOS)
        self.get_logger().info(f"student from {self.checkpoint or 'an untrained actor'}"
                               f"{', exploring' if self.explore else ''}")

    def on_odom(self, msg: Odometry) -> None:
        pos, quat, _, _ = odom_arrays(msg)
        self._pose = (float(pos[0]), float(pos[1]), float(quat_to_rpy(quat)[2]))

    def on_status(self, msg: NavStatus) -> None:
        self._goal = None if msg.done else (float(msg.goal_x), float(msg.goal_y))

    def observation(self, e: np.ndarray) -> np.ndarray:
        if self._pose is None or self._goal is None:
            return build_observation(0.0, 0.0, e)
        dx, dy = self._goal[0] - self._pose[0], self._goal[1] - self._pose[1]
        return build_observation(math.hypot(dx, dy), float(wrap_angle(math.atan2(dy, dx) - self._pose[2])), e)

    def on_error(self, msg: TrackingError) -> None:
        t0 = time.perf_counter()
        e = np.asarray(msg.e, dtype=float)
        if e.shape != (10,) or not np.all(np.isfinite(e)):
            return                       # nothing sensible to say: the coordinator replaces a missing action
        u = self.policy.act(self.norm.obs.normalize(self.observation(e)), explore=self.explore)
        a = self.norm.action.to_physical(u)
        out = AccelStamped(accel=array_to_accel(a))
        out.header.stamp = msg.header.stamp
        out.header.frame_id = "base_link"
        self.pub.publish(out)
        self.inference_s.append(time.perf_counter() - t0)
        if len(self.inference_s) > 5000:
            del self.inference_s[:2500]


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(StudentNode, args)
    except ConfigError as err:
        print(f"student: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
