"""Fault relay node: republishes topics and injects a fault (rtl_bringup.faults) into them.

To put a fault between a producer and its consumers, remap the producer's output to a private
topic and relay it back (a launch profile node's ``remaps``), e.g. for the student::

    - name: student
      module: rtl_locomotion.student_node
      remaps: {/locomotion/student/action: /fault/student/action}
    - name: student_fault
      module: rtl_bringup.fault_relay_node
      params: {inputs: /fault/student/action, outputs: /locomotion/student/action,
               types: geometry_msgs/msg/AccelStamped, fault: "{kind: nan, start_s: 8.0}"}

Parameters: ``inputs``, ``outputs``, ``types`` (comma-separated, one entry per topic; ``nan`` and
``scale`` need ``geometry_msgs/msg/AccelStamped``), ``fault`` (a YAML mapping, see FaultSpec). Every
topic gets the same fault on its own message stream. Each fault start and end is logged with its sim
time, and the counts are logged at shutdown.
"""
from __future__ import annotations

from typing import Any

from rtl_common.dds import confine

confine()

import yaml  # noqa: E402
from rclpy.node import Node  # noqa: E402

from rtl_bringup.faults import PAYLOAD_KINDS, FaultSchedule, fault_spec  # noqa: E402
from rtl_common.config import ConfigError  # noqa: E402
from rtl_common.ros import graph_qos, run_node  # noqa: E402
from rtl_common.ros_convert import accel_to_array, array_to_accel, seconds_of  # noqa: E402

QOS = graph_qos()
ACCEL = "geometry_msgs/msg/AccelStamped"


def _split(text: str) -> list[str]:
    return [p.strip() for p in str(text).split(",") if p.strip()]


def _message_type(name: str) -> Any:
    from rtl_bringup.bag import message_class

    try:
        return message_class(name)
    except Exception as err:  # noqa: BLE001 - any import failure is a configuration error here
        raise ConfigError("parameter 'types'", name, f"not a message type ({err})") from err


class FaultRelayNode(Node):
    def __init__(self) -> None:
        super().__init__("fault_relay")
        inputs = _split(self.declare_parameter("inputs", "").value)
        outputs = _split(self.declare_parameter("outputs", "").value)
        types = _split(self.declare_parameter("types", "").value)
        if not inputs or not (len(inputs) == len(outputs) == len(types)):
            raise ConfigError("parameters 'inputs', 'outputs', 'types'", f"{len(inputs)}/{len(outputs)}/{len(types)}",
                              "need one entry each per relayed topic (comma-separated), at least one")
        text = self.declare_parameter("fault", "").value
        try:
            data = yaml.safe_load(text) if text else {}
        except yaml.YAMLError as err:
            raise ConfigError("parameter 'fault'", "<value>", f"not YAML: {str(err).splitlines()[0]}") from err
        if data is not None and not isinstance(data, dict):
            raise ConfigError("parameter 'fault'", "<value>", "must be a YAML mapping")
        self.fault = fault_spec(data, "parameter 'fault'")
        if self.fault.kind in PAYLOAD_KINDS and any(t != ACCEL for t in types):
            raise ConfigError("parameter 'types'", ",".join(types), f"fault '{self.fault.kind}' needs {ACCEL}")
        self.relays: list[tuple[str, FaultSchedule]] = []
        for src, dst, tname in zip(inputs, outputs, types):
            if src == dst:
                raise ConfigError("parameters 'inputs', 'outputs'", src, "a relay must not publish on its input")
            cls = _message_type(tname)
            pub = self.create_publisher(cls, dst, QOS)
            sched = FaultSchedule(self.fault)
            self.relays.append((src, sched))
            self.create_subscription(cls, src, self._relay(src, pub, sched, tname == ACCEL), QOS)
        self._active = False
        self.get_logger().info(f"relaying {', '.join(f'{a} -> {b}' for a, b in zip(inputs, outputs))} "
                               f"with fault {self.fault}")

    def _relay(self, src: str, pub: Any, sched: FaultSchedule, is_accel: bool) -> Any:
        def callback(msg: Any) -> None:
            stamp = seconds_of(msg.header.stamp)
            what = sched.decide(stamp)
            active = self.fault.active(stamp)
            if active != self._active:
                self._active = active
                self.get_logger().warning(f"fault '{self.fault.kind}' {'starts' if active else 'ends'} at "
                                          f"t={stamp:.3f} s on {src}")
            if what == "drop":
                return
            if what == "alter" and is_accel:
                msg.accel = array_to_accel(sched.alter(accel_to_array(msg.accel)))
            pub.publish(msg)
        return callback

    def close(self) -> None:
        for src, s in self.relays:
            self.get_logger().info(f"{src}: {s.seen} in, {s.passed} passed, {s.dropped} dropped, {s.altered} altered")


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(FaultRelayNode, args)
    except ConfigError as err:
        print(f"fault_relay: bad configuration: {err}")
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
