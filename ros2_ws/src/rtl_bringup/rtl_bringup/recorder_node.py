"""Recorder node: every topic of the graph into one rosbag2-layout MCAP bag.

Discovers topics every ``discovery_period`` s and subscribes raw (CDR bytes, nothing
deserialised) to each new one that has a publisher, with a QoS compatible with all of them
(reliable only if every publisher is, transient-local only if every publisher is); the
publishers' offered QoS profiles are recorded with the topic. Messages are stamped with their
receive time on the node's ROS clock (``/clock`` when ``use_sim_time`` is true; messages that
arrive before the first ``/clock`` are dropped and counted) and the publisher's source timestamp
as publish time. SIGINT or SIGTERM finalises the bag (summary,
indexes, ``metadata.yaml``) and exits 0; after SIGKILL every chunk written so far still reads
(chunks are flushed every ``flush_period`` s).

ROS parameters:
  ``output``            bag directory (default ``runs/<YYYY-mm-dd_HH-MM-SS>``); must not hold a bag yet
  ``topics``            only these topics (default: all)
  ``exclude``           regex; matching topics are not recorded (default: none)
  ``include_hidden``    also record hidden topics (a name part starting with ``_``; default false)
  ``compression``       zstd | lz4 | none (default zstd)
  ``chunk_size``        uncompressed bytes per chunk (default 1 MiB)
  ``flush_period``      wall s after which a chunk is written even if not full (default 0.5)
  ``discovery_period``  wall s between topic discoveries (default 0.5)
"""
from __future__ import annotations

import re
import sys
import time
from pathlib import Path
from typing import Any

from rtl_common.dds import confine

confine()

from rcl_interfaces.msg import ParameterDescriptor, ParameterType  # noqa: E402
from rclpy.clock import Clock, ClockType  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402

from rtl_bringup.bag import BagError, message_class  # noqa: E402
from rtl_common.mcap_writer import BagWriter, MessageDefinitionError, qos_dict  # noqa: E402
from rtl_common.ros import run_node  # noqa: E402


def default_output(base: str | Path = "runs") -> Path:
    """``runs/<local timestamp>``, with a ``_N`` suffix if that directory exists already."""
    stamp = time.strftime("%Y-%m-%d_%H-%M-%S")
    path = Path(base) / stamp
    n = 1
    while path.exists():
        path = Path(base) / f"{stamp}_{n}"
        n += 1
    return path


def is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


def subscription_qos(publisher_qos: list[Any]) -> QoSProfile:
    """A QoS that matches every offered profile (rosbag2's adaptation), keep-last 100."""
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100)
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in publisher_qos)
    transient = all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in publisher_qos)
    qos.reliability = ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT
    qos.durability = DurabilityPolicy.TRANSIENT_LOCAL if transient else DurabilityPolicy.VOLATILE
    return qos


class RecorderNode(Node):
    """See the module docstring."""

    def __init__(self) -> None:
        super().__init__("recorder")
        output = self.declare_parameter("output", "").value
        self.topics = set(self.declare_parameter(
            "topics", [], ParameterDescriptor(type=ParameterType.PARAMETER_STRING_ARRAY)).value or [])
        self.topics = {t if t.startswith("/") else "/" + t for t in self.topics if t}
        exclude = self.declare_parameter("exclude", "").value
        self.exclude = re.compile(exclude) if exclude else None
        self.include_hidden = bool(self.declare_parameter("include_hidden", False).value)
        compression = self.declare_parameter("compression", "zstd").value
        chunk_size = int(self.declare_parameter("chunk_size", 1 << 20).value)
        flush_period = float(self.declare_parameter("flush_period", 0.5).value)
        discovery_period = float(self.declare_parameter("discovery_period", 0.5).value)
        self.writer = BagWriter(Path(output) if output else default_output(), compression=compression,
                                chunk_size=chunk_size, flush_interval_s=flush_period)
        self.closed = False
        self.unstamped = 0  # messages dropped before the first /clock (use_sim_time)
        self._subs: dict[str, Any] = {}
        self._ignored: set[str] = set()
        steady = Clock(clock_type=ClockType.STEADY_TIME)  # timers run even before /clock does
        self.create_timer(discovery_period, self.discover, clock=steady)
        self.create_timer(min(flush_period, 0.5) / 2, self.writer.flush_if_due, clock=steady)
        self.get_logger().info(f"recording to {self.writer.path} ({self.writer.compression or 'uncompressed'} chunks)")
        self.discover()

    def wanted(self, topic: str) -> bool:
        if self.topics and topic not in self.topics:
            return False
        if not self.include_hidden and is_hidden(topic) and topic not in self.topics:
            return False
        return not (self.exclude and self.exclude.search(topic))

    def discover(self) -> None:
        if self.closed:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._ignored or not self.wanted(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue  # only subscribers so far: nothing to record yet
            type_name = types[0]
            if len(types) > 1:
                self.get_logger().warning(f"{topic} has several types {types}; recording {type_name}")
            try:
                msg_type = message_class(type_name)
                self.writer.add_topic(topic, type_name, [qos_dict(p.qos_profile) for p in publishers],
                                      type_description_hash=str(publishers[0].topic_type_hash or "") or None)
            except (BagError, MessageDefinitionError, ValueError) as exc:
                self.get_logger().warning(f"not recording {topic}: {exc}")
                self._ignored.add(topic)
                continue
            qos = subscription_qos([p.qos_profile for p in publishers])
            self._subs[topic] = self.create_subscription(
                msg_type, topic, lambda data, info, topic=topic: self.on_message(topic, data, info), qos, raw=True)
            self.get_logger().info(f"recording {topic} [{type_name}]")

    def on_message(self, topic: str, data: bytes, info: dict[str, Any]) -> None:
        if self.closed:
            return
        now = self.get_clock().now().nanoseconds
        if now == 0:  # use_sim_time and no /clock yet: there is no time to stamp it with
            self.unstamped += 1
            return
        self.writer.write(topic, data, now, info.get("source_timestamp") or now)

    def close(self) -> None:
        """Finalise the bag (idempotent)."""
        if self.closed:
            return
        self.closed = True
        self.writer.close()
        dropped = f", {self.unstamped} dropped before the first /clock" if self.unstamped else ""
        print(f"[recorder] bag finalised: {self.writer.directory} ({self.writer.message_count} messages, "
              f"{len(self.writer.topics)} topics{dropped})", flush=True)


def main(args: list[str] | None = None) -> int:
    try:
        return run_node(RecorderNode, args)
    except (FileExistsError, ValueError, re.error, OSError) as exc:
        print(f"rtl_recorder: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
