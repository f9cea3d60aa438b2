"""Start and stop node processes (ROS-free): confined environment, own process group, by PID.

Used by the demo, the benchmarks and the tests; every child gets the confined DDS environment
of :mod:`rtl_common.dds` and is stopped by its PID (SIGINT, then SIGTERM, then SIGKILL).
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
from pathlib import Path
from typing import IO, Sequence

from rtl_common.dds import confined_env


class NodeProcess:
    """One child process running ``python -m module`` with ROS arguments."""

    def __init__(self, name: str, module: str, params: dict[str, object] | None = None,
                 env: dict[str, str] | None = None, log: IO[str] | Path | None = None,
                 extra_args: Sequence[str] = (), remaps: dict[str, str] | None = None,
                 prefix: Sequence[str] = ()) -> None:
        """``remaps``: topic remappings ``{from: to}`` (``-r from:=to``); ``prefix``: a wrapper command
        that execs the node (e.g. ``ip netns exec NS``), so the PID stays the node's."""
        self.name = name
        args = [*prefix, sys.executable, "-m", module, *extra_args]
        ros_args = [a for k, v in (params or {}).items() for a in ("-p", f"{k}:={_ros_value(v)}")]
        ros_args += [a for k, v in (remaps or {}).items() for a in ("-r", f"{k}:={v}")]
        if ros_args:
            args += ["--ros-args", *ros_args]
        self.args = args
        self._log_path = log if isinstance(log, Path) else None
        self._sink = log if log is not None and not isinstance(log, Path) else None
        self.lines: list[str] = []
        self.stopped_by: str | None = None     # the last signal stop() sent
        child_env = confined_env(env)
        child_env["PYTHONUNBUFFERED"] = "1"
        self.proc = subprocess.Popen(args, env=child_env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, text=True, start_new_session=True)
        self._reader = threading.Thread(target=self._pump, daemon=True)
        self._reader.start()

    def _pump(self) -> None:
        assert self.proc.stdout is not None
        fh = self._log_path.open("a") if self._log_path else None
        for line in self.proc.stdout:
            self.lines.append(line.rstrip("\n"))
            if fh:
                fh.write(line)
                fh.flush()
            if self._sink is not None:
                self._sink.write(f"[{self.name}] {line}")
                self._sink.flush()
        if fh:
            fh.close()

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def output(self) -> str:
        return "\n".join(self.lines)

    def stop(self, timeout: float = 5.0) -> int | None:
        """Stop the child by PID: SIGINT, then SIGTERM, then SIGKILL, each ``timeout`` s apart; return its
        exit code. ``stopped_by`` names the last signal sent (None: it had already exited), so a caller
        can tell a child that had to be killed."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.proc.poll() is not None:
                break
            try:
                os.kill(self.proc.pid, sig)
            except ProcessLookupError:
                break
            self.stopped_by = sig.name
            try:
                self.proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                continue
        self._reader.join(timeout=2.0)
        return self.proc.poll()


def _ros_value(v: object) -> str:
    """A ROS parameter value as rcl parses it (YAML): strings single-quoted so they stay strings."""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return "'" + v.replace("'", "''") + "'"
    return str(v)


def stop_all(procs: Sequence[NodeProcess], timeout: float = 5.0) -> dict[str, int | None]:
    """Stop children in reverse start order; return their exit codes by name."""
    return {p.name: p.stop(timeout) for p in reversed(list(procs))}
