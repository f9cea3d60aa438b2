"""An idle node (no input arriving) stops on SIGTERM within a second, with exit 0."""
from __future__ import annotations

import os
import signal
import subprocess
import time

from rtl_common.processes import NodeProcess


def test_idle_node_stops_on_sigterm() -> None:
    proc = NodeProcess("idle_student", "rtl_locomotion.scripted_student_node", {"kind": "zero"})
    try:
        time.sleep(4.0)                     # up and idle: nothing publishes /state/error
        assert proc.alive(), proc.output()
        t0 = time.monotonic()
        os.kill(proc.pid, signal.SIGTERM)
        code = proc.proc.wait(timeout=5)
        assert code == 0 and time.monotonic() - t0 < 1.5, (code, proc.output())
    except subprocess.TimeoutExpired:
        raise AssertionError("the idle node ignored SIGTERM") from None
    finally:
        proc.stop()
