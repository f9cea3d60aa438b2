"""A scripted stand-in for the HP-Student over ROS (kinds: rtl_locomotion.scripted_student).

Answers every `/state/error` on `/locomotion/student/action` with the scripted action of that tick.
"""
from __future__ import annotations

from rtl_common.dds import confine

confine()

from geometry_msgs.msg import AccelStamped  # noqa: E402
from rclpy.node import Node  # noqa: E402

from rtl_common.config import ConfigError  # noqa: E402
from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_common.ros_convert import array_to_accel, seconds_of  # noqa: E402
from rtl_interfaces.msg import TrackingError  # noqa: E402
from rtl_locomotion.scripted_student import KINDS, ScriptedStudent  # noqa: E402

QOS = graph_qos()


class ScriptedStudentNode(Node):
    def __init__(self) -> None:
        super().__init__("student")
        kind = self.declare_parameter("kind", "random").value
        if kind not in KINDS:
            raise ConfigError("parameter 'kind'", "<value>", f"must be one of {list(KINDS)}")
        self.script = ScriptedStudent(kind, int(self.declare_parameter("seed", 0).value),
                                      float(self.declare_parameter("fault_after_s", 0.0).value),
                                      int(self.declare_parameter("every_n", 5).value))
        self.pub = self.create_publisher(AccelStamped, "/locomotion/student/action", QOS)
        self.create_subscription(TrackingError, "/state/error", self.on_error, QOS)

    def on_error(self, msg: TrackingError) -> None:
        a = self.script.action(seconds_of(msg.header.stamp))
        if a is None:
            return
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
