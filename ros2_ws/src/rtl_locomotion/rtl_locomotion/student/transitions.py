"""Learning transitions from the graph's message stream (ROS-free: messages are duck-typed).

Used by the student node (live) and by `rtl learn --from BAG` (recorded): one transition
``(o, a, r, o', done, source)`` per consecutive pair of `/locomotion/status` decisions, the observation
from the latest `/state/odom` pose and `/nav/status` waypoint, the power from the latest
`/joint_states`, the REFERENCE §4 reward; a fall when the estimated height ``e_h + 0.30`` < 0.15 m.
"""
from __future__ import annotations

import math
from typing import Any

import numpy as np

from rtl_locomotion.student.normalization import waypoint_observation
from rtl_locomotion.student.replay_buffer import SOURCE_STUDENT, SOURCE_TEACHER
from rtl_locomotion.student.reward import Reward, RewardInputs, motor_power_samples

FALL_HEIGHT_M = 0.15
DESIRED_HEIGHT_M = 0.30


Row = tuple[np.ndarray, np.ndarray, float, np.ndarray, bool, int]


class TransitionBuilder:
    """Turns the stream of `/state/odom`, `/nav/status`, `/joint_states` and `/locomotion/status`
    messages (a bag's, or live ones in the student node) into transitions ``(o, a, r, o', done, source)``,
    one per consecutive pair of decisions (physical-unit action)."""

    def __init__(self, reward: Reward) -> None:
        self.reward = reward
        self.pose: tuple[float, float, float] | None = None
        self.goal: tuple[float, float] | None = None
        self.reached, self.done_nav, self.power = 0, False, 0.0
        self._prev: dict[str, Any] | None = None

    def feed(self, topic: str, msg: Any) -> Row | None:
        """One message; the transition it completes (a `/locomotion/status` after another), else None."""
        from rtl_common.geometry import quat_to_rpy
        from rtl_common.ros_convert import accel_to_array, odom_arrays

        if topic == "/state/odom":
            pos, quat, _, _ = odom_arrays(msg)
            self.pose = (float(pos[0]), float(pos[1]), float(quat_to_rpy(quat)[2]))
            return None
        if topic == "/nav/status":
            self.goal = None if msg.done else (float(msg.goal_x), float(msg.goal_y))
            self.reached, self.done_nav = int(msg.reached), bool(msg.done)
            return None
        if topic == "/joint_states":
            self.power = float(motor_power_samples(np.asarray(msg.effort, float), np.asarray(msg.velocity, float)))
            return None
        e = np.asarray(msg.e, dtype=float)
        tick = {"obs": waypoint_observation(self.pose, self.goal, e), "e": e, "a": accel_to_array(msg.applied_action),
                "src": SOURCE_STUDENT if msg.mode == "student" else SOURCE_TEACHER, "reached": self.reached,
                "goal": self.done_nav, "power": self.power, "fell": e[0] + DESIRED_HEIGHT_M < FALL_HEIGHT_M}
        a, self._prev = self._prev, tick
        if a is None or not (np.all(np.isfinite(a["obs"])) and np.all(np.isfinite(tick["obs"]))
                             and np.all(np.isfinite(a["a"]))):
            return None
        b = tick
        reached = b["reached"] > a["reached"]
        r, _ = self.reward(RewardInputs(e=a["e"], e_next=b["e"], d_prev=a["obs"][0],
                                        d=a["obs"][0] if reached else b["obs"][0], waypoint_reached=reached,
                                        goal_reached=bool(b["goal"]), fell=bool(b["fell"]), power=a["power"]))
        if not math.isfinite(r):
            return None
        return a["obs"], a["a"], float(r), b["obs"], bool(b["fell"] or b["goal"]), int(a["src"])
