"""Helpers for tests that run real nodes over real DDS: start processes, subscribe, wait."""
from __future__ import annotations

import contextlib
import time
from collections import defaultdict
from typing import Any, Callable, Iterator

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from rtl_common.graph_match import MatchWatcher
from rtl_common.processes import NodeProcess, stop_all

QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)


@contextlib.contextmanager
def nodes(*specs: tuple[str, str, dict[str, Any]]) -> Iterator[list[NodeProcess]]:
    """Start node processes (name, module, params); stop them all by PID on exit."""
    procs: list[NodeProcess] = []
    try:
        for name, module, params in specs:
            procs.append(NodeProcess(name, module, params))
        yield procs
    finally:
        codes = stop_all(procs)
        for p in procs:
            if codes[p.name] not in (0, None) and p.lines:
                print(f"--- {p.name} exited {codes[p.name]}:\n{p.output()[-3000:]}")


@contextlib.contextmanager
def probe(name: str = "probe") -> Iterator["Probe"]:
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    node = Probe(name, ctx)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)


class Probe(Node):
    """A test-side node: records messages per topic with receive times, publishes on demand."""

    def __init__(self, name: str, context: Any) -> None:
        super().__init__(name, context=context)
        self.exe = rclpy.executors.SingleThreadedExecutor(context=context)
        self.exe.add_node(self)
        self.msgs: dict[str, list[Any]] = defaultdict(list)
        self.wall: dict[str, list[float]] = defaultdict(list)

    def listen(self, topic: str, msg_type: Any) -> None:
        def cb(msg: Any, topic: str = topic) -> None:
            self.msgs[topic].append(msg)
            self.wall[topic].append(time.monotonic())
        self.create_subscription(msg_type, topic, cb, QOS)

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.exe.spin_once(timeout_sec=0.01)

    def spin_until(self, cond: Callable[[], bool], timeout: float, procs: list[NodeProcess] | None = None) -> bool:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if cond():
                return True
            for p in procs or []:
                if not p.alive():
                    raise RuntimeError(f"{p.name} died (exit {p.proc.returncode}):\n{p.output()[-3000:]}")
            self.exe.spin_once(timeout_sec=0.01)
        return cond()

    def unmatched(self, nodes: int, timeout: float = 60.0) -> list[str]:
        """Wait until ``nodes`` nodes and this probe have matched every peer of their topics
        (:mod:`rtl_common.graph_match`, as the launcher does before resuming a paused sim); returns
        what was still unmatched at the timeout (``[]``: everything)."""
        return MatchWatcher(self, self.spin_for).wait(nodes, timeout)

    def clear(self) -> None:
        self.msgs.clear()
        self.wall.clear()
