"""Distributed student: the student on "host B", the rest of the graph on "host A", a link between.

Two network namespaces of this test's own, joined by a veth pair (198.18.0.1/30 in A, 198.18.0.2/30
in B; no end, no address in the root namespace) stand for two machines. DDS uses the multi-host
opt-in of :mod:`rtl_common.dds` (``RTL_DDS_INTERFACES`` / ``RTL_DDS_PEERS``): unicast discovery on
the veth only. The student host also sets ``RTL_DDS_SHM=0``: namespaces share /dev/shm, and Fast DDS
would otherwise carry the data over shared memory past the cut link.

A runs the sim bridge (flat world, lockstep), sensing, teacher, coordinator and leg controller, and
a probe: this file run as a script inside A (``--probe``), which arms the leg controller, lets the
student walk the robot, takes the link down (``ip link set <veth> down`` in A) for a few seconds,
brings it back, and writes what it saw as JSON. The test then checks: the student acted before the
cut; the coordinator gave the robot to the teacher within two ticks of the last student action; no
fall; the student took over again soon after the link came back.

What the coordinator node reports on a cut: the tick after the last student action reads
``student_held`` (the latest action, stamped one tick earlier, is within ``stale_after_s``: it is
applied once more; up to session 19 this tick read ``student``), the next ``student_stale``, with
the teacher acting from then on. Both ``student`` and ``student_held`` are accepted for the bridged tick.
"""
from __future__ import annotations

from rtl_common.dds import confine

confine()  # before anything imports rclpy (this file also runs as the probe script)

import argparse  # noqa: E402
import collections  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any, Iterator  # noqa: E402

import pytest  # noqa: E402

ADDR_A, ADDR_B = "198.18.0.1", "198.18.0.2"   # benchmarking range (RFC 2544), never routed here
CUT_S = 2.5                 # wall seconds the link stays down
TAKEOVER_TIMEOUT_S = 15.0   # wall seconds after the restore for the student to act again
MISSING = ("student_missing", "student_stale")   # the coordinator's reasons for "no usable student action"


# ----------------------------------------------------------------------------------------------
# The probe: runs inside namespace A (python this_file --probe OUT --veth IFACE)

def _tilt(q: Any) -> float:
    """max(|roll|, |pitch|) of a quaternion message."""
    roll = math.atan2(2 * (q.w * q.x + q.y * q.z), 1 - 2 * (q.x * q.x + q.y * q.y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (q.w * q.y - q.z * q.x))))
    return max(abs(roll), abs(pitch))


def _run_probe(out: Path, veth: str) -> int:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # tests/: ros_graph
    from geometry_msgs.msg import AccelStamped
    from nav_msgs.msg import Odometry
    from std_srvs.srv import SetBool

    from ros_graph import probe
    from rtl_common.ros_convert import accel_to_array, seconds_of
    from rtl_interfaces.msg import CoordinatorStatus, TrackingError

    result: dict[str, Any] = {"ok": False, "stage": "discovery"}

    def dump() -> None:
        out.write_text(json.dumps(result))

    with probe("distributed_probe") as p:
        p.listen("/locomotion/status", CoordinatorStatus)
        p.listen("/locomotion/student/action", AccelStamped)
        p.listen("/sim/ground_truth/odom", Odometry)
        p.listen("/state/error", TrackingError)
        pause = p.create_client(SetBool, "/sim/pause")
        arm = p.create_client(SetBool, "/locomotion/arm")
        status = p.msgs["/locomotion/status"]
        t_start = time.monotonic()
        up = p.spin_until(lambda: pause.service_is_ready() and arm.service_is_ready()
                          and p.count_publishers("/locomotion/student/action") >= 1
                          and p.count_publishers("/joint_commands") >= 1
                          and p.count_subscribers("/state/error") >= 3, 60.0)
        result["discovery_s"] = time.monotonic() - t_start
        if not up:
            result["error"] = "graph did not come up (student across the link not discovered?)"
            dump()
            return 1
        p.spin_for(1.0)   # let every participant finish matching, not only this probe
        result["stage"] = "arm"
        for client, value in ((arm, True), (pause, False)):
            fut = client.call_async(SetBool.Request(data=value))
            if not p.spin_until(fut.done, 10.0) or not fut.result().success:
                result["error"] = f"{client.srv_name} did not answer"
                dump()
                return 1
        result["stage"] = "walking"
        # the student walks: past the start-up teacher window, 25 ticks in a row in the student's hands
        ok = p.spin_until(lambda: len(status) > 25 and seconds_of(status[-1].header.stamp) >= 1.0
                          and all(m.reason == "student" for m in status[-25:]), 90.0)
        if not ok:
            result["error"] = "the student never held the robot for 25 ticks in a row"
        else:
            result["stage"] = "cut"
            result["cut_wall"] = time.monotonic()
            subprocess.run(["ip", "link", "set", veth, "down"], check=True)
            p.spin_for(CUT_S)
            result["stage"] = "restore"
            subprocess.run(["ip", "link", "set", veth, "up"], check=True)
            result["restore_wall"] = time.monotonic()
            n0 = len(status)
            ok = p.spin_until(lambda: len(status) - n0 > 10 and all(m.reason == "student" for m in status[-10:]),
                              TAKEOVER_TIMEOUT_S)
            p.spin_for(0.5)
            result["ok"] = True
            result["stage"] = "done" if ok else "no takeover"
        result["status"] = [
            {"tick": int(m.tick), "t": seconds_of(m.header.stamp), "mode": m.mode, "reason": m.reason,
             "applied": accel_to_array(m.applied_action).tolist(), "teacher": accel_to_array(m.teacher_action).tolist(),
             "student": accel_to_array(m.student_action).tolist(), "wall": w}
            for m, w in zip(status, p.wall["/locomotion/status"])]
        result["student_actions"] = [{"t": seconds_of(m.header.stamp), "a": accel_to_array(m.accel).tolist(), "wall": w}
                                     for m, w in zip(p.msgs["/locomotion/student/action"],
                                                     p.wall["/locomotion/student/action"])]
        result["errors"] = [{"t": seconds_of(m.header.stamp), "wall": w}
                            for m, w in zip(p.msgs["/state/error"], p.wall["/state/error"])]
        odom = p.msgs["/sim/ground_truth/odom"]
        result["odom_n"] = len(odom)
        result["min_height"] = min((m.pose.pose.position.z for m in odom), default=float("nan"))
        result["max_tilt"] = max((_tilt(m.pose.pose.orientation) for m in odom), default=float("nan"))
        dump()
    return 0


# ----------------------------------------------------------------------------------------------
# The test

def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10)


@contextlib.contextmanager
def _hosts() -> Iterator[dict[str, str]]:
    """Two namespaces joined by a veth pair, created straight inside them; deleted on exit."""
    tag = f"{os.getpid() % 100000}"
    h = {"ns_a": f"rtlA{tag}", "ns_b": f"rtlB{tag}", "veth_a": f"rtlvA{tag}", "veth_b": f"rtlvB{tag}"}
    made: list[str] = []
    try:
        for ns in (h["ns_a"], h["ns_b"]):
            _ip("netns", "add", ns)
            made.append(ns)
        # both ends are born inside the namespaces: nothing of this link ever exists in the root namespace
        _ip("link", "add", h["veth_a"], "netns", h["ns_a"], "type", "veth", "peer", "name", h["veth_b"],
            "netns", h["ns_b"])
        for ns, dev, addr in ((h["ns_a"], h["veth_a"], ADDR_A), (h["ns_b"], h["veth_b"], ADDR_B)):
            _ip("-n", ns, "addr", "add", f"{addr}/30", "dev", dev)
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "link", "set", dev, "up")
        root = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True, timeout=10).stdout
        assert h["veth_a"] not in root and h["veth_b"] not in root, "a veth end is in the root namespace"
        yield h
    finally:
        for ns in made:
            # every process this test started is stopped by PID before this point; anything left in
            # our namespaces is one of ours (a node's child): stop it by PID, then delete the namespace
            pids = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), 9)
                except (ProcessLookupError, ValueError):
                    pass
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


def _host_env(local: str, peer: str, shm: bool) -> dict[str, str]:
    env = dict(os.environ, RTL_DDS_INTERFACES=local, RTL_DDS_PEERS=peer, RTL_DDS_SHM="1" if shm else "0")
    env.pop("RTL_DDS_PROFILE", None)
    env.pop("RTL_DDS_RANGE", None)
    return env


def _fresh_student_ticks(status: list[dict], actions: list[dict]) -> set[int]:
    """Ticks whose decision used the student's action stamped for that very tick."""
    by_t = {round(a["t"], 4): a["a"] for a in actions}
    fresh = set()
    for s in status:
        a = by_t.get(round(s["t"], 4))
        if s["reason"] == "student" and a is not None and max(abs(x - y) for x, y in zip(a, s["student"])) < 1e-9:
            fresh.add(s["tick"])
    return fresh


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("ip") is None,
                    reason="needs root and iproute2 to create network namespaces (CI runs as root); without them "
                           "the distributed-student check does not run")
def test_student_on_another_host_survives_a_cut_link(tmp_path: Path) -> None:
    from rtl_common.dds import confined_env
    from rtl_common.processes import NodeProcess, stop_all

    wall0 = time.monotonic()
    procs: list[NodeProcess] = []
    out = tmp_path / "probe.json"
    with _hosts() as h:
        env_a = _host_env(ADDR_A, ADDR_B, shm=True)
        env_b = _host_env(ADDR_B, ADDR_A, shm=False)
        in_a = ["ip", "netns", "exec", h["ns_a"]]
        in_b = ["ip", "netns", "exec", h["ns_b"]]
        graph_a = [("sim_bridge", "rtl_sim_bridge.bridge_node",
                    {"mode": "lockstep", "world": "flat", "overrides": "{start_paused: true, camera_enabled: false}"}),
                   ("sensing", "rtl_sensing.sensing_node", {}),
                   ("teacher", "rtl_locomotion.teacher_node", {}),
                   ("coordinator", "rtl_locomotion.coordinator_node", {}),
                   ("leg_controller", "rtl_locomotion.leg_controller_node",
                    {"action_source": "topic", "wait_for_reference": False, "armed": False})]
        try:
            for name, module, params in graph_a:
                procs.append(NodeProcess(name, module, params, env=env_a, prefix=in_a))
            procs.append(NodeProcess("student", "rtl_locomotion.student_node", {"learn": False}, env=env_b,
                                     prefix=in_b))
            probe_env = confined_env(env_a)
            probe_env["PYTHONUNBUFFERED"] = "1"
            run = subprocess.run([*in_a, sys.executable, str(Path(__file__).resolve()), "--probe", str(out),
                                  "--veth", h["veth_a"]], env=probe_env, capture_output=True, text=True, timeout=150)
            dead = [p.name for p in procs if not p.alive()]
        finally:
            codes = stop_all(procs)
            for p in procs:
                if codes[p.name] not in (0, None) and p.lines:
                    print(f"--- {p.name} exited {codes[p.name]}:\n{p.output()[-3000:]}")
    assert out.is_file(), f"probe wrote nothing (exit {run.returncode}):\n{run.stdout[-3000:]}\n{run.stderr[-3000:]}"
    r = json.loads(out.read_text())
    assert not dead, f"nodes died during the run: {dead}"
    assert r["ok"], f"probe stopped at {r['stage']}: {r.get('error')}\n{run.stdout[-2000:]}{run.stderr[-2000:]}"
    status, actions = r["status"], r["student_actions"]
    cut, restore = r["cut_wall"], r["restore_wall"]
    from rtl_locomotion.coordinator import R_EARLY, R_HANDBACK, R_REPATCH, R_WINDOW, TRIGGER_REASONS

    windows = {R_WINDOW, R_REPATCH, R_HANDBACK, R_EARLY, *TRIGGER_REASONS}   # the teacher's own windows
    # from the coordinator's first student decision on: until DDS has matched the student across the link
    # (it lagged the probe by up to ~1.5 s in the student graph test) the ticks can only read student_missing
    first = min((s["wall"] for s in status if s["reason"] == "student"), default=math.inf)
    before = [s for s in status if first <= s["wall"] < cut and s["reason"] not in windows]
    during = [s for s in status if cut <= s["wall"] < restore]
    after = [s for s in status if s["wall"] >= restore]
    fresh = _fresh_student_ticks(status, actions)

    # 1. over the link the student acts: outside the teacher's windows (the start-up transient), the
    #    ticks between its first decision and the cut are the student's own, fresh actions
    assert len(before) >= 25
    share = sum(s["tick"] in fresh for s in before) / len(before)
    assert share > 0.8, (f"only {share:.0%} of the ticks before the cut were the student's; their reasons: "
                         f"{collections.Counter(s['reason'] for s in before).most_common()}")

    # 2. the cut is real: no student action crossed the link while it was down
    crossed = [a for a in actions if cut + 0.2 < a["wall"] < restore]
    assert not crossed, f"{len(crossed)} student actions arrived through a cut link (shared memory?)"

    # 3. the teacher within two ticks of the last student action, and it stays in charge
    last_fresh = max(t for t in fresh if any(s["tick"] == t and s["wall"] < cut + 0.2 for s in status))
    first_bad = next((s for s in status if s["tick"] > last_fresh and s["reason"] in MISSING), None)
    assert first_bad is not None, "the coordinator never noticed the student was gone"
    ticks_to_teacher = first_bad["tick"] - last_fresh
    assert ticks_to_teacher <= 2, f"the teacher took over only {ticks_to_teacher} ticks after the last student action"
    bridged = [s for s in status if last_fresh < s["tick"] < first_bad["tick"]]
    assert all(s["reason"] in ("student", "student_held") for s in bridged), bridged
    down = [s for s in status if s["tick"] >= first_bad["tick"] and s["wall"] < restore]
    assert len(down) > 10, "the graph did not keep ticking while the link was down"
    assert all(s["applied"] == s["teacher"] for s in down), "the teacher's action is applied while the link is down"
    assert all(s["reason"] in MISSING or s["reason"] in windows for s in down), {s["reason"] for s in down}

    # 4. no fall
    assert r["odom_n"] > 100
    assert r["min_height"] > 0.2 and r["max_tilt"] < 0.5, (r["min_height"], r["max_tilt"])

    # 5. the student takes over again after the restore
    back = next((s for s in after if s["tick"] in fresh), None)
    assert back is not None, f"the student never acted again ({r['stage']})"
    takeover_s = back["wall"] - restore
    assert takeover_s < 5.0, f"student back only {takeover_s:.1f} s after the link came up"
    tail = [s for s in after if s["tick"] >= back["tick"]]
    assert sum(s["tick"] in fresh for s in tail) / len(tail) > 0.8

    # error (here over shared memory) -> student on B -> action back here: the link's round trip
    err_wall = {round(e["t"], 4): e["wall"] for e in r["errors"]}
    rtt = sorted(a["wall"] - err_wall[round(a["t"], 4)] for a in actions
                 if round(a["t"], 4) in err_wall and a["wall"] < cut)
    span = during[-1]["wall"] - during[0]["wall"] if len(during) > 1 else 0.0
    sim_rate = (during[-1]["t"] - during[0]["t"]) / span if span > 0 else 0.0
    print(f"distributed student: discovery {r['discovery_s']:.1f} s, {share:.0%} student ticks before the cut, "
          f"teacher {ticks_to_teacher} ticks after the last student action ({first_bad['reason']}), "
          f"{len(down)} teacher ticks while down (sim {sim_rate:.2f}x wall), student back {takeover_s:.2f} s "
          f"({back['tick'] - (after[0]['tick'] if after else back['tick'])} ticks) after the restore, "
          f"error->action round trip median {1e3 * rtt[len(rtt) // 2]:.1f} ms, "
          f"p95 {1e3 * rtt[int(0.95 * len(rtt))]:.1f} ms, "
          f"min height {r['min_height']:.3f} m, max tilt {r['max_tilt']:.3f} rad, "
          f"test wall {time.monotonic() - wall0:.0f} s")


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--probe", type=Path, required=True, help="JSON result file")
    ap.add_argument("--veth", required=True, help="the link to cut, in this (host A's) namespace")
    args = ap.parse_args()
    raise SystemExit(_run_probe(args.probe, args.veth))
