"""Helpers for the fault-injection suite: one real launch over DDS per case, read back from its bag.

A case is the runtime graph (wild world, lockstep, the shipped student frozen) with changes: fault
relays between a producer and its consumers, node parameters, a custom world (pushes), or an action
on a running process (SIGKILL by PID, a /sim/pause). The launcher runs as a child process; this
module reads its output, acts at a given sim time, and then reads the run's bags.
"""
from __future__ import annotations

import copy
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
import yaml

from rtl_common.dds import confined_env

REPO = Path(__file__).resolve().parents[2]
PROFILES = REPO / "ros2_ws/src/rtl_bringup/rtl_bringup/config/profiles"
WORLDS = REPO / "ros2_ws/src/rtl_sim_bridge/rtl_sim_bridge/config/worlds"
ACCEL = "geometry_msgs/msg/AccelStamped"
DURATION_S = 9.0           # sim s after arming, which is tick 0 (`start: paused`)
# what the bridge, the sensing, navigation and leg controller nodes log when a wait for a tick's input runs out
WAIT_RAN_OUT = re.compile(r"lockstep: no command for|for this tick within the wait|no cloud for t=")
FAULT_AT_S = 6.5           # sim s: 6.5 s into the walk (before the repeatable start, arming came at 1.3-7.8 s)


def base_profile() -> dict[str, Any]:
    """The runtime profile with the shipped student frozen and optional (its death is survivable), the
    world's push schedule off (``world_with_pushes`` plus ``pushes: true`` puts one back), and the
    repeatable start: the sim waits, paused, for the graph, and the robot walks from tick 0, so a fault at
    a sim time meets the walk at the same point in every run."""
    prof = yaml.safe_load((PROFILES / "runtime.yaml").read_text())
    prof["start"] = "paused"
    for n in prof["nodes"]:
        if n["name"] == "student":
            n["params"] = {"learn": False}
            n.pop("takes", None)
            n["required"] = False
        if n["name"] == "coordinator":
            # lockstep waits for a late student; 0.2 s (not 1 s) keeps a student at the wrong rate from
            # costing a second of wall time per missing tick
            n.setdefault("params", {})["student_wait_s"] = 0.2
    # the fault is the only disturbance (the world's push at 12 s would land in the longer runs)
    node(prof, "sim_bridge").setdefault("params", {})["overrides"] = "{pushes: false}"
    prof["duration_s"] = DURATION_S
    return prof


def node(prof: dict[str, Any], name: str) -> dict[str, Any]:
    return next(n for n in prof["nodes"] if n["name"] == name)


def add_relay(prof: dict[str, Any], producer: str, topics: list[tuple[str, str]], fault: dict[str, Any],
              consumer: str | None = None) -> None:
    """Put a fault relay on ``topics`` ([(topic, type)]): the producer's output (or, with ``consumer``, that
    node's input) is remapped to ``/fault/<topic>`` and relayed back through the fault."""
    target = node(prof, consumer or producer)
    remaps = target.setdefault("remaps", {})
    ins, outs = [], []
    for topic, _ in topics:
        private = "/fault" + topic
        remaps[topic] = private
        ins.append(topic if consumer else private)
        outs.append(private if consumer else topic)
    relay = {"name": f"fault_{producer}", "module": "rtl_bringup.fault_relay_node",
             "params": {"inputs": ",".join(ins), "outputs": ",".join(outs), "types": ",".join(t for _, t in topics),
                        "fault": yaml.safe_dump(fault, default_flow_style=True).strip()}}
    idx = prof["nodes"].index(target)
    prof["nodes"].insert(idx, relay)
    if not consumer:
        # the health check watches the producer's own output: on a loaded machine the launch has armed
        # after FAULT_AT_S (7.4 s), and a fault that already drops the topic must not fail the start-up
        health = prof.setdefault("health", {}).setdefault("topics", {})
        for topic, _ in topics:
            if topic in health:
                health["/fault" + topic] = health.pop(topic)


def world_with_pushes(tmp: Path, pushes: list[dict[str, Any]]) -> str:
    """A copy of the wild world with a push schedule; returns its path (the profile's ``world``)."""
    world = yaml.safe_load((WORLDS / "wild.yaml").read_text())
    world["pushes"] = pushes
    path = tmp / "wild_push.yaml"
    path.write_text(yaml.safe_dump(world))
    return str(path)


@dataclass
class Run:
    """A finished case: the launcher's exit code and output, and the bags it left."""

    rc: int
    out: str
    bag: Path | None
    coordinator_log: Path | None
    pids: dict[str, int] = field(default_factory=dict)
    acted_at: float | None = None          # sim s at which the test's action ran
    duration_s: float = DURATION_S         # sim s after arming the profile asked for
    until_s: float | None = None           # sim s at which the test stopped the launch (SIGINT), if it did
    progress: list[tuple[float, float]] = field(default_factory=list)  # (wall monotonic s, sim s) as printed

    def sim_time_before(self, wall_s: float, sim_s: float) -> float:
        """The sim s the launcher had printed ``wall_s`` wall seconds before it printed ``sim_s``."""
        at = next(w for w, s in self.progress if s >= sim_s)
        return max((s for w, s in self.progress if w <= at - wall_s), default=0.0)

    @property
    def armed_at(self) -> float:
        """Sim s at which the launcher armed the leg controller (inf if it did not)."""
        m = re.search(r"\[launch\] armed at sim time ([0-9.]+) s", self.out)
        return float(m.group(1)) if m else float("inf")

    def tail(self) -> str:
        return self.out[-4000:]

    def expired_waits(self) -> list[str]:
        """The nodes' lines saying a lockstep wait ran out (each makes the run depend on the wall clock)."""
        return [ln.strip() for ln in self.out.splitlines() if WAIT_RAN_OUT.search(ln)]


def launch(tmp: Path, prof: dict[str, Any], act_at_s: float | None = None,
           act: Callable[[dict[str, int]], None] | None = None, timeout_s: float = 240.0,
           until_s: float | None = None) -> Run:
    """Run the profile through ``rtl launch``; call ``act(pids)`` once sim time passes ``act_at_s``
    (read from the launcher's progress, i.e. within about 0.1 s of wall time).

    ``until_s``: stop the launch (SIGINT, its Ctrl-C) once sim time passes this: for a fault later than
    ``duration_s`` allows for; ``duration_s`` is then only a backstop (a profile with ``start: running``
    arms at 1.3-7.8 s, whenever its health check passes)."""
    prof = copy.deepcopy(prof)
    if until_s is not None:
        prof["duration_s"] = max(float(prof["duration_s"]), until_s + 10.0)
    prof["output_dir"] = str(tmp / "runs")
    path = tmp / "profile.yaml"
    path.write_text(yaml.safe_dump(prof, sort_keys=False))
    env = confined_env()
    env["PYTHONUNBUFFERED"] = "1"
    proc = subprocess.Popen([sys.executable, "-m", "rtl_bringup.cli", "launch", str(path), "--progress", "0.1"],
                            env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                            start_new_session=True)
    lines: list[str] = []
    pids: dict[str, int] = {}
    state: dict[str, Any] = {"acted_at": None, "stopped": False, "progress": []}

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.append(line)
            m = re.search(r"\[launch\] started (\S+) \(pid (\d+)\)", line)
            if m:
                pids[m.group(1)] = int(m.group(2))
            m = re.search(r"\[launch\] sim time ([0-9.]+) s", line)
            if m:
                state["progress"].append((time.monotonic(), float(m.group(1))))
            if m and act is not None and state["acted_at"] is None and act_at_s is not None \
                    and float(m.group(1)) >= act_at_s:
                state["acted_at"] = float(m.group(1))
                act(pids)
            if m and until_s is not None and not state["stopped"] and float(m.group(1)) >= until_s:
                state["stopped"] = True
                os.kill(proc.pid, signal.SIGINT)

    reader = threading.Thread(target=pump, daemon=True)
    reader.start()
    try:
        rc = proc.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        rc = -999
    reader.join(timeout=5)
    runs = tmp / "runs"
    dirs = sorted(p for p in runs.iterdir() if p.is_dir()) if runs.is_dir() else []
    bag = next((p for p in dirs if not p.name.endswith(("-coordinator", "-student"))), None)
    own = next((p for p in dirs if p.name.endswith("-coordinator")), None)
    return Run(rc, "".join(lines), bag, own, pids, state["acted_at"], float(prof["duration_s"]), until_s,
               state["progress"])


def kill(name: str, sig: int = signal.SIGKILL) -> Callable[[dict[str, int]], None]:
    def act(pids: dict[str, int]) -> None:
        os.kill(pids[name], sig)
    return act


# --- reading a run back ---------------------------------------------------------------------

@dataclass
class Readback:
    """What the assertions need from a run's bag."""

    t: np.ndarray                  # ground-truth stamps, s
    height: np.ndarray             # base height above the ground under it, m
    rpy: np.ndarray
    armed_at: float
    status_t: np.ndarray
    reasons: list[str]
    modes: list[str]
    applied: np.ndarray            # (n, 6) applied actions
    teacher: np.ndarray            # (n, 6) the teacher's candidates
    certified: np.ndarray
    clock: np.ndarray              # /clock stamps, s
    counts: dict[str, int]
    nav_status: list[tuple[float, str, str]]
    teacher_levels: list[str]
    errors: np.ndarray             # (n, 10) e of each decision
    activations: np.ndarray        # (n,) the coordinator's patch count at each decision

    def fall_time(self) -> float | None:
        from rtl_bringup.metrics import detect_fall

        after = self.t >= self.armed_at
        return detect_fall(self.t[after], self.height[after], self.rpy[after])

    def teacher_acts_after(self, t0: float) -> bool:
        """True if from ``t0`` on the student never acts and the teacher's action is the applied one."""
        after = self.status_t >= t0 - 1e-9
        plain = [r for r, a in zip(self.reasons, after) if a and r in ("student", "nominal")]
        return not plain and bool(np.allclose(self.applied[after], self.teacher[after], atol=1e-9))

    def teacher_ticks_between(self, t0: float, t1: float) -> int:
        """Ticks in [t0, t1) whose applied action is the teacher's."""
        inside = (self.status_t >= t0 - 1e-9) & (self.status_t < t1 - 1e-9)
        return int(np.sum(np.isclose(self.applied[inside], self.teacher[inside], atol=1e-9).all(axis=1)))

    def reasons_after(self, t0: float) -> list[str]:
        return [r for t, r in zip(self.status_t, self.reasons) if t >= t0 - 1e-9]

    def outside_s_late(self, teacher_profile: str) -> list[float]:
        """Stamps (s) of the decisions whose ``e`` lies outside S (``teacher_profile``'s sets) on a tick
        that does not start a patch (the patch count did not rise): what `rtl teacher stress` counts as
        S-late. Issue 5 allows e outside S only on the first tick of a trigger."""
        from rtl_locomotion.teacher_model import REGION_OUTSIDE, load_teacher_config

        sets = load_teacher_config(teacher_profile).teacher_sets()
        started = np.diff(self.activations, prepend=0) > 0
        return [float(t) for t, e, new in zip(self.status_t, self.errors, started)
                if not new and sets.region(e) == REGION_OUTSIDE]


def read_run(bag: Path, world: str = "wild", seed: int = 0) -> Readback:
    """Read the ground truth, the coordinator's decisions and the counts back; every message of every
    topic is deserialised once (a message that does not decode fails the case)."""
    from rclpy.serialization import deserialize_message

    from rtl_bringup.bag import info, iter_messages, message_class
    from rtl_bringup.metrics import heights_above_ground
    from rtl_common.geometry import quat_to_rpy
    from rtl_common.ros_convert import accel_to_array, odom_arrays, seconds_of
    from rtl_sim_bridge.world import generate_world, load_world_config

    classes: dict[str, Any] = {}
    odom, status, clock, nav, levels = [], [], [], [], []
    for topic, type_name, data, _ in iter_messages(bag):
        cls = classes.setdefault(type_name, message_class(type_name))
        msg = deserialize_message(data, cls)
        if topic == "/sim/ground_truth/odom":
            odom.append(msg)
        elif topic == "/locomotion/status":
            status.append(msg)
        elif topic == "/clock":
            clock.append(seconds_of(msg.clock))
        elif topic == "/locomotion/teacher/patch":
            if msg.patch_active:
                levels.append(msg.level)
        elif topic == "/nav/status":
            nav.append((seconds_of(msg.header.stamp), msg.status, msg.reason))
    wcfg = load_world_config(world)
    w = generate_world(wcfg, seed)
    arrays = [odom_arrays(m) for m in odom]
    t = np.array([seconds_of(m.header.stamp) for m in odom])
    pos = np.array([a[0] for a in arrays]).reshape(-1, 3)
    rpy = np.array([quat_to_rpy(a[1]) for a in arrays]).reshape(-1, 3)
    st = np.array([seconds_of(s.header.stamp) for s in status])
    modes = [s.mode for s in status]
    armed = [tt for tt, s in zip(st, status) if s.mode != "stand"]
    meta = info(bag)
    return Readback(t=t, height=heights_above_ground(pos, w.ground_height), rpy=rpy,
                    armed_at=float(armed[0]) if armed else float("inf"), status_t=st,
                    reasons=[s.reason for s in status], modes=modes,
                    applied=np.array([accel_to_array(s.applied_action) for s in status]).reshape(-1, 6),
                    teacher=np.array([accel_to_array(s.teacher_action) for s in status]).reshape(-1, 6),
                    certified=np.array([s.certified for s in status], dtype=bool), clock=np.array(clock),
                    counts={k: v["count"] for k, v in meta["topics"].items()}, nav_status=nav,
                    teacher_levels=levels, errors=np.array([list(s.e) for s in status]).reshape(-1, 10),
                    activations=np.array([s.teacher_activations for s in status], dtype=np.int64))


def assert_common(run: Run, rb: Readback, t_fault: float, want_reasons: tuple[str, ...],
                  status_gap_s: float = 0.0) -> None:
    """Every case: ran to the end, no fall, the fault named by the coordinator (``want_reasons``; empty:
    named elsewhere), the bag complete (``status_gap_s``: decisions the fault itself prevented)."""
    assert rb.fall_time() is None, f"fell at {rb.fall_time()} s\n{run.tail()}"
    assert rb.clock.size and rb.clock[-1] >= t_fault + 2.0, (rb.clock[-1:], run.tail())
    if run.until_s is None:
        assert f"ran {run.duration_s:g} s of sim time: stopping" in run.out, run.tail()
    else:
        assert "SIGINT: stopping" in run.out and rb.clock[-1] >= run.until_s, (rb.clock[-1:], run.tail())
    after = rb.reasons_after(t_fault)
    named = [r for r in after if any(w in r for w in want_reasons)]
    assert named or not want_reasons, f"no tick after {t_fault} s names {want_reasons}: {sorted(set(after))}"
    assert np.all(np.isfinite(rb.applied)), "a non-finite action was applied"
    assert np.all(np.abs(rb.applied[:, :3]) <= 10.0 + 1e-6) and np.all(np.abs(rb.applied[:, 3:]) <= 20.0 + 1e-6)
    # the bag: no gap in /clock (lockstep: one stamp per 20 ms tick), one status per tick once armed
    gaps = np.diff(rb.clock)
    assert np.all(gaps > 0) and gaps.max() < 0.0201, f"/clock gaps up to {gaps.max():.3f} s"
    armed = rb.status_t[rb.status_t >= run.armed_at]          # from the launcher's arming on
    assert len(armed) > 100, (run.armed_at, run.tail())
    gap = float(np.diff(armed).max())
    if gap >= 0.0201 + status_gap_s and run.coordinator_log is not None:
        own = read_run(run.coordinator_log).status_t
        own_gap = float(np.diff(own[own >= run.armed_at]).max())
        raise AssertionError(f"status gaps up to {gap:.3f} s in the bag, {own_gap:.3f} s in the coordinator's log")
    assert gap < 0.0201 + status_gap_s + 1e-9, f"status gaps up to {gap:.3f} s"
    print(summary(rb, t_fault))


def summary(rb: Readback, t_fault: float) -> str:
    """One line of numbers for the case (printed; ``pytest -s`` shows them)."""
    armed = rb.t >= rb.armed_at
    after = rb.status_t >= t_fault - 1e-9
    teacher = np.isclose(rb.applied, rb.teacher, atol=1e-9).all(axis=1) & after
    first = rb.status_t[teacher][0] - t_fault if teacher.any() else float("nan")
    case = os.environ.get("PYTEST_CURRENT_TEST", "").split("::")[-1].split(" ")[0]
    return (f"[fault case {case}] min height {rb.height[armed].min():.3f} m, max tilt "
            f"{np.abs(rb.rpy[armed][:, :2]).max():.3f} rad, teacher on {teacher.sum()}/{after.sum()} ticks after "
            f"the fault, first {first * 1e3:.0f} ms after it, {sum(rb.counts.values())} messages in the bag")
