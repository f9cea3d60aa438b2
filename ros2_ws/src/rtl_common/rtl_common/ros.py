"""The one way rtl entry points start ROS: confine DDS first, then import and init rclpy."""
from __future__ import annotations

import signal
from typing import Any, Callable, Sequence

from rtl_common.dds import confine
from rtl_common.graph_match import serve_matched


SIGNAL_POLL_S = 0.25   # wall s: the longest an idle node takes to notice SIGTERM


class SignalStop:
    """SIGINT / SIGTERM as a flag: the handler only sets ``requested``, it takes no lock and calls no rclpy.

    A handler that shuts the rclpy context down itself can deadlock: Python runs it on the main thread
    between two bytecodes, and ``Context.try_shutdown`` takes the context's lock (a non-reentrant
    ``threading.Lock``) that the main thread holds inside every ``ok()`` the spin loop and the executor
    make. When the signal landed there, the node hung until SIGKILL (seen once in CI: a leg controller
    alive 10 s after the launcher's SIGINT). The loop polls :meth:`ok` and shuts the context down itself,
    outside any handler.

    Use as a context manager: the handlers are installed on entry; on exit both signals are ignored
    (``ignore_after=True``: a node stopping must not be killed by a second Ctrl-C as the interpreter
    finalises) or the previous handlers are put back.
    """

    SIGNALS = ("SIGINT", "SIGTERM")

    def __init__(self, running: Callable[[], bool], signals: Sequence[str] = SIGNALS,
                 ignore_after: bool = False) -> None:
        self.requested: str | None = None     # the name of the first signal received
        self._running = running
        self._signals = tuple(signals)
        self._ignore_after = ignore_after
        self._previous: dict[int, Any] = {}

    def ok(self) -> bool:
        """No signal received and ``running()`` (e.g. the context's ``ok``) still true."""
        return self.requested is None and self._running()

    def _handle(self, signum: int, _frame: Any) -> None:
        if self.requested is None:
            self.requested = signal.Signals(signum).name

    def __enter__(self) -> "SignalStop":
        for name in self._signals:
            sig = getattr(signal, name)
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *_: Any) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, signal.SIG_IGN if self._ignore_after else previous)


def run_node(make_node: Callable[[], Any], args: Sequence[str] | None = None) -> int:
    """Confine DDS, init rclpy, spin the node from ``make_node`` until shutdown; return exit code.

    The node also answers ``~/matched`` (:mod:`rtl_common.graph_match`).

    Ctrl-C and SIGTERM end the spin cleanly (exit 0) within ``SIGNAL_POLL_S`` plus the callback running
    at that moment; the node's ``close()`` is called if present, then the context is shut down.

    Both signals take one path, :class:`SignalStop`: the handler sets a flag and the spin loop sees it.
    rclpy's own SIGINT handler is not installed: it raises ``KeyboardInterrupt`` at whatever bytecode the
    main thread is on, which can be after the loop has ended (in ``close()`` or ``destroy_node()``),
    outside any ``try``.
    """
    confine()
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=list(args) if args is not None else None, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    with SignalStop(rclpy.ok, ignore_after=True) as stop:
        try:
            node = make_node()
            serve_matched(node)       # ~/matched: what resumes a paused sim asks first
            executor = _executor()
            executor.add_node(node)
            # spin_once with a timeout, not spin(): a Python signal handler only runs between bytecodes, so
            # an idle node blocked in spin() never saw SIGTERM (measured: alive an hour after `timeout` sent it)
            while stop.ok():
                executor.spin_once(timeout_sec=SIGNAL_POLL_S)
        except ExternalShutdownException:
            pass
        finally:
            if node is not None:
                close = getattr(node, "close", None)
                if callable(close):
                    close()
                node.destroy_node()
            rclpy.try_shutdown()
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
