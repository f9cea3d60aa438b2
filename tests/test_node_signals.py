"""An idle node (no input arriving) stops on SIGTERM or Ctrl-C within a second, with exit 0.

Ctrl-C pressed again and again while the node is shutting down (or a launcher's SIGINT arriving next
to a terminal's) must not turn the clean stop into a crash either.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

from rtl_common.processes import NodeProcess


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
