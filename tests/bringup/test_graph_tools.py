"""`rtl topic/node/bag` and the recorder against a live sim bridge over real DDS.

One bridge (realtime, camera off) serves the whole module. The introspection tests run first
(they count endpoints); then the recorder (stopped cleanly, then killed with SIGKILL); then
playback, on a second ROS domain so the live bridge cannot be mistaken for the player.
"""
from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Iterator

import pytest
import yaml
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from independent_readers import plain, read_mcap, read_rosbags, same, stream_records
from ros_graph import nodes, probe
from rtl_bringup.bag import deserialize, iter_messages, message_class, open_bag
from rtl_common.mcap_writer import BagWriter
from rtl_common.processes import NodeProcess
from rtl_interfaces.msg import SimStatus
from rtl_sim_bridge.go2_model import JOINT_NAMES
from rtl_sim_bridge.sim_config import load_sim_config

BRIDGE = ("sim_bridge", "rtl_sim_bridge.bridge_node", {"mode": "realtime", "overrides": "{camera_enabled: false}"})
RECORDER = "rtl_bringup.recorder_node"
CFG = load_sim_config()
RATES = {"/clock": CFG.rates.control_hz, "/imu": CFG.rates.imu_hz, "/joint_states": CFG.rates.joint_states_hz,
         "/foot_contacts": CFG.rates.foot_contacts_hz, "/sim/ground_truth/odom": CFG.rates.ground_truth_hz,
         "/sim/status": CFG.rates.status_hz}
BRIDGE_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock", "/imu": "sensor_msgs/msg/Imu", "/joint_states": "sensor_msgs/msg/JointState",
    "/foot_contacts": "rtl_interfaces/msg/FootContacts", "/camera/points": "sensor_msgs/msg/PointCloud2",
    "/sim/ground_truth/odom": "nav_msgs/msg/Odometry", "/sim/ground_truth/tf": "geometry_msgs/msg/TransformStamped",
    "/sim/status": "rtl_interfaces/msg/SimStatus", "/joint_commands": "rtl_interfaces/msg/JointCommands"}


def rtl(*args: str, env: dict[str, str] | None = None, timeout: float = 30.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rtl_bringup.cli", *args], capture_output=True, text=True,
                          timeout=timeout, env=env)


def rtl_async(*args: str, env: dict[str, str] | None = None) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "rtl_bringup.cli", *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env)


def one_error_line(r: subprocess.CompletedProcess, prefix: str) -> str:
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 1 and len(lines) == 1 and "Traceback" not in r.stderr, (r.returncode, r.stderr)
    assert lines[0].startswith(prefix), lines[0]
    return lines[0]


@pytest.fixture(scope="module")
def bridge() -> Iterator[list[NodeProcess]]:
    with nodes(BRIDGE) as procs:
        with probe("bringup_ready") as p:
            p.listen("/sim/status", SimStatus)
            assert p.spin_until(lambda: p.msgs["/sim/status"], 30.0, procs), "bridge silent"
        yield procs


def wait_recording(rec: NodeProcess, topics: set[str], timeout: float = 15.0) -> None:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        out = rec.output()
        if all(f"recording {t} [" in out for t in topics):
            return
        assert rec.alive(), rec.output()
        time.sleep(0.05)
    raise AssertionError(f"recorder did not subscribe to {topics}:\n{rec.output()}")


# --------------------------------------------------------------------------------------------
# rtl topic / rtl node against the live bridge
# --------------------------------------------------------------------------------------------

def test_topic_list_and_node_list(bridge) -> None:
    plain_list, typed, node_list, all_nodes = (rtl_async("topic", "list"), rtl_async("topic", "list", "-t"),
                                               rtl_async("node", "list"), rtl_async("node", "list", "-a"))
    outs = [p.communicate(timeout=30) + (p.returncode,) for p in (plain_list, typed, node_list, all_nodes)]
    for out, err, rc in outs:
        assert rc == 0 and not err.strip(), err
    names = outs[0][0].split()
    assert set(BRIDGE_TOPICS) <= set(names) and names == sorted(names)
    assert not any(part.startswith("_") for n in names for part in n.split("/") if part), "hidden topics listed"
    typed_lines = set(outs[1][0].splitlines())
    assert {f"{t} [{ty}]" for t, ty in BRIDGE_TOPICS.items()} <= typed_lines
    assert outs[2][0].splitlines() == ["/sim_bridge"]
    assert "/sim_bridge" in outs[3][0].split() and any(n.startswith("/_rtl_cli_") for n in outs[3][0].split())


def test_topic_info(bridge) -> None:
    clock, commands, verbose = (rtl_async("topic", "info", "/clock"), rtl_async("topic", "info", "joint_commands"),
                                rtl_async("topic", "info", "/imu", "-v"))
    out, err = clock.communicate(timeout=30)
    assert clock.returncode == 0, err
    assert out.splitlines() == ["Type: rosgraph_msgs/msg/Clock", "Publisher count: 1", "Subscription count: 0"]
    out, err = commands.communicate(timeout=30)
    assert out.splitlines() == ["Type: rtl_interfaces/msg/JointCommands", "Publisher count: 0",
                                "Subscription count: 1"], err
    out, err = verbose.communicate(timeout=30)
    assert verbose.returncode == 0, err
    for line in ("Type: sensor_msgs/msg/Imu", "Publisher count: 1", "Node name: sim_bridge", "Node namespace: /",
                 "Endpoint type: PUBLISHER", "  Reliability: RELIABLE", "  Durability: VOLATILE",
                 "Subscription count: 0"):
        assert line in out.splitlines(), f"{line!r} missing from:\n{out}"
    assert "Topic type hash: RIHS01_" in out


def test_topic_echo(bridge) -> None:
    status, clock, names = (rtl_async("topic", "echo", "/sim/status", "--once"),
                            rtl_async("topic", "echo", "/clock", "--once", "--field", "clock"),
                            rtl_async("topic", "echo", "/joint_states", "--once", "--field", "name"))
    out, err = status.communicate(timeout=30)
    assert status.returncode == 0 and out.endswith("---\n"), err
    msg = yaml.safe_load(out[:-len("---\n")])
    assert list(msg) == list(SimStatus.get_fields_and_field_types())
    assert msg["mode"] == "realtime" and msg["paused"] is False and isinstance(msg["header"]["stamp"]["sec"], int)
    # The field is filled and sane. Its value is not the subject here: the bridge measures it over
    # 0.5 s windows, and the three CLI processes this test starts load the bridge's cores in the
    # window it reports (0.79 on a loaded CI machine). Realtime mode never runs ahead of the wall
    # clock; tests/sim/test_bridge_graph.py checks the realtime rate itself, on an otherwise idle graph.
    assert isinstance(msg["real_time_factor"], float) and 0.0 < msg["real_time_factor"] < 1.1
    out, err = clock.communicate(timeout=30)
    assert clock.returncode == 0, err
    stamp = yaml.safe_load(out.split("---")[0])
    assert set(stamp) == {"sec", "nanosec"} and stamp["sec"] * 10**9 + stamp["nanosec"] > 0
    out, err = names.communicate(timeout=30)
    assert yaml.safe_load(out.split("---")[0]) == list(JOINT_NAMES), err


def test_topic_hz_is_within_10_percent_of_the_configured_rate(bridge) -> None:
    procs = {t: rtl_async("topic", "hz", t, "--duration", "4") for t in ("/sim/status", "/clock", "/imu")}
    for topic, p in procs.items():
        out, err = p.communicate(timeout=40)
        assert p.returncode == 0, err
        rates = [float(line.split()[-1]) for line in out.splitlines() if line.startswith("average rate:")]
        assert rates, out
        stats = [line for line in out.splitlines() if line.startswith("\tmin:")][-1]
        assert "max:" in stats and "std dev:" in stats and "window:" in stats
        hz = RATES[topic]
        print(f"\n{topic}: rtl topic hz {rates[-1]:.2f} Hz (configured {hz:g}); {stats.strip()}")
        assert abs(rates[-1] - hz) <= 0.1 * hz, f"{topic}: {rates[-1]} Hz, configured {hz}"


def test_unknown_topics_and_bad_fields_are_one_error_line(bridge) -> None:
    procs = [("rtl topic echo: ", rtl_async("topic", "echo", "/no/such/topic", "--timeout", "1")),
             ("rtl topic hz: ", rtl_async("topic", "hz", "/no/such/topic", "--timeout", "1")),
             ("rtl topic info: ", rtl_async("topic", "info", "/no/such/topic", "--timeout", "1")),
             ("rtl topic echo: ", rtl_async("topic", "echo", "/clock", "--once", "--field", "clock.bogus"))]
    for prefix, p in procs:
        out, err = p.communicate(timeout=30)
        line = one_error_line(subprocess.CompletedProcess(p.args, p.returncode, out, err), prefix)
        assert ("/no/such/topic" in line and "waited 1 s" in line) or "no field 'bogus'" in line, line


# --------------------------------------------------------------------------------------------
# The recorder
# --------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def recorded_bag(bridge, tmp_path_factory) -> dict:
    """~3 s of the live bridge recorded, with a probe listening alongside; stopped with SIGINT."""
    out = tmp_path_factory.mktemp("rec") / "bag"
    with probe("bringup_witness") as p:
        p.listen("/sim/status", SimStatus)
        rec = NodeProcess("recorder", RECORDER, {"output": str(out)})
        try:
            assert p.spin_until(lambda: p.msgs["/sim/status"], 15.0, [rec]), "witness got nothing"
            wait_recording(rec, set(RATES))
            p.spin_for(3.0)
        finally:
            code = rec.stop()
    return {"dir": out, "code": code, "output": rec.output(), "witness": list(p.msgs["/sim/status"])}


def test_recorder_bag_reads_back_in_rosbags_mcap_and_ours(recorded_bag) -> None:
    bag_dir = recorded_bag["dir"]
    assert recorded_bag["code"] == 0, recorded_bag["output"]
    assert "bag finalised" in recorded_bag["output"]
    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {e["topic_metadata"]["name"]: e["message_count"] for e in meta["topics_with_message_count"]}
    types = {e["topic_metadata"]["name"]: e["topic_metadata"]["type"] for e in meta["topics_with_message_count"]}
    publishers = {t: ty for t, ty in BRIDGE_TOPICS.items() if t != "/joint_commands"}  # no publisher there
    assert publishers.items() <= types.items() and "/joint_commands" not in types
    qos = next(e["topic_metadata"]["offered_qos_profiles"] for e in meta["topics_with_message_count"]
               if e["topic_metadata"]["name"] == "/imu")
    assert len(qos) == 1 and qos[0]["reliability"] == "reliable" and qos[0]["durability"] == "volatile"
    assert meta["duration"]["nanoseconds"] > 2.5e9

    mcap_file = bag_dir / meta["relative_file_paths"][0]
    ours = {}
    for topic, type_name, raw, t in iter_messages(bag_dir):
        ours.setdefault(topic, []).append((t, raw, type_name))
    for topic, hz in RATES.items():  # each from its own first message: subscriptions match one by one
        times = [t for t, _, _ in ours[topic]]
        recorded = (len(times) - 1) / ((times[-1] - times[0]) / 1e9)
        assert abs(recorded - hz) <= 0.1 * hz and len(times) > 2 * hz, f"{topic}: {len(times)} at {recorded:.1f} Hz"
    by_rosbags, by_mcap = read_rosbags(bag_dir), read_mcap(mcap_file)
    nonzero = {t: c for t, c in counts.items() if c}
    for name, got in (("ours", ours), ("rosbags", by_rosbags), ("mcap", by_mcap)):
        assert {t: len(v) for t, v in got.items()} == nonzero, name
    for topic in nonzero:
        assert [x[:2] for x in by_rosbags[topic]] == [x[:2] for x in ours[topic]] == [x[:2] for x in by_mcap[topic]]
        for (_, raw, type_name), (_, _, a), (_, _, b) in zip(ours[topic], by_rosbags[topic], by_mcap[topic]):
            mine = plain(deserialize(type_name, raw))
            assert same(mine, a) and same(mine, b), f"{topic}: the decoders disagree"

    # What a subscriber saw live is in the bag, unchanged (matched by stamp).
    recorded = {(m.header.stamp.sec, m.header.stamp.nanosec): m
                for m in (deserialize(ty, raw) for t, raw, ty in ours["/sim/status"])}
    live = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in recorded_bag["witness"]}
    common = recorded.keys() & live.keys()
    assert len(common) >= 0.8 * min(len(live), len(recorded)) and len(common) >= 20
    assert all(recorded[k] == live[k] for k in common)


def test_recorder_killed_with_sigkill_leaves_every_written_chunk_readable(bridge, tmp_path) -> None:
    out = tmp_path / "killed"
    rec = NodeProcess("recorder", RECORDER, {"output": str(out)})
    try:
        wait_recording(rec, set(RATES))
        time.sleep(2.0)
        killed_at = time.time_ns()
        os.kill(rec.pid, signal.SIGKILL)
        rec.proc.wait(timeout=10)
    finally:
        rec.stop()
    assert rec.proc.returncode == -signal.SIGKILL
    assert not (out / "metadata.yaml").exists()
    bag = open_bag(out)
    assert bag.recovered and not bag.complete and bag.message_count > 0
    # mcap's stream reader, record by record, finds the same complete chunks and messages.
    chunks, messages, _ = stream_records(bag.path)
    ours = [(topic, t, raw) for topic, _, raw, t in bag.messages()]
    assert chunks == len(bag.chunks) >= 2
    assert sorted(ours, key=lambda m: (m[1], m[0])) == sorted(messages, key=lambda m: (m[1], m[0]))
    lag = (killed_at - bag.end_ns) / 1e9
    print(f"\nSIGKILL: recovered {bag.message_count} messages in {len(bag.chunks)} chunks; "
          f"last one {lag:.3f} s before the kill")
    assert 0 <= lag < 1.0, "chunks are flushed every 0.5 s: at most that much is lost"
    clock = [t for topic, t, _ in ours if topic == "/clock"]
    clock_hz = (len(clock) - 1) / ((clock[-1] - clock[0]) / 1e9)
    assert abs(clock_hz - RATES["/clock"]) <= 0.1 * RATES["/clock"], f"/clock recorded at {clock_hz:.1f} Hz"
    r = rtl("bag", "info", str(out))
    assert r.returncode == 0 and "recovered" in r.stdout and r.stderr.startswith("warning: ")


# --------------------------------------------------------------------------------------------
# Playback, on another domain
# --------------------------------------------------------------------------------------------

def other_domain() -> int:
    mine = int(os.environ["ROS_DOMAIN_ID"])
    for i in range(1, 100):
        d = 1 + (mine + 37 * i) % 100
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", 7400 + 250 * d + 10))
            except OSError:
                continue
        if d != mine:
            return d
    raise RuntimeError("no free ROS_DOMAIN_ID for playback")


def play_and_listen(bag: Path, topics: dict[str, type], args: list[str], monkeypatch) -> tuple[dict, dict, str]:
    domain = str(other_domain())
    env = dict(os.environ, ROS_DOMAIN_ID=domain)
    monkeypatch.setenv("ROS_DOMAIN_ID", domain)
    with probe("bringup_player_probe") as p:
        for topic, cls in topics.items():
            p.listen(topic, cls)
        player = rtl_async("bag", "play", str(bag), "--delay", "1.0", *args, env=env)
        while player.poll() is None:
            p.spin_for(0.05)
        p.spin_for(0.2)
        out, err = player.communicate()
        assert player.returncode == 0, err
        return dict(p.msgs), dict(p.wall), out


def rate(wall: list[float]) -> float:
    return (len(wall) - 1) / (wall[-1] - wall[0])


def test_bag_play_reproduces_topics_and_rates(recorded_bag, monkeypatch) -> None:
    bag = open_bag(recorded_bag["dir"])
    counts = {c.topic: bag.counts.get(cid, 0) for cid, c in bag.channels.items()}
    times: dict[str, list[int]] = {}
    for topic, _, _, t in bag.messages():
        times.setdefault(topic, []).append(t)
    listen = {t: message_class(ty) for t, ty in bag.topics.items() if t not in ("/rosout", "/parameter_events")}
    msgs, wall, out = play_and_listen(recorded_bag["dir"], listen, [], monkeypatch)
    assert f"published {bag.message_count} messages" in out
    assert {t for t in msgs if msgs[t]} == {t for t in listen if counts[t]}, "topic set"
    for topic, hz in RATES.items():
        recorded_rate = (len(times[topic]) - 1) / ((times[topic][-1] - times[topic][0]) / 1e9)
        played = rate(wall[topic])
        print(f"\nplay {topic}: {played:.1f} Hz, recorded {recorded_rate:.1f} Hz")
        assert abs(played - recorded_rate) <= 0.1 * recorded_rate
        assert len(msgs[topic]) >= 0.95 * counts[topic]
    # The recorded sim time comes back on /clock, in order.
    stamps = [m.clock.sec * 10**9 + m.clock.nanosec for m in msgs["/clock"]]
    assert stamps == sorted(stamps)


def test_bag_play_rate_topics_and_synthetic_clock(tmp_path, monkeypatch) -> None:
    """A bag without /clock: /clock is made from the log times; --rate 2 doubles the pace."""
    t0 = 1_800_000_000_000_000_000
    with BagWriter(tmp_path / "chat") as writer:
        for i in range(60):  # 20 Hz for 3 s
            writer.write_message("/chatter", String(data=f"hello {i}"), t0 + i * 50_000_000)
            writer.write_message("/other", String(data="x"), t0 + i * 50_000_000 + 1)
    msgs, wall, _ = play_and_listen(tmp_path / "chat", {"/chatter": String, "/other": String, "/clock": Clock},
                                    ["--rate", "2", "--topics", "/chatter"], monkeypatch)
    assert not msgs.get("/other"), "--topics restricts playback"
    assert [m.data for m in msgs["/chatter"]] == [f"hello {i}" for i in range(60)]
    assert abs(rate(wall["/chatter"]) - 40.0) <= 4.0
    clock = [m.clock.sec * 10**9 + m.clock.nanosec for m in msgs["/clock"]]
    assert clock == sorted(clock) and t0 <= clock[0] and clock[-1] <= t0 + 59 * 50_000_000
    assert abs(rate(wall["/clock"]) - 40.0) <= 4.0, "/clock at 40 Hz of wall time"
    pace = (clock[-1] - clock[0]) / 1e9 / (wall["/clock"][-1] - wall["/clock"][0])
    assert abs(pace - 2.0) < 0.2, f"bag time runs at {pace:.2f}x"
