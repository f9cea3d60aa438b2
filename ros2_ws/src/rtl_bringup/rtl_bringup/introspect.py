"""`rtl topic|node|bag ...`: inspect a running graph and bags the way ros2cli does.

    rtl topic list [-t] [-c] [--include-hidden-topics] [--timeout S]
    rtl topic echo TOPIC [--once] [--field f.g.h] [--timeout S] [--no-arr] [--no-str] [--truncate-length N]
    rtl topic hz TOPIC [--window N] [--duration S] [--timeout S]
    rtl topic info TOPIC [-v] [--timeout S]
    rtl node list [-a] [-c] [--timeout S]
    rtl bag info BAG
    rtl bag play BAG [--rate R] [--topics T ...] [--loop] [--no-clock] [--clock-hz HZ] [--delay S]

Without a daemon there is no cached graph: each command starts a hidden node
(``_rtl_cli_<pid>``), waits for discovery (``--timeout``, a clear error when the topic does
not appear) and answers. Errors are one line on stderr and exit code 1 (``RTL_DEBUG=1``
shows the traceback); argument errors exit 2, like ros2cli.
"""
from __future__ import annotations

import argparse
import array
import contextlib
import math
import os
import signal
import sys
import time
from collections import deque
from typing import Any, Callable, Iterator, Sequence

from rtl_common.dds import confine


class CliError(Exception):
    """A user-facing error: printed as one line, exit code 1."""


# --------------------------------------------------------------------------------------------
# Messages as YAML (what rosidl_runtime_py does for ros2 topic echo)
# --------------------------------------------------------------------------------------------

def message_to_dict(msg: Any, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False) -> dict[str, Any]:
    """A ROS message as nested plain dicts/lists/scalars, field order kept."""
    out: dict[str, Any] = {}
    for name, ftype in msg.get_fields_and_field_types().items():
        out[name] = _plain(getattr(msg, name), ftype, truncate_length, no_arr, no_str)
    return out


def _element_type(ftype: str) -> str:
    """'double' of 'sequence<double>', 'sequence<double, 5>' or 'double[3]'."""
    if ftype.startswith("sequence<"):
        return ftype[len("sequence<"):-1].split(",", 1)[0].strip()
    return ftype[:ftype.rindex("[")] if ftype.endswith("]") else ftype


def _plain(value: Any, ftype: str, truncate: int | None, no_arr: bool, no_str: bool) -> Any:
    if hasattr(value, "get_fields_and_field_types"):  # a nested message
        return message_to_dict(value, truncate, no_arr, no_str)
    if isinstance(value, str):
        if no_str:
            return f"<string length: <{len(value)}>>"
        return value[:truncate] + "..." if truncate is not None and len(value) > truncate else value
    if isinstance(value, (bytes, bytearray)) and ftype == "octet":  # one byte
        return value[0] if len(value) == 1 else list(value)
    if hasattr(value, "item") and not hasattr(value, "__len__"):  # numpy scalar
        return value.item()
    if isinstance(value, (list, tuple, array.array, bytes, bytearray)) or hasattr(value, "tolist"):
        if no_arr:
            if ftype.startswith("sequence<"):
                return f"<sequence type: {_element_type(ftype)}, length: {len(value)}>"
            return f"<array type: {ftype}>"
        items = list(value)
        cut = truncate is not None and len(items) > truncate
        elem = _element_type(ftype)
        items = [_plain(v, elem, truncate, no_arr, no_str) for v in (items[:truncate] if cut else items)]
        return items + ["..."] if cut else items
    return value


def to_yaml(value: Any) -> str:
    """YAML text of a plain value, block style like ros2 topic echo."""
    import yaml

    text = yaml.safe_dump(value, default_flow_style=False, sort_keys=False, allow_unicode=True, width=10**9)
    if text.endswith("\n...\n"):  # a bare scalar
        text = text[:-4]
    return text


def select_field(value: dict[str, Any], path: str, type_name: str) -> Any:
    """``value[f][g][h]`` for ``path`` 'f.g.h'; CliError naming the first bad part."""
    current: Any = value
    walked = []
    for part in path.split("."):
        if not isinstance(current, dict) or part not in current:
            where = ".".join(walked) or type_name
            raise CliError(f"invalid field '{path}': {where} has no field '{part}'")
        current = current[part]
        walked.append(part)
    return current


# --------------------------------------------------------------------------------------------
# The graph
# --------------------------------------------------------------------------------------------

def _absolute(topic: str) -> str:
    return topic if topic.startswith("/") else "/" + topic


def _hidden(name: str) -> bool:
    return any(part.startswith("_") for part in name.split("/") if part)


@contextlib.contextmanager
def graph_node() -> Iterator[Any]:
    """A hidden node in its own context, with ``spin_until(cond, timeout)`` and ``spin_for(s)``;
    Ctrl-C or SIGTERM raise KeyboardInterrupt out of them."""
    confine()
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    class CliNode(Node):
        def __init__(self, ctx: Any) -> None:
            super().__init__(f"_rtl_cli_{os.getpid()}", context=ctx, enable_rosout=False,
                             start_parameter_services=False)
            self.ctx = ctx
            self.exe = SingleThreadedExecutor(context=ctx)
            self.exe.add_node(self)

        def spin_until(self, cond: Callable[[], bool], timeout: float) -> bool:
            end = time.monotonic() + timeout
            while self.ctx.ok():
                if cond():
                    return True
                left = end - time.monotonic()
                if left <= 0:
                    return False
                self.exe.spin_once(timeout_sec=min(0.05, left))
            raise KeyboardInterrupt

        def spin_for(self, seconds: float) -> None:
            self.spin_until(lambda: False, seconds)

    def interrupt(*_: object) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, interrupt)  # SIGTERM ends a command like Ctrl-C
    ctx = Context()
    rclpy.init(context=ctx)
    node = CliNode(ctx)
    try:
        yield node
    finally:
        node.exe.shutdown(timeout_sec=1.0)
        node.destroy_node()
        ctx.try_shutdown()
        signal.signal(signal.SIGTERM, previous)


def settle(node: Any, timeout: float, minimum: float = 0.5, quiet: float = 0.5) -> None:
    """Spin until discovery has settled: another visible node is known (hidden ``_`` nodes, e.g. other
    `rtl` commands, do not count) and the graph (nodes, topics) has not changed for ``quiet`` s (at
    least ``minimum`` s in all). An empty graph waits ``timeout``."""
    start = time.monotonic()
    own = (node.get_name(), node.get_namespace())
    last: Any = None
    changed = start

    def stable() -> bool:
        nonlocal last, changed
        now = time.monotonic()
        nodes = tuple(sorted(n for n in node.get_node_names_and_namespaces() if tuple(n) != own))
        snap = (nodes, tuple((t, tuple(ts)) for t, ts in sorted(node.get_topic_names_and_types())))
        if snap != last:
            last, changed = snap, now
        visible = any(not str(name).startswith("_") for name, _ns in nodes)
        return visible and now - start >= minimum and now - changed >= quiet

    node.spin_until(stable, max(timeout, minimum))


def wait_for_topic(node: Any, topic: str, timeout: float, command: str, publishers: bool = True) -> str:
    """The type of ``topic`` once it is in the graph (with a publisher); CliError on timeout."""
    found: list[str] = []

    def present() -> bool:
        for name, types in node.get_topic_names_and_types():
            if name == topic and (not publishers or node.count_publishers(topic) > 0):
                found[:] = types
                return True
        return False

    if not node.spin_until(present, timeout):
        domain = os.environ.get("ROS_DOMAIN_ID", "0")
        what = "published" if publishers else "known"
        raise CliError(f"{command}: topic '{topic}' is not {what} (waited {timeout:g} s on ROS_DOMAIN_ID={domain})")
    return found[0]


def adapted_qos(node: Any, topic: str) -> Any:
    """A subscription QoS matching every publisher of ``topic`` (like ros2 topic echo/hz)."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    infos = node.get_publishers_info_by_topic(topic)
    qos = QoSProfile(depth=10)
    if infos and all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos):
        qos.reliability = ReliabilityPolicy.RELIABLE
    else:
        qos.reliability = ReliabilityPolicy.BEST_EFFORT
    if infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def _out(text: str) -> None:
    sys.stdout.write(text)
    sys.stdout.flush()


# --------------------------------------------------------------------------------------------
# rtl topic
# --------------------------------------------------------------------------------------------

def topic_list(args: argparse.Namespace) -> int:
    with graph_node() as node:
        settle(node, args.timeout)
        topics = [(t, ts) for t, ts in sorted(node.get_topic_names_and_types())
                  if args.include_hidden_topics or not _hidden(t)]
    if args.count_topics:
        _out(f"{len(topics)}\n")
    else:
        _out("".join(f"{t} [{', '.join(ts)}]\n" if args.show_types else f"{t}\n" for t, ts in topics))
    return 0


def topic_info(args: argparse.Namespace) -> int:
    topic = _absolute(args.topic)
    with graph_node() as node:
        type_name = wait_for_topic(node, topic, args.timeout, "rtl topic info", publishers=False)
        node.spin_for(0.3)  # the rest of the endpoints
        pubs = node.get_publishers_info_by_topic(topic)
        subs = node.get_subscriptions_info_by_topic(topic)
    types = sorted({i.topic_type for i in pubs + subs} | {type_name})
    if not args.verbose:
        _out(f"Type: {', '.join(types)}\nPublisher count: {len(pubs)}\nSubscription count: {len(subs)}\n")
        return 0
    text = f"Type: {', '.join(types)}\n\nPublisher count: {len(pubs)}\n\n"
    text += "".join(f"{info}\n\n" for info in pubs)
    text += f"Subscription count: {len(subs)}\n\n"
    text += "".join(f"{info}\n\n" for info in subs)
    _out(text)
    return 0


def topic_echo(args: argparse.Namespace) -> int:
    from rtl_bringup.bag import BagError, message_class

    topic = _absolute(args.topic)
    with graph_node() as node:
        type_name = wait_for_topic(node, topic, args.timeout, "rtl topic echo")
        try:
            cls = message_class(type_name)
        except BagError as exc:
            raise CliError(f"rtl topic echo: {exc}") from None
        opts = dict(truncate_length=None if args.truncate_length <= 0 else args.truncate_length,
                    no_arr=args.no_arr, no_str=args.no_str)
        if args.field:
            select_field(message_to_dict(cls(), **opts), args.field, type_name)  # fail before waiting
        received: list[Any] = []

        def on_msg(msg: Any) -> None:
            value: Any = message_to_dict(msg, **opts)
            if args.field:
                value = select_field(value, args.field, type_name)
            _out(to_yaml(value) + "---\n")
            received.append(True)

        node.create_subscription(cls, topic, on_msg, adapted_qos(node, topic))
        if args.once:
            if not node.spin_until(lambda: bool(received), args.timeout):
                raise CliError(f"rtl topic echo: no message on '{topic}' within {args.timeout:g} s")
            return 0
        while node.ctx.ok():
            node.spin_for(1.0)
    return 0


def hz_stats(times: Sequence[float]) -> tuple[float, float, float, float]:
    """(rate Hz, min, max, std dev of periods s) of arrival times, as ros2 topic hz reports."""
    periods = [b - a for a, b in zip(times, times[1:])]
    mean = sum(periods) / len(periods)
    std = math.sqrt(sum((p - mean) ** 2 for p in periods) / len(periods))
    return (1.0 / mean if mean > 0 else float("inf")), min(periods), max(periods), std


def topic_hz(args: argparse.Namespace) -> int:
    from rtl_bringup.bag import BagError, message_class

    topic = _absolute(args.topic)
    with graph_node() as node:
        type_name = wait_for_topic(node, topic, args.timeout, "rtl topic hz")
        try:
            cls = message_class(type_name)
        except BagError as exc:
            raise CliError(f"rtl topic hz: {exc}") from None
        times: deque[float] = deque(maxlen=args.window + 1)
        total = [0]

        def on_msg(_data: bytes) -> None:
            times.append(time.monotonic())
            total[0] += 1

        node.create_subscription(cls, topic, on_msg, adapted_qos(node, topic), raw=True)
        end = time.monotonic() + args.duration if args.duration else math.inf
        printed = 0
        while node.ctx.ok() and time.monotonic() < end:
            node.spin_for(min(1.0, max(0.0, end - time.monotonic())))
            if len(times) >= 2 and total[0] != printed:
                rate, lo, hi, std = hz_stats(list(times))
                _out(f"average rate: {rate:.3f}\n\tmin: {lo:.3f}s max: {hi:.3f}s std dev: {std:.5f}s "
                     f"window: {len(times) - 1}\n")
            else:
                _out("no new messages\n")
            printed = total[0]
        if args.duration and len(times) < 2:
            raise CliError(f"rtl topic hz: fewer than 2 messages on '{topic}' in {args.duration:g} s")
    return 0


# --------------------------------------------------------------------------------------------
# rtl node
# --------------------------------------------------------------------------------------------

def node_list(args: argparse.Namespace) -> int:
    with graph_node() as node:
        settle(node, args.timeout)
        names = sorted({(ns.rstrip("/") + "/" + name) for name, ns in node.get_node_names_and_namespaces()
                        if args.all or not name.startswith("_")})
    _out(f"{len(names)}\n" if args.count_nodes else "".join(f"{n}\n" for n in names))
    return 0


# --------------------------------------------------------------------------------------------
# rtl bag
# --------------------------------------------------------------------------------------------

def _size(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} GiB"


def _stamp(ns: int) -> str:
    secs = ns / 1e9
    local = time.strftime("%b %e %Y %H:%M:%S", time.localtime(secs))
    return f"{local}.{(ns // 1_000_000) % 1000:03d} ({secs:.9f})"


def bag_info(args: argparse.Namespace) -> int:
    from rtl_bringup.bag import info

    d = info(args.bag)
    if d["warning"]:
        print(f"warning: {d['warning']}", file=sys.stderr)
    width = max((len(t) for t in d["topics"]), default=0)
    lines = [
        f"Files:             {', '.join(d['files'])}",
        f"Bag size:          {_size(d['size_bytes'])}",
        "Storage id:        mcap",
        f"ROS Distro:        {d['ros_distro'] or 'unknown'}",
        f"Duration:          {d['duration_ns'] / 1e9:.9f}s",
        f"Start:             {_stamp(d['start_ns'])}",
        f"End:               {_stamp(d['end_ns'])}",
        f"Messages:          {d['message_count']}",
        f"Chunks:            {d['chunk_count']} ({d['compression']})" + ("" if d["complete"] else ", recovered"),
    ]
    for i, (topic, t) in enumerate(d["topics"].items()):
        label = "Topic information: " if i == 0 else " " * 19
        lines.append(f"{label}Topic: {topic:<{width}} | Type: {t['type']} | Count: {t['count']} | "
                     f"Serialization Format: {t['serialization_format']}")
    if not d["topics"]:
        lines.append("Topic information: ")
    _out("\n".join(lines) + "\n")
    return 0


def bag_play(args: argparse.Namespace) -> int:
    from rtl_bringup.bag import open_bag, play

    if args.rate <= 0 or args.clock_hz <= 0:
        raise CliError(f"rtl bag play: --rate and --clock-hz must be > 0 (got {args.rate:g}, {args.clock_hz:g})")
    bag = open_bag(args.bag)  # errors before any ROS start-up
    if bag.warning:
        print(f"warning: {bag.warning}", file=sys.stderr)
    n = play(bag, rate=args.rate, topics=args.topics, clock=not args.no_clock, loop=args.loop,
             delay=args.delay, clock_hz=args.clock_hz, log=lambda s: print(s, flush=True))
    print(f"published {n} messages", flush=True)
    return 0


# --------------------------------------------------------------------------------------------
# Entry points (wired in rtl_bringup.cli)
# --------------------------------------------------------------------------------------------

def _parser(prog: str) -> tuple[argparse.ArgumentParser, Any]:
    parser = argparse.ArgumentParser(prog=prog)
    return parser, parser.add_subparsers(dest="verb", metavar="VERB")


def _timeout(p: argparse.ArgumentParser, default: float) -> None:
    p.add_argument("--timeout", type=float, default=default,
                   help=f"seconds to wait for discovery (default {default:g})")


def topic_main(argv: list[str]) -> int:
    parser, sub = _parser("rtl topic")
    p = sub.add_parser("list", help="list topics")
    p.add_argument("-t", "--show-types", action="store_true", help="also show each topic's type")
    p.add_argument("-c", "--count-topics", action="store_true", help="only print the number of topics")
    p.add_argument("--include-hidden-topics", action="store_true")
    _timeout(p, 5.0)
    p.set_defaults(run=topic_list)
    p = sub.add_parser("echo", help="print messages of a topic")
    p.add_argument("topic")
    p.add_argument("--once", action="store_true", help="print one message and exit")
    p.add_argument("--field", help="print only this field, e.g. header.stamp")
    p.add_argument("--no-arr", action="store_true", help="print array sizes, not contents")
    p.add_argument("--no-str", action="store_true", help="print string lengths, not contents")
    p.add_argument("--truncate-length", type=int, default=128, help="longest array/string printed (0: all)")
    _timeout(p, 5.0)
    p.set_defaults(run=topic_echo)
    p = sub.add_parser("hz", help="print the rate of a topic")
    p.add_argument("topic")
    p.add_argument("--window", "-w", type=int, default=10000, help="periods in the statistics window")
    p.add_argument("--duration", type=float, default=None, help="stop after this many seconds")
    _timeout(p, 5.0)
    p.set_defaults(run=topic_hz)
    p = sub.add_parser("info", help="type and endpoints of a topic")
    p.add_argument("topic")
    p.add_argument("-v", "--verbose", action="store_true", help="node names and QoS of each endpoint")
    _timeout(p, 5.0)
    p.set_defaults(run=topic_info)
    return _dispatch(parser, argv, "rtl topic")


def node_main(argv: list[str]) -> int:
    parser, sub = _parser("rtl node")
    p = sub.add_parser("list", help="list nodes")
    p.add_argument("-a", "--all", action="store_true", help="also hidden nodes")
    p.add_argument("-c", "--count-nodes", action="store_true", help="only print the number of nodes")
    _timeout(p, 5.0)
    p.set_defaults(run=node_list)
    return _dispatch(parser, argv, "rtl node")


def bag_main(argv: list[str]) -> int:
    parser, sub = _parser("rtl bag")
    p = sub.add_parser("info", help="summary of a bag (directory or .mcap)")
    p.add_argument("bag")
    p.set_defaults(run=bag_info)
    p = sub.add_parser("play", help="publish a bag with its original timing")
    p.add_argument("bag")
    p.add_argument("--rate", "-r", type=float, default=1.0, help="playback speed factor")
    p.add_argument("--topics", nargs="+", default=None, help="only these topics")
    p.add_argument("--loop", "-l", action="store_true", help="start again at the end")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock")
    p.add_argument("--clock-hz", type=float, default=40.0, help="/clock rate for bags without /clock")
    p.add_argument("--delay", "-d", type=float, default=0.0, help="seconds to wait before the first message")
    p.set_defaults(run=bag_play)
    return _dispatch(parser, argv, "rtl bag")


def _dispatch(parser: argparse.ArgumentParser, argv: list[str], prog: str) -> int:
    args = parser.parse_args(argv)
    if not getattr(args, "run", None):
        parser.print_help()
        return 2
    from rtl_bringup.bag import BagError

    try:
        return int(args.run(args) or 0)
    except KeyboardInterrupt:
        return 0
    except (CliError, BagError) as exc:
        text = str(exc)
        print(text if text.startswith(prog) else f"{prog} {args.verb}: {text}", file=sys.stderr)
        return 1
    except Exception as exc:  # never a traceback for a user-facing command
        if os.environ.get("RTL_DEBUG"):
            raise
        print(f"{prog} {args.verb}: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 1
