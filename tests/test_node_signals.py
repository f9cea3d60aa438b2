"""An idle node (no input arriving) stops on SIGTERM or Ctrl-C within a second, with exit 0.

Ctrl-C pressed again and again while the node is shutting down (or a launcher's SIGINT arriving next
to a terminal's) must not turn the clean stop into a crash either, and a signal that lands while the
main thread holds the rclpy context's lock (inside any ``ok()``) must not deadlock the node.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rtl_common.processes import NodeProcess, confined_env
from rtl_common.ros import SignalStop


def _idle_node() -> NodeProcess:
    proc = NodeProcess("idle_student", "rtl_locomotion.scripted_student_node", {"kind": "zero"})
    time.sleep(4.0)                     # up and idle: nothing publishes /state/error
    assert proc.alive(), proc.output()
    return proc


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_idle_node_stops_on_signal(sig: signal.Signals) -> None:
    proc = _idle_node()
    try:
        t0 = time.monotonic()
        os.kill(proc.pid, sig)
        code = proc.proc.wait(timeout=5)
        assert code == 0 and time.monotonic() - t0 < 1.5, (code, proc.output())
    except subprocess.TimeoutExpired:
        raise AssertionError(f"the idle node ignored {sig.name}") from None
    finally:
        proc.stop()


def test_repeated_ctrl_c_still_stops_cleanly() -> None:
    proc = _idle_node()
    try:
        end = time.monotonic() + 3.0
        while proc.alive() and time.monotonic() < end:
            try:
                os.kill(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                break
            time.sleep(0.002)
        code = proc.proc.wait(timeout=5)
        assert code == 0, (code, proc.output())
    finally:
        proc.stop()


_SIGNAL_UNDER_LOCK = """
import os, signal, threading
from rclpy.node import Node
from rtl_common.ros import run_node

class Holder(Node):
    def __init__(self):
        super().__init__("signal_under_lock")
        self.sent = False
        self.create_timer(0.05, self.tick)

    def tick(self):
        if self.sent:
            return
        self.sent = True
        lock = self.context._lock          # what rclpy's Context.ok() and try_shutdown() take
        assert type(lock) is type(threading.Lock()), type(lock)
        with lock:
            os.kill(os.getpid(), signal.SIGTERM)
            for _ in range(100000):        # the Python handler runs here, on this thread, lock held
                pass
        print("released the lock", flush=True)

    def close(self):
        print("closed", flush=True)

raise SystemExit(run_node(Holder))
"""


def test_a_signal_while_the_context_lock_is_held_stops_cleanly(tmp_path: Path) -> None:
    script = tmp_path / "signal_under_lock.py"
    script.write_text(_SIGNAL_UNDER_LOCK)
    proc = subprocess.Popen([sys.executable, str(script)], env=confined_env(None), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        raise AssertionError(f"the node deadlocked in its signal handler:\n{out}") from None
    assert proc.returncode == 0, out
    assert "released the lock" in out and "closed" in out, out


def test_signal_stop_sets_a_flag_and_puts_the_handlers_back() -> None:
    running = [True]
    before = signal.getsignal(signal.SIGTERM)
    with SignalStop(lambda: running[0], signals=("SIGTERM",)) as stop:
        assert stop.ok() and stop.requested is None
        os.kill(os.getpid(), signal.SIGTERM)      # the handler runs at the next bytecode, here
        for _ in range(1000):
            pass
        assert stop.requested == "SIGTERM" and not stop.ok()
        os.kill(os.getpid(), signal.SIGTERM)      # a second one changes nothing
        for _ in range(1000):
            pass
        assert stop.requested == "SIGTERM"
    assert signal.getsignal(signal.SIGTERM) is before
    with SignalStop(lambda: running[0], signals=("SIGTERM",), ignore_after=True) as stop:
        running[0] = False                          # the context went down: not ok, nothing requested
        assert not stop.ok() and stop.requested is None
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    signal.signal(signal.SIGTERM, before)
