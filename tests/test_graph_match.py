"""Which endpoints a node has not matched yet (rtl_common.graph_match): the rule, and a node's own counts."""
from __future__ import annotations

import rclpy
from std_msgs.msg import Empty

from rtl_common.graph_match import matched_endpoints, unmatched
from rtl_common.ros import graph_qos


def test_unmatched_counts_every_peer_but_the_node_itself() -> None:
    publishers = {"/a": ["sensing", "probe"], "/b": ["coordinator"], "/c": []}
    subscribers = {"/x": ["student", "probe"], "/y": ["coordinator"]}
    matched = {"inputs": {"/a": 1, "/b": 0, "/c": 0}, "outputs": {"/x": 2, "/y": 0}}
    # two publishers of /a seen, one matched; /b and /y are its own; /c has none to match
    assert unmatched("coordinator", matched, publishers, subscribers) == ["coordinator: /a in 1/2"]
    matched["inputs"]["/a"] = 2
    assert unmatched("coordinator", matched, publishers, subscribers) == []
    # a writer that has not matched a reader the graph shows (it would send that reader nothing)
    matched["outputs"]["/x"] = 1
    assert unmatched("coordinator", matched, publishers, subscribers) == ["coordinator: /x out 1/2"]
    assert unmatched("student", {"inputs": {"/b": 0}, "outputs": {"/y": 1}}, publishers, subscribers) == \
        ["student: /b in 0/1"]


def test_a_node_counts_the_peers_its_readers_and_writers_matched() -> None:
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("graph_match_test", context=ctx)
        node.create_subscription(Empty, "/graph_match_test/x", lambda _m: None, graph_qos())
        assert matched_endpoints(node)["inputs"]["/graph_match_test/x"] == 0
        node.create_publisher(Empty, "/graph_match_test/x", graph_qos())
        exe = rclpy.executors.SingleThreadedExecutor(context=ctx)
        exe.add_node(node)
        both = lambda: (matched_endpoints(node)["inputs"]["/graph_match_test/x"],  # noqa: E731
                        matched_endpoints(node)["outputs"]["/graph_match_test/x"])
        for _ in range(200):
            if both() == (1, 1):
                break
            exe.spin_once(timeout_sec=0.01)
        assert both() == (1, 1)
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)
