"""A scripted stand-in for the HP-Student, for tests and fault injection (no learning).

Answers every `/state/error` on `/locomotion/student/action` with a scripted action:

* ``random``: uniform in the action set A (seeded);
* ``max_vx``: a_v,x at its limit (+10 m/s^2), everything else 0: pushes vx out of S;
* ``zero``: all zeros; ``nan``: NaN; ``outside``: beyond A (|a_v,x| = 50);
* ``silent_after``: normal (``zero``) until ``fault_after_s`` of sim time, then nothing (a hang);
* ``slow``: publishes only every ``every_n`` ticks (the wrong rate).

``fault_after_s`` delays the fault for every kind: before it the student sends zeros.
"""
from __future__ import annotations

import numpy as np

from rtl_common.dds import confine

confine()

from geometry_msgs.msg import AccelStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from rtl_common.config import ConfigError  # noqa: E402
from rtl_common.ros import run_node  # noqa: E402
from rtl_common.ros_convert import array_to_accel, seconds_of  # noqa: E402
from rtl_interfaces.msg import TrackingError  # noqa: E402

QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
KINDS = ("random", "max_vx", "zero", "nan", "outside", "silent_after", "slow")
A_MAX = np.array([10.0, 10.0, 10.0, 20.0, 20.0, 20.0])


class ScriptedStudentNode(Node):
    def __init__(self) -> None:
        super().__init__("student")
        self.kind = self.declare_parameter("kind", "random").value
        if self.kind not in KINDS:
            raise ConfigError("parameter 'kind'", "<value>", f"must be one of {list(KINDS)}")
        self.after = float(self.declare_parameter("fault_after_s", 0.0).value)
        self.every_n = int(self.declare_parameter("every_n", 5).value)
        self.rng = np.random.default_rng(int(self.declare_parameter("seed", 0).value))
        self.ticks = 0
        self.pub = self.create_publisher(AccelStamped, "/locomotion/student/action", QOS)
        self.create_subscription(TrackingError, "/state/error", self.on_error, QOS)

    def action(self) -> np.ndarray:
        kind = self.kind
        if kind == "random":
            return self.rng.uniform(-A_MAX, A_MAX)
        if kind == "max_vx":
            return np.array([10.0, 0, 0, 0, 0, 0])
        if kind == "nan":
            return np.full(6, np.nan)
        if kind == "outside":
            return np.array([50.0, 0, 0, 0, 0, 0])
        return np.zeros(6)

    def on_error(self, msg: TrackingError) -> None:
        self.ticks += 1
        faulty = seconds_of(msg.header.stamp) >= self.after
        if faulty and self.kind == "silent_after":
            return
        if faulty and self.kind == "slow" and self.ticks % self.every_n:
            return
        a = self.action() if faulty else np.zeros(6)
        out = AccelStamped(accel=array_to_accel(a))
        out.header.stamp = msg.header.stamp
        out.header.frame_id = "base_link"
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(ScriptedStudentNode, args)
    except ConfigError as err:
        print(f"student: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
