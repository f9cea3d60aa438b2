"""The one way rtl entry points start ROS: confine DDS first, then import and init rclpy."""
from __future__ import annotations

from typing import Any, Callable, Sequence

from rtl_common.dds import confine
from rtl_common.graph_match import serve_matched


SIGNAL_POLL_S = 0.25   # wall s: the longest an idle node takes to notice SIGTERM


def run_node(make_node: Callable[[], Any], args: Sequence[str] | None = None) -> int:
    """Confine DDS, init rclpy, spin the node from ``make_node`` until shutdown; return exit code.

    The node also answers ``~/matched`` (:mod:`rtl_common.graph_match`).

    Ctrl-C and SIGTERM end the spin cleanly (exit 0, also when a callback running at that moment fails
    because the context is gone); the node's ``close()`` is called if present.

    Both signals take one path: a Python handler shuts the context down and the spin loop sees it.
    rclpy's own SIGINT handler is not installed: it also raises ``KeyboardInterrupt`` at whatever
    bytecode the main thread is on, which can be after the loop has ended (in ``close()`` or
    ``destroy_node()``), outside any ``try``.
    """
    confine()
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
    node = None

    def stop(*_: Any) -> None:
        # later signals are ignored first: Ctrl-C held down re-entered this handler inside try_shutdown
        # until the interpreter's recursion limit (RecursionError, exit -2)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        rclpy.try_shutdown()

    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, stop)
    try:
        node = make_node()
        serve_matched(node)       # ~/matched: what resumes a paused sim asks first
        executor = _executor()
        executor.add_node(node)
        # spin_once with a timeout, not spin(): a Python signal handler only runs between bytecodes, so an
        # idle node blocked in spin() never saw SIGTERM (measured: alive an hour after `timeout` sent it)
        while rclpy.ok():
            executor.spin_once(timeout_sec=SIGNAL_POLL_S)
    except ExternalShutdownException:
        pass
    except Exception:  # noqa: BLE001
        if rclpy.ok():
            raise
        # a callback that was running when Ctrl-C / SIGTERM shut the context down (e.g. publishing on a
        # publisher that is already invalid): that is the shutdown we asked for, not a failure
    finally:
        if node is not None:
            close = getattr(node, "close", None)
            if callable(close):
                close()
            node.destroy_node()
        rclpy.try_shutdown()
        # stopped: a later signal must not kill the interpreter as it exits (Python's finalisation puts
        # back SIG_DFL for the handlers it installed, not for an ignored signal)
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
    return 0


def _executor() -> Any:
    """The single-threaded executor; ``RTL_EXECUTOR=events`` opts into rclpy's EventsExecutor.

    The events executor is cheaper per message, but in this rclpy (7.1) our nodes spun by it
    received no subscription callbacks in tests, so it is not the default.
    """
    import os

    if os.environ.get("RTL_EXECUTOR") == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


GRAPH_QOS_DEPTH = 100   # messages a reliable writer keeps for a slow reader: 2 s at 50 Hz


def graph_qos() -> "object":
    """The QoS of the graph's topics: reliable, keep last ``GRAPH_QOS_DEPTH``.

    The depth matters on the writer's side: a reliable writer overwrites samples that a reader has
    not acknowledged once its history is full, and the reader never gets them. With depth 10 a
    recorder that stalled for 0.2 s of wall time on a loaded machine (lockstep runs as fast as the
    graph) lost a /clock message; 100 rides out a 2 s stall at 50 Hz."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    return QoSProfile(depth=GRAPH_QOS_DEPTH, reliability=ReliabilityPolicy.RELIABLE)
