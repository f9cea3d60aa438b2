"""The shared MCAP writer and the bag reader, without DDS: rosbag2 layout read back by the
`rosbags` and `mcap` libraries, recovery of footer-less files, bad bags at the command line."""
from __future__ import annotations

import shutil
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, PointCloud2, PointField
from std_msgs.msg import String

from independent_readers import plain, read_mcap, read_rosbags, same, stream_records
from rtl_bringup.bag import BagError, deserialize, info, iter_messages, open_bag
from rtl_common.mcap_writer import BagWriter, cdr_length, message_definition, serialize
from rtl_interfaces.msg import FootContacts, Transition

BEST_EFFORT = {"reliability": "best_effort", "depth": 5}
T0 = 1_700_000_000_000_000_000


def sample_messages(n: int = 300) -> list[tuple[str, str, object, int]]:
    """(topic, type, message, log time ns) of several standard and custom types."""
    rng = np.random.default_rng(0)
    out = []
    for i in range(n):
        t = T0 + i * 10_000_000
        imu = Imu()
        imu.header.frame_id = "imu_link"
        imu.header.stamp.sec, imu.header.stamp.nanosec = divmod(t, 1_000_000_000)
        imu.linear_acceleration.z = 9.81 + float(rng.normal())
        imu.orientation_covariance[0] = -1.0
        out.append(("/imu", "sensor_msgs/msg/Imu", imu, t))
        out.append(("/clock", "rosgraph_msgs/msg/Clock", Clock(clock=imu.header.stamp), t + 1))
        if i % 2 == 0:
            js = JointState(name=[f"j{k}" for k in range(12)], position=rng.normal(size=12).tolist())  # effort empty
            out.append(("/joint_states", "sensor_msgs/msg/JointState", js, t + 2))
            fc = FootContacts(names=["FR", "FL", "RR", "RL"], in_contact=[True, False, True, bool(i % 4)],
                              normal_force=rng.uniform(0, 50, 4).tolist())
            out.append(("/foot_contacts", "rtl_interfaces/msg/FootContacts", fc, t + 3))
        if i % 10 == 0:
            pts = rng.normal(size=(200, 3)).astype(np.float32)
            cloud = PointCloud2(height=1, width=200, point_step=12, row_step=2400, is_dense=True,
                                fields=[PointField(name=c, offset=4 * k, datatype=PointField.FLOAT32, count=1)
                                        for k, c in enumerate("xyz")], data=pts.tobytes())
            out.append(("/camera/points", "sensor_msgs/msg/PointCloud2", cloud, t + 4))
            tr = Transition(obs=rng.normal(size=20).tolist(), action=rng.normal(size=6).tolist(), reward=-0.5,
                            next_obs=rng.normal(size=20).tolist(), done=i == 0, source=Transition.SOURCE_TEACHER)
            out.append(("/locomotion/transitions", "rtl_interfaces/msg/Transition", tr, t + 5))
            out.append(("/chatter", "std_msgs/msg/String", String(data=f"hello {i}"), t + 6))
    return out


def write_bag(directory: Path, messages, compression: str = "zstd", chunk_size: int = 64 * 1024) -> BagWriter:
    """Write ``messages``; the CDR bytes written are in ``writer.raw`` (padding bytes of rclpy's
    serialisation are not initialised, so serialising again may give other bytes)."""
    writer = BagWriter(directory, compression=compression, chunk_size=chunk_size)
    for topic, type_name, _, _ in messages:
        if topic not in writer.topics:
            qos = [BEST_EFFORT, {"reliability": "reliable"}] if topic == "/imu" else {"depth": 10}
            writer.add_topic(topic, type_name, qos)
    writer.raw = []
    for topic, _, msg, t in messages:
        writer.raw.append(serialize(msg))
        writer.write(topic, writer.raw[-1], t, t - 1000)
    writer.close()
    return writer


@pytest.mark.parametrize("compression", ["zstd", "lz4", "none"])
def test_bag_reads_back_message_for_message_in_rosbags_mcap_and_ours(tmp_path: Path, compression: str) -> None:
    msgs = sample_messages()
    bag_dir = tmp_path / "bag"
    writer = write_bag(bag_dir, msgs, compression)
    assert writer.path == bag_dir / "bag_0.mcap"
    expected: dict[str, list[tuple[int, bytes, object]]] = {}
    for (topic, _, msg, t), raw in zip(msgs, writer.raw):
        expected.setdefault(topic, []).append((t, raw, plain(msg)))

    meta = yaml.safe_load((bag_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == ["bag_0.mcap"] and meta["message_count"] == len(msgs)
    counts = {e["topic_metadata"]["name"]: e["message_count"] for e in meta["topics_with_message_count"]}
    assert counts == {t: len(v) for t, v in expected.items()}
    imu_meta = next(e["topic_metadata"] for e in meta["topics_with_message_count"]
                    if e["topic_metadata"]["name"] == "/imu")
    assert [q["reliability"] for q in imu_meta["offered_qos_profiles"]] == ["best_effort", "reliable"]
    assert imu_meta["type_description_hash"].startswith("RIHS01_")
    assert meta["duration"]["nanoseconds"] == msgs[-1][3] - msgs[0][3]

    for reader_name, got in (("rosbags", read_rosbags(bag_dir)), ("mcap", read_mcap(writer.path))):
        assert {t: len(v) for t, v in got.items()} == counts, reader_name
        for topic, items in expected.items():
            for (t, raw, value), (t2, raw2, value2) in zip(items, got[topic]):
                assert (t2, raw2) == (t, raw), f"{reader_name} {topic}"
                assert same(value2, value), \
                    f"{reader_name} decoded {topic} differently:\n{str(value2)[:500]}\n{str(value)[:500]}"

    ours = list(iter_messages(bag_dir))
    assert [(tp, ty, t) for tp, ty, _, t in ours] == sorted(((tp, ty, t) for tp, ty, _, t in msgs),
                                                            key=lambda x: x[2])
    for (topic, type_name, raw, t), (msg, raw0) in zip(ours, sorted(zip(msgs, writer.raw), key=lambda m: m[0][3])):
        assert raw == raw0 and deserialize(type_name, raw) == msg[2]

    d = info(bag_dir)
    assert d["message_count"] == len(msgs) and d["complete"] and not d["recovered"]
    assert d["compression"] == (compression if compression != "none" else "none")
    assert d["chunk_count"] > 1 and d["duration_ns"] == meta["duration"]["nanoseconds"]
    assert {t: v["count"] for t, v in d["topics"].items()} == counts
    assert d["topics"]["/foot_contacts"]["type"] == "rtl_interfaces/msg/FootContacts"


def test_mcap_layout_is_what_rosbag2_writes(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    writer = write_bag(tmp_path / "bag", sample_messages(50))
    with open(writer.path, "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == sum(summary.statistics.channel_message_counts.values())
        assert summary.chunk_indexes and summary.statistics.chunk_count == len(summary.chunk_indexes)
        for schema in summary.schemas.values():
            assert schema.encoding == "ros2msg" and schema.name.count("/msg/") == 1
        for channel in summary.channels.values():
            assert channel.message_encoding == "cdr"
            assert set(channel.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert isinstance(yaml.safe_load(channel.metadata["offered_qos_profiles"]), list)
        records = list(reader.iter_metadata())
        assert [r.name for r in records] == ["rosbag2"]
        embedded = yaml.safe_load(records[0].metadata["serialized_metadata"])
    on_disk = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert embedded == on_disk
    # Every record, CRCs checked, by the stream reader (no index use).
    chunks, messages, why = stream_records(writer.path)
    assert why == "end" and chunks == summary.statistics.chunk_count and len(messages) == 50 * 2 + 25 * 2 + 5 * 3


def test_schema_text_is_msg_then_each_dependency_once() -> None:
    text = message_definition("nav_msgs/msg/Odometry")
    sections = text.split("=" * 80 + "\n")
    root = Path(sys.prefix, "share", "nav_msgs", "msg", "Odometry.msg").read_text()
    assert sections[0].rstrip("\n") == root.rstrip("\n")
    names = [s.split("\n", 1)[0] for s in sections[1:]]
    assert all(n.startswith("MSG: ") for n in names) and len(names) == len(set(names))
    assert set(names) == {f"MSG: {n}" for n in (
        "std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/PoseWithCovariance", "geometry_msgs/Pose",
        "geometry_msgs/Point", "geometry_msgs/Quaternion", "geometry_msgs/TwistWithCovariance",
        "geometry_msgs/Twist", "geometry_msgs/Vector3")}
    custom = message_definition("rtl_interfaces/msg/CoordinatorStatus")
    assert "MSG: geometry_msgs/Accel\n" in custom and custom.count("MSG: geometry_msgs/Vector3\n") == 1


def test_serialize_cuts_rclpy_buffers_to_the_exact_cdr_length() -> None:
    """rclpy's serialize_message pads some messages with junk; ours is what rosbags and DDS expect."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(message_definition("rtl_interfaces/msg/FootContacts"),
                                      "rtl_interfaces/msg/FootContacts"))
    store.register(get_types_from_msg(message_definition("rtl_interfaces/msg/Transition"),
                                      "rtl_interfaces/msg/Transition"))
    padded = JointState()
    assert len(serialize_message(padded)) > cdr_length(padded) == 36  # the rmw quirk this works around
    cases = [padded, JointState(name=["a"], position=[1.0]), String(), String(data="abc"),
             Transition(obs=[1.0] * 3, next_obs=[]), FootContacts(names=["FR"], in_contact=[True], normal_force=[]),
             *[m for _, _, m, _ in sample_messages(20)]]
    for msg in cases:
        raw = serialize(msg)
        type_name = f"{type(msg).__module__.split('.')[0]}/msg/{type(msg).__name__}"
        assert len(raw) == cdr_length(msg) and deserialize(type_name, raw) == msg
        assert same(plain(store.deserialize_cdr(raw, type_name)), plain(msg)), type_name


def test_write_throughput(tmp_path: Path) -> None:
    """Distinct clouds of 20k noisy points (240 kB each) with serialisation: MB/s of CDR written."""
    rng = np.random.default_rng(1)
    n = 100
    clouds = []
    for i in range(n):
        cloud = PointCloud2(height=1, width=20000, point_step=12, row_step=240000, is_dense=True,
                            fields=[PointField(name=c, offset=4 * k, datatype=PointField.FLOAT32, count=1)
                                    for k, c in enumerate("xyz")])
        cloud.data = (rng.normal(size=(20000, 3)) * 3).astype(np.float32).tobytes()
        clouds.append(cloud)
    mb = n * len(serialize(clouds[0])) / 1e6
    for compression in ("zstd", "lz4", "none"):
        start = time.perf_counter()
        with BagWriter(tmp_path / compression, compression=compression) as writer:
            for i, cloud in enumerate(clouds):
                writer.write_message("/camera/points", cloud, T0 + i * 50_000_000)
        elapsed = time.perf_counter() - start
        size = writer.path.stat().st_size / 1e6
        print(f"\n{compression}: {mb / elapsed:.0f} MB/s ({mb:.0f} MB of CDR in {elapsed:.2f} s, file {size:.0f} MB)")
        assert mb / elapsed > 30.0
        assert info(tmp_path / compression)["message_count"] == n


def _flushed_bag(tmp_path: Path) -> tuple[BagWriter, list[tuple[str, str, bytes, int]], list[int]]:
    """A writer left open (as if killed) after 5 flushed chunks; (writer, messages, chunk ends)."""
    writer = BagWriter(tmp_path / "open", chunk_size=1 << 30, flush_interval_s=3600)
    written: list[tuple[str, str, bytes, int]] = []
    ends = []
    for k in range(5):
        for i in range(40):
            t = T0 + (k * 40 + i) * 1_000_000
            msg = String(data=f"chunk {k} message {i}")
            writer.write_message("/chatter", msg, t)
            written.append(("/chatter", "std_msgs/msg/String", serialize(msg), t))
        writer.flush()
        ends.append(writer.path.stat().st_size)
    writer.write_message("/chatter", String(data="never flushed"), T0 + 10**9)
    return writer, written, ends


def test_footerless_file_recovers_every_complete_chunk(tmp_path: Path) -> None:
    from mcap.reader import make_reader

    writer, written, ends = _flushed_bag(tmp_path)
    data = writer.path.read_bytes()  # what a SIGKILL would leave: 5 chunks, no summary, no footer
    assert len(data) == ends[-1]
    writer.close()
    full = writer.path.read_bytes()
    assert full[:len(data)] == data
    with open(writer.path, "rb") as fh:
        chunk_index = make_reader(fh).get_summary().chunk_indexes
    for k, c in enumerate(chunk_index[:5]):
        cuts = ((c.chunk_start_offset + c.chunk_length // 2, k),  # inside chunk k
                (c.chunk_start_offset + c.chunk_length + 5, k + 1),  # inside its message index
                (ends[k], k + 1))  # right after it
        for cut, complete in cuts:
            path = tmp_path / f"cut_{cut}.mcap"
            path.write_bytes(data[:cut])
            if complete == 0:
                with pytest.raises(BagError, match="truncated"):
                    open_bag(path)
                continue
            bag = open_bag(path)
            assert bag.recovered and not bag.complete and "recovered" in bag.warning
            assert list(bag.messages()) == written[:40 * complete], (k, cut)
            chunks, messages, _ = stream_records(path)  # mcap's own stream reader agrees
            assert chunks == complete and [m[2] for m in messages] == [w[2] for w in written[:40 * complete]]
            with pytest.raises(BagError, match="no footer"):
                open_bag(path, recover=False)
    (tmp_path / "no_footer.mcap").write_bytes(full[:-1])  # closed, then the last byte lost
    bag = open_bag(tmp_path / "no_footer.mcap")
    assert bag.recovered and bag.message_count == len(written) + 1


def _mcap_with(path: Path, profile: str, schema: bool) -> Path:
    from mcap.writer import Writer

    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile=profile, library="test")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data\n") if schema else 0
        cid = w.register_channel("/chatter", "cdr", sid)
        w.add_message(cid, log_time=1, data=serialize(String(data="x")), publish_time=1)
        w.finish()
    return path


def _bad_bag(kind: str, tmp_path: Path) -> Path:
    good = write_bag(tmp_path / "good", sample_messages(20)).path
    if kind == "not_mcap":
        p = tmp_path / "notes.mcap"
        p.write_text("just text\n")
    elif kind == "truncated_header":
        p = tmp_path / "trunc.mcap"
        p.write_bytes(good.read_bytes()[:20])
    elif kind == "truncated_before_first_chunk":
        p = tmp_path / "trunc2.mcap"
        p.write_bytes(good.read_bytes()[:200])
    elif kind == "wrong_profile":
        p = _mcap_with(tmp_path / "ros1.mcap", "ros1", schema=True)
    elif kind == "missing_schema":
        p = _mcap_with(tmp_path / "noschema.mcap", "ros2", schema=False)
    elif kind == "not_a_bag_dir":
        p = tmp_path / "empty_dir"
        p.mkdir()
    elif kind == "missing":
        p = tmp_path / "does_not_exist"
    elif kind == "sqlite_dir":
        p = tmp_path / "sqlite"
        shutil.copytree(tmp_path / "good", p)
        meta = p / "metadata.yaml"
        meta.write_text(meta.read_text().replace("storage_identifier: mcap", "storage_identifier: sqlite3"))
    else:
        raise AssertionError(kind)
    return p


BAD = {"not_mcap": "not an MCAP file", "truncated_header": "truncated", "truncated_before_first_chunk": "truncated",
       "wrong_profile": "profile is 'ros1'", "missing_schema": "no schema", "not_a_bag_dir": "not a bag",
       "missing": "no such file", "sqlite_dir": "storage 'sqlite3'"}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_bad_bag_is_one_error_line_and_exit_1(tmp_path: Path, kind: str) -> None:
    path = _bad_bag(kind, tmp_path)
    with pytest.raises(BagError, match=BAD[kind]):
        open_bag(path)
    verbs = [["info"], ["play", "--no-clock"]] if kind in ("missing_schema", "truncated_header") else [["info"]]
    for verb in verbs:
        r = subprocess.run([sys.executable, "-m", "rtl_bringup.cli", "bag", verb[0], str(path), *verb[1:]],
                           capture_output=True, text=True, timeout=30)
        lines = r.stderr.strip().splitlines()
        assert r.returncode == 1 and len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
        assert lines[0].startswith(f"rtl bag {verb[0]}: ") and BAD[kind] in lines[0]
        assert r.stdout == ""
