"""`rtl launch`: bring-up, health check, arming, clean shutdown, a dying child, bad profiles."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

from rtl_common.dds import confined_env


def _launch(*args: str, pythonpath: str | None = None) -> subprocess.Popen:
    env = confined_env()
    env["PYTHONUNBUFFERED"] = "1"
    if pythonpath:        # a node module of the test's own
        env["PYTHONPATH"] = os.pathsep.join(p for p in (pythonpath, env.get("PYTHONPATH", "")) if p)
    return subprocess.Popen([sys.executable, "-m", "rtl_bringup.cli", "launch", *args], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)


def _read_until(proc: subprocess.Popen, pattern: str, timeout: float) -> tuple[str, bool]:
    """Read the launcher's output until a line matches (True) or it exits / times out (False)."""
    assert proc.stdout is not None
    out, end = [], time.monotonic() + timeout
    os.set_blocking(proc.stdout.fileno(), False)
    while time.monotonic() < end:
        line = proc.stdout.readline()
        if line:
            out.append(line)
            if re.search(pattern, line):
                return "".join(out), True
        elif proc.poll() is not None:
            break
        else:
            time.sleep(0.02)
    return "".join(out), False


def _finish(proc: subprocess.Popen, timeout: float = 60.0) -> str:
    assert proc.stdout is not None
    os.set_blocking(proc.stdout.fileno(), True)
    try:
        rest, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        rest, _ = proc.communicate()
        raise AssertionError(f"launcher did not exit:\n{rest[-3000:]}")
    return rest


def _child_pids(text: str) -> dict[str, int]:
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"started (\w+) \(pid (\d+)\)", text)}


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return Path(f"/proc/{pid}/stat").exists() and Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"


def test_full_graph_health_arm_and_sigterm_stops_cleanly() -> None:
    proc = _launch("default", "--no-record")
    text, armed = _read_until(proc, r"\[launch\] armed", 120.0)
    assert armed, f"no arming:\n{text[-3000:]}"
    assert "health check passed" in text
    for topic in ("/clock", "/state/odom", "/nav/reference", "/joint_commands"):
        assert topic in text.split("health check passed")[1].splitlines()[0]
    pids = _child_pids(text)
    assert set(pids) == {"sim_bridge", "sensing", "navigation", "leg_controller"}
    time.sleep(2.0)
    proc.send_signal(signal.SIGTERM)
    rest = _finish(proc)
    assert proc.returncode == 0, rest[-3000:]
    assert "SIGTERM: stopping" in rest
    stopped = re.search(r"stopped: (.*)", rest).group(1)
    assert stopped.startswith("leg_controller (0)"), f"the leg controller stops first, cleanly:\n{rest[-3000:]}"
    assert all(_gone(pid) for pid in pids.values()), "no child left behind"


def test_a_child_that_dies_stops_the_launch_nonzero_naming_it() -> None:
    proc = _launch("default", "--no-record")
    text, armed = _read_until(proc, r"\[launch\] armed", 120.0)
    assert armed, text[-3000:]
    pids = _child_pids(text)
    os.kill(pids["sensing"], signal.SIGKILL)
    rest = _finish(proc)
    assert proc.returncode == 1, rest[-3000:]
    assert "sensing exited with code -9" in rest
    assert all(_gone(pid) for pid in pids.values())


def test_stand_profile_runs_its_duration_and_exits_zero() -> None:
    proc = _launch("stand", "--no-record", "--duration", "2")
    rest = _finish(proc, timeout=120.0)
    assert proc.returncode == 0, rest[-3000:]
    assert "ran 2 s of sim time: stopping" in rest


def test_bad_profile_is_one_clear_line(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("mode: fast\nnodes: []\n")
    proc = _launch(str(bad))
    rest = _finish(proc)
    assert proc.returncode == 2
    lines = [line for line in rest.splitlines() if line.strip()]
    assert len(lines) == 1 and "bad.yaml: mode: must be one of" in lines[0], rest
    unknown = _launch("no_such_profile")
    rest = _finish(unknown)
    assert unknown.returncode == 2 and "no such profile" in rest and "Traceback" not in rest


def test_paused_start_waits_for_the_graph_then_runs_from_tick_0() -> None:
    proc = _launch("stand", "--no-record", "--duration", "2", "--start", "paused")
    rest = _finish(proc, timeout=120.0)
    assert proc.returncode == 0, rest[-3000:]
    # publishers first, then every node matched its topics' peers (the stand graph's nodes all answer),
    # and only then the sim runs
    steps = ("every health topic has a publisher (sim paused)", "every node matched its topics' peers",
             "sim resumed at sim time 0.00 s")
    assert all(step in rest for step in steps), rest[-3000:]
    assert [rest.index(step) for step in steps] == sorted(rest.index(step) for step in steps)
    assert "health check passed" in rest and "ran 2 s of sim time: stopping" in rest


def test_paused_start_names_a_topic_nobody_publishes(tmp_path: Path) -> None:
    prof = tmp_path / "silent.yaml"
    prof.write_text("mode: lockstep\nstart: paused\narm: false\nrecord: false\nduration_s: 2\n"
                    "health: {timeout_s: 6, topics: {/clock: 50, /nobody/publishes/this: 50}}\n"
                    "nodes:\n  - {name: sim_bridge, module: rtl_sim_bridge.bridge_node, takes: [world, seed, mode]}\n")
    proc = _launch(str(prof))
    rest = _finish(proc, timeout=120.0)
    assert proc.returncode == 3, rest[-3000:]
    assert "graph not up after 6 s (sim paused): no publisher of /nobody/publishes/this" in rest, rest[-3000:]
    assert "stopped: sim_bridge (0)" in rest


def test_paused_start_needs_lockstep() -> None:
    proc = _launch("stand", "--start", "paused", "--mode", "realtime")
    rest = _finish(proc)
    assert proc.returncode == 2
    assert "start: 'paused' needs mode: lockstep" in rest and "Traceback" not in rest, rest


_STUBBORN = """import signal, time
for sig in (signal.SIGINT, signal.SIGTERM):
    signal.signal(sig, signal.SIG_IGN)
print("stubborn: ignoring SIGINT and SIGTERM", flush=True)
while True:
    time.sleep(0.1)
"""


def test_a_child_that_must_be_killed_is_named(tmp_path: Path) -> None:
    (tmp_path / "stubborn_node.py").write_text(_STUBBORN)
    prof = tmp_path / "stubborn.yaml"
    prof.write_text("mode: realtime\narm: false\nrecord: false\nduration_s: 1\n"
                    "health: {timeout_s: 60, topics: {/clock: 50}}\n"
                    "nodes:\n  - {name: sim_bridge, module: rtl_sim_bridge.bridge_node, takes: [world, seed, mode]}\n"
                    "  - {name: stubborn, module: stubborn_node}\n")
    proc = _launch(str(prof), pythonpath=str(tmp_path))
    rest = _finish(proc, timeout=120.0)
    pids = _child_pids(rest)
    assert proc.returncode == 0 and "ran 1 s of sim time: stopping" in rest, rest[-3000:]
    assert "stubborn did not stop within 5 s of SIGINT nor 5 s of SIGTERM: killed (SIGKILL)" in rest, rest[-3000:]
    assert "sim_bridge did not stop" not in rest
    assert re.search(r"stopped: .*stubborn \(-9\)", rest) and "sim_bridge (0)" in rest, rest[-3000:]
    assert all(_gone(pid) for pid in pids.values()), "no child left behind"
