"""Has DDS matched every node with every peer of its topics? (before a paused sim is resumed)

Seeing a node's endpoints in the ROS graph does not mean two other nodes have matched each other:
each pair of participants discovers the other on its own, and a reader and a writer each match the
other on their own side. A reliable, volatile writer sends nothing to a reader it has not matched yet,
even if that reader has matched it. On a loaded machine the student's first action reached the
coordinator up to 1.5 s of sim time after a resume that waited only for the endpoints to appear
(session 20), and until then the teacher had to act for a silent student.

So every node started by :func:`rtl_common.ros.run_node` answers ``~/matched`` (std_srvs/Trigger):
``message`` is a JSON object ``{"inputs": {topic: matched publishers}, "outputs": {topic: matched
subscribers}}`` from its own DDS readers and writers. :class:`MatchWatcher`, in the process that
resumes the sim (the launcher, a test's probe), compares those counts with the peers it sees in the
graph, and checks its own node's endpoints too.
"""
from __future__ import annotations

import json
import time
from typing import Any, Callable

SERVICE = "matched"
SERVICE_TYPE = "std_srvs/srv/Trigger"


def _fewest(endpoints: Any, count: str) -> dict[str, int]:
    out: dict[str, int] = {}
    for ep in endpoints:
        n = int(getattr(ep, count)())
        out[ep.topic_name] = min(n, out.get(ep.topic_name, n))
    return out


def matched_endpoints(node: Any) -> dict[str, dict[str, int]]:
    """``{"inputs": {topic: publishers matched}, "outputs": {topic: subscribers matched}}`` of ``node``'s
    own readers and writers (the fewest, for a topic with more than one)."""
    return {"inputs": _fewest(node.subscriptions, "get_publisher_count"),
            "outputs": _fewest(node.publishers, "get_subscription_count")}


def serve_matched(node: Any) -> Any:
    """Create ``~/matched`` on ``node``; returns the service."""
    from std_srvs.srv import Trigger

    def answer(_req: Any, res: Any) -> Any:
        res.success = True
        res.message = json.dumps(matched_endpoints(node), sort_keys=True)
        return res

    return node.create_service(Trigger, f"~/{SERVICE}", answer)


def unmatched(node_name: str, matched: dict[str, dict[str, int]], publishers: dict[str, list[str]],
              subscribers: dict[str, list[str]]) -> list[str]:
    """``"node: topic in|out matched/seen"`` for every topic where ``node_name``'s readers matched fewer
    publishers than ``publishers`` (topic -> the publishing nodes seen in the graph) lists, or its writers
    fewer subscribers than ``subscribers`` lists; its own endpoints are not counted."""
    out = []
    for side, seen in (("inputs", publishers), ("outputs", subscribers)):
        for topic, n in sorted(matched.get(side, {}).items()):
            want = sum(1 for peer in seen.get(topic, []) if peer != node_name)
            if n < want:
                out.append(f"{node_name}: {topic} {'in' if side == 'inputs' else 'out'} {n}/{want}")
    return out


class MatchWatcher:
    """Asks every node's ``~/matched`` through the caller's node ``node``, and checks that node's
    own endpoints too; ``spin(seconds)`` spins the caller's executor."""

    def __init__(self, node: Any, spin: Callable[[float], None]) -> None:
        self.node = node
        self.spin = spin
        self._clients: dict[str, Any] = {}

    def services(self) -> dict[str, str]:
        """``{node name: service name}`` of the nodes that answer ``~/matched``."""
        out = {}
        for name, types in self.node.get_service_names_and_types():
            if name.endswith(f"/{SERVICE}") and SERVICE_TYPE in types:
                out[name[: -len(SERVICE) - 1].rsplit("/", 1)[-1]] = name
        return out

    def check(self, timeout_s: float = 2.0) -> tuple[int, list[str]]:
        """(how many nodes answered, what is still unmatched) after one round of questions."""
        from std_srvs.srv import Trigger

        futures = {}
        for node_name, srv in self.services().items():
            client = self._clients.get(srv) or self._clients.setdefault(srv, self.node.create_client(Trigger, srv))
            if client.service_is_ready():
                futures[node_name] = client.call_async(Trigger.Request())
        end = time.monotonic() + timeout_s
        while not all(f.done() for f in futures.values()) and time.monotonic() < end:
            self.spin(0.02)
        answers = {self.node.get_name(): matched_endpoints(self.node)}
        for node_name, future in futures.items():
            if future.done() and future.result() is not None:
                answers[node_name] = json.loads(future.result().message)
        missing = []
        for node_name, matched in answers.items():
            pubs = {t: [i.node_name for i in self.node.get_publishers_info_by_topic(t)] for t in matched["inputs"]}
            subs = {t: [i.node_name for i in self.node.get_subscriptions_info_by_topic(t)] for t in matched["outputs"]}
            missing += unmatched(node_name, matched, pubs, subs)
        return len(answers) - 1, missing

    def wait(self, nodes: int, timeout_s: float) -> list[str]:
        """Wait until at least ``nodes`` nodes answer and no endpoint is unmatched; return what was still
        unmatched at the timeout (``[]``: all matched)."""
        end = time.monotonic() + timeout_s
        missing = ["no node answered ~/matched"]
        while time.monotonic() < end:
            answered, missing = self.check(min(2.0, max(0.1, end - time.monotonic())))
            if answered < nodes:
                missing = [f"{answered} of {nodes} nodes answered ~/matched"] + missing
            elif not missing:
                return []
            self.spin(0.1)
        return missing
