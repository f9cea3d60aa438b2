"""Node that answers every `/joint_states` with a joint PD hold on `/joint_commands`.

The command carries the joint state's stamp, so a lockstep simulator advances on it.
"""
from __future__ import annotations

from rtl_common.dds import confine

confine()

from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_interfaces.msg import JointCommands  # noqa: E402
from rtl_locomotion.joint_hold import hold_targets, load_joint_hold_config  # noqa: E402
from rtl_sim_bridge.go2_model import load_robot_config  # noqa: E402

QOS = graph_qos()


class JointHoldNode(Node):
    def __init__(self) -> None:
        super().__init__("joint_hold")
        path = self.declare_parameter("config", "").value
        t = hold_targets(load_joint_hold_config(path or None), load_robot_config())
        self.msg = JointCommands(name=list(t.names), q=t.q.tolist(), dq=t.dq.tolist(), kp=t.kp.tolist(),
                                 kd=t.kd.tolist(), tau_ff=t.tau_ff.tolist())
        self.pub = self.create_publisher(JointCommands, "/joint_commands", QOS)
        self.create_subscription(JointState, "/joint_states", self.on_joints, QOS)

    def on_joints(self, msg: JointState) -> None:
        self.msg.header.stamp = msg.header.stamp
        self.pub.publish(self.msg)


def main(args: list[str] | None = None) -> int:
    return run_node(JointHoldNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
