"""HA-Teacher node: a certified patch action for every control tick.

Subscribes `/state/error` (rtl_interfaces/TrackingError); publishes, stamped like the error,
`/locomotion/teacher/action` (AccelStamped, body frame) and `/locomotion/teacher/patch`
(rtl_interfaces/TeacherPatch: the same action with its certificate, gain age and origin).
All LMI work lives in :mod:`rtl_locomotion.teacher`; its solve-ahead worker keeps a certified
gain for a nearby state at hand so the gain is ready at the trigger tick.

Parameters: ``config`` (a profile name such as ``wild``, or a YAML path; default profile when
empty), ``overrides`` (a YAML mapping merged over it, e.g.
``{worker: {mode: inline}, solver: {wall_clock_budgets: false}}`` for decisions that do not depend
on the wall clock, as in the fast loop), ``control_period`` (s).
"""
from __future__ import annotations

import numpy as np

from rtl_common.dds import confine

confine()

from geometry_msgs.msg import AccelStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402

from rtl_common.config import ConfigError, overrides_parameter  # noqa: E402
from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_common.ros_convert import array_to_accel, seconds_of  # noqa: E402
from rtl_interfaces.msg import TeacherPatch, TrackingError  # noqa: E402
from rtl_locomotion.teacher import Teacher  # noqa: E402
from rtl_locomotion.teacher_model import load_teacher_config  # noqa: E402

QOS = graph_qos()


def tick_of(t: float, period: float) -> int:
    return int(round(t / period))


class TeacherNode(Node):
    def __init__(self) -> None:
        super().__init__("teacher")
        profile = self.declare_parameter("config", "").value
        overrides = overrides_parameter(str(self.declare_parameter("overrides", "").value), "{worker: {mode: inline}}")
        self.cfg = load_teacher_config(profile or None, overrides=overrides or None)
        self.period = float(self.declare_parameter("control_period", 0.02).value)
        self.teacher = Teacher(self.cfg)
        self.pub_action = self.create_publisher(AccelStamped, "/locomotion/teacher/action", QOS)
        self.pub_patch = self.create_publisher(TeacherPatch, "/locomotion/teacher/patch", QOS)
        self.create_subscription(TrackingError, "/state/error", self.on_error, QOS)
        self.get_logger().info(f"teacher profile '{profile or 'default'}'" + (f", overrides {overrides}" if overrides else ""))

    def on_error(self, msg: TrackingError) -> None:
        t = seconds_of(msg.header.stamp)
        act = self.teacher.step(np.asarray(msg.e, float), np.asarray(msg.s, float), tick_of(t, self.period))
        out = AccelStamped(accel=array_to_accel(act.action))
        out.header.stamp = msg.header.stamp
        out.header.frame_id = "base_link"
        self.pub_action.publish(out)
        patch = TeacherPatch(action=out.accel, certified=bool(act.certified), patch_active=bool(act.patch_active),
                             patch_start=-1 if act.patch_start is None else int(act.patch_start),
                             age_ticks=max(0, int(act.age_ticks)), level=str(act.level),
                             e_star=[float(v) for v in act.e_star], reason=str(act.reason))
        patch.header = out.header
        self.pub_patch.publish(patch)

    def close(self) -> None:
        self.teacher.close()


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(TeacherNode, args)
    except ConfigError as err:
        print(f"teacher: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
