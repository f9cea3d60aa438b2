"""Reading and replaying rosbag2-layout MCAP bags (the recorder's and the coordinator's).

* :func:`open_bag` takes a bag directory (``metadata.yaml`` + ``*.mcap``) or an ``.mcap`` file and
  checks what a player needs: MCAP magic, profile ``ros2``, a ``ros2msg``/``ros2idl`` schema for
  every channel, ``cdr`` messages. Anything else is a :class:`BagError` whose message is one line.
* A file without footer or summary (a recorder killed with SIGKILL) is recovered: its records are
  read in order up to the first incomplete one, and every complete chunk before it is used;
  :attr:`Bag.recovered` and :attr:`Bag.warning` say so. A file with nothing recoverable (cut
  inside its header, or before its first complete chunk) is a :class:`BagError`.
* :func:`info`, :func:`iter_messages` (log-time order), :func:`deserialize` (rosidl types found
  with importlib), and :func:`play`, which publishes with the original timing and ``/clock``.

Parsing needs no ROS; :func:`deserialize` and :func:`play` import rclpy when called.
"""
from __future__ import annotations

import heapq
import importlib
import os
import struct
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator

import yaml

from rtl_common.mcap_writer import MAGIC, MESSAGE_ENCODING, PROFILE, ROSBAG2_METADATA_KEY, \
    ROSBAG2_METADATA_NAME, Op

SCHEMA_ENCODINGS = ("ros2msg", "ros2idl")


class BagError(Exception):
    """A bag that cannot be read; ``str()`` is one line that says why."""


@dataclass
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]
    type: str = ""

    @property
    def qos_profiles(self) -> list[dict[str, Any]]:
        """The offered QoS profiles recorded for this topic (rosbag2 dicts; [] if none)."""
        text = self.metadata.get("offered_qos_profiles", "")
        try:
            value = yaml.safe_load(text) if text else []
        except yaml.YAMLError:
            return []
        return value if isinstance(value, list) else []


@dataclass
class _Chunk:
    offset: int  # of the chunk record
    start: int
    end: int


@dataclass
class Bag:
    """An opened bag: its file, schemas, channels, chunks and statistics."""

    path: Path  # the .mcap file
    directory: Path | None
    size: int
    profile: str = ""
    library: str = ""
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    chunks: list[_Chunk] = field(default_factory=list)
    compressions: set[str] = field(default_factory=set)
    counts: dict[int, int] = field(default_factory=dict)  # channel id -> messages
    start_ns: int = 0
    end_ns: int = 0
    metadata: dict[str, Any] = field(default_factory=dict)  # rosbag2 bagfile information
    complete: bool = True  # footer and summary present
    recovered: bool = False  # read by scanning a file without footer
    warning: str | None = None
    _loose: list[tuple[int, int, int, bytes]] = field(default_factory=list)  # messages outside chunks

    @property
    def message_count(self) -> int:
        return sum(self.counts.values())

    @property
    def topics(self) -> dict[str, str]:
        """Topic -> type of every channel."""
        return {c.topic: c.type for c in self.channels.values()}

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, bytes, int]]:
        """(topic, type, cdr_bytes, log_time_ns) in log-time order, optionally only ``topics``."""
        wanted = None if topics is None else set(topics)
        ids = {cid for cid, c in self.channels.items() if wanted is None or c.topic in wanted}
        if not ids:
            return
        pending: list[tuple[int, int, int, bytes]] = []  # (log time, order, channel id, data)
        order = 0
        for t, cid, data in ((t, cid, d) for t, _, cid, d in self._loose if cid in ids):
            heapq.heappush(pending, (t, order, cid, data))
            order += 1
        with open(self.path, "rb") as fh:
            for chunk in sorted(self.chunks, key=lambda c: (c.start, c.offset)):
                while pending and pending[0][0] < chunk.start:
                    t, _, cid, data = heapq.heappop(pending)
                    yield self.channels[cid].topic, self.channels[cid].type, data, t
                for cid, t, data in _chunk_messages(_read_chunk(fh, chunk.offset, self.path)):
                    if cid in ids:
                        heapq.heappush(pending, (t, order, cid, data))
                        order += 1
        while pending:
            t, _, cid, data = heapq.heappop(pending)
            yield self.channels[cid].topic, self.channels[cid].type, data, t


# --------------------------------------------------------------------------------------------
# Opening
# --------------------------------------------------------------------------------------------

def open_bag(path: str | os.PathLike[str], recover: bool = True) -> Bag:
    """Open a bag directory or ``.mcap`` file; BagError (one line) if it cannot be read.

    ``recover=False`` refuses a file without footer instead of scanning it.
    """
    p = Path(path)
    if not p.exists():
        raise BagError(f"{p}: no such file or directory")
    directory = None
    meta: dict[str, Any] = {}
    if p.is_dir():
        directory = p
        p, meta = _bag_file_of(p)
    bag = _read_file(p, directory, recover)
    if meta and not bag.metadata:
        bag.metadata = meta
    return bag


def _bag_file_of(directory: Path) -> tuple[Path, dict[str, Any]]:
    meta_path = directory / "metadata.yaml"
    if meta_path.is_file():
        try:
            doc = yaml.safe_load(meta_path.read_text())
            meta = doc["rosbag2_bagfile_information"]
            storage = meta.get("storage_identifier", "")
            files = [directory / Path(f).name for f in meta["relative_file_paths"]]
        except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
            raise BagError(f"{meta_path}: not a rosbag2 metadata file ({type(exc).__name__}: {exc})") from None
        if storage != "mcap":
            raise BagError(f"{directory}: storage '{storage}' is not supported (only mcap)")
        if len(files) != 1:
            raise BagError(f"{directory}: split bags ({len(files)} files) are not supported")
        if not files[0].is_file():
            raise BagError(f"{directory}: {files[0].name} listed in metadata.yaml is missing")
        return files[0], meta
    found = sorted(directory.glob("*.mcap"))
    if not found:
        raise BagError(f"{directory}: no metadata.yaml and no .mcap file (not a bag)")
    if len(found) > 1:
        raise BagError(f"{directory}: {len(found)} .mcap files and no metadata.yaml; pass one file")
    return found[0], {}


class _Reader:
    """Bounds-checked little-endian reads from one record body."""

    def __init__(self, data: bytes, what: str) -> None:
        self.data, self.pos, self.what = data, 0, what

    def take(self, n: int) -> bytes:
        if self.pos + n > len(self.data):
            raise BagError(f"malformed {self.what} record")
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return struct.unpack("<H", self.take(2))[0]

    def u32(self) -> int:
        return struct.unpack("<I", self.take(4))[0]

    def u64(self) -> int:
        return struct.unpack("<Q", self.take(8))[0]

    def string(self) -> str:
        try:
            return self.take(self.u32()).decode("utf-8")
        except UnicodeDecodeError:
            raise BagError(f"malformed {self.what} record (bad UTF-8)") from None

    def string_map(self) -> dict[str, str]:
        sub = _Reader(self.take(self.u32()), self.what)
        out = {}
        while sub.pos < len(sub.data):
            key = sub.string()
            out[key] = sub.string()
        return out


def _read_file(path: Path, directory: Path | None, recover: bool) -> Bag:
    try:
        size = path.stat().st_size
        fh = open(path, "rb")
    except OSError as exc:
        raise BagError(f"{path}: cannot open ({exc.strerror})") from None
    with fh:
        bag = Bag(path=path, directory=directory, size=size)
        if fh.read(len(MAGIC)) != MAGIC:
            raise BagError(f"{path}: not an MCAP file (bad magic)")
        head = fh.read(9)
        if len(head) < 9:
            raise BagError(f"{path}: truncated MCAP file (ends inside its header)")
        op, length = struct.unpack("<BQ", head)
        if op != Op.HEADER:
            raise BagError(f"{path}: malformed MCAP file (first record is not a header)")
        body = fh.read(length)
        if len(body) < length:
            raise BagError(f"{path}: truncated MCAP file (ends inside its header)")
        r = _Reader(body, "header")
        bag.profile, bag.library = r.string(), r.string()
        if bag.profile != PROFILE:
            raise BagError(f"{path}: MCAP profile is '{bag.profile}', expected '{PROFILE}' (not a ROS 2 bag)")
        data_start = fh.tell()
        if not _read_summary(fh, bag):
            if not recover:
                raise BagError(f"{path}: truncated MCAP file (no footer; the writer did not close it)")
            _scan(fh, bag, data_start)
    _check_channels(bag)
    return bag


def _read_summary(fh: Any, bag: Bag) -> bool:
    """Fill ``bag`` from the footer and summary; False if there is no usable footer/summary."""
    footer_len = 9 + 20
    if bag.size < len(MAGIC) * 2 + footer_len:
        return False
    fh.seek(bag.size - len(MAGIC) - footer_len)
    tail = fh.read(footer_len + len(MAGIC))
    if tail[-len(MAGIC):] != MAGIC or tail[0] != Op.FOOTER:
        return False
    summary_start, summary_offset_start, _ = struct.unpack("<QQI", tail[9:29])
    footer_at = bag.size - len(MAGIC) - footer_len
    if summary_start == 0 or summary_start > footer_at:
        return False
    end = summary_offset_start if summary_offset_start else footer_at
    fh.seek(summary_start)
    summary = fh.read(end - summary_start)
    has_stats = has_chunks = False
    pos = 0
    while pos + 9 <= len(summary):
        op, length = struct.unpack_from("<BQ", summary, pos)
        body = summary[pos + 9:pos + 9 + length]
        if len(body) < length:
            return False
        pos += 9 + length
        r = _Reader(body, "summary")
        if op == Op.SCHEMA:
            _add_schema(bag, r)
        elif op == Op.CHANNEL:
            _add_channel(bag, r)
        elif op == Op.STATISTICS:
            has_stats = True
            r.u64()
            r.u16(), r.u32(), r.u32(), r.u32()
            chunk_count = r.u32()
            bag.start_ns, bag.end_ns = r.u64(), r.u64()
            counts = _Reader(r.take(r.u32()), "statistics")
            while counts.pos < len(counts.data):
                cid = counts.u16()
                bag.counts[cid] = counts.u64()
            has_chunks = has_chunks or chunk_count == 0
        elif op == Op.CHUNK_INDEX:
            has_chunks = True
            start, end_t, offset = r.u64(), r.u64(), r.u64()
            r.u64()
            r.take(r.u32())
            r.u64()
            bag.compressions.add(r.string() or "none")
            bag.chunks.append(_Chunk(offset, start, end_t))
        elif op == Op.METADATA_INDEX:
            offset, length_ = r.u64(), r.u64()
            if r.string() == ROSBAG2_METADATA_NAME:
                fh.seek(offset)
                raw = fh.read(length_)
                if len(raw) == length_ and raw[0] == Op.METADATA:
                    _add_metadata(bag, _Reader(raw[9:], "metadata"))
    if not (has_stats and has_chunks):
        # A summary without statistics or chunk indexes (another writer): read the data instead.
        bag.schemas.clear(), bag.channels.clear(), bag.chunks.clear(), bag.counts.clear()
        return False
    return True


def _add_schema(bag: Bag, r: _Reader) -> None:
    sid = r.u16()
    name, encoding = r.string(), r.string()
    bag.schemas[sid] = Schema(sid, name, encoding, r.take(r.u32()))


def _add_channel(bag: Bag, r: _Reader) -> None:
    cid, sid = r.u16(), r.u16()
    topic, encoding = r.string(), r.string()
    bag.channels[cid] = Channel(cid, sid, topic, encoding, r.string_map())


def _add_metadata(bag: Bag, r: _Reader) -> None:
    if r.string() != ROSBAG2_METADATA_NAME:
        return
    text = r.string_map().get(ROSBAG2_METADATA_KEY, "")
    try:
        doc = yaml.safe_load(text) if text else None
    except yaml.YAMLError:
        doc = None
    if isinstance(doc, dict):
        bag.metadata = doc.get("rosbag2_bagfile_information", doc)


def _scan(fh: Any, bag: Bag, pos: int) -> None:
    """Recover a file without footer: every complete record up to the first incomplete one."""
    bag.complete = False
    fh.seek(pos)
    reason = "end of file"
    stopped_at = None
    while True:
        head = fh.read(9)
        if not head:
            stopped_at = pos
            break
        if len(head) < 9:
            stopped_at, reason = pos, "incomplete record"
            break
        op, length = struct.unpack("<BQ", head)
        if pos + 9 + length > bag.size:
            stopped_at, reason = pos, "incomplete record"
            break
        if op in (Op.DATA_END, Op.FOOTER):
            reason = "end of data"
            break
        body = fh.read(length)
        r = _Reader(body, "data")
        try:
            if op == Op.SCHEMA:
                _add_schema(bag, r)
            elif op == Op.CHANNEL:
                _add_channel(bag, r)
            elif op == Op.MESSAGE:
                cid, _, t = struct.unpack_from("<HIQ", body)
                bag._loose.append((t, pos, cid, body[22:]))
                _count(bag, cid, t)
            elif op == Op.METADATA:
                _add_metadata(bag, r)
            elif op == Op.CHUNK:
                fh_pos = fh.tell()
                records = _decompress_chunk(body, bag.path)
                start, end = struct.unpack_from("<QQ", body)
                for sub_op, sub in _records(records):
                    sr = _Reader(sub, "chunk")
                    if sub_op == Op.SCHEMA:
                        _add_schema(bag, sr)
                    elif sub_op == Op.CHANNEL:
                        _add_channel(bag, sr)
                    elif sub_op == Op.MESSAGE:
                        cid, _, t = struct.unpack_from("<HIQ", sub)
                        _count(bag, cid, t)
                bag.compressions.add(_Reader(body[28:], "chunk").string() or "none")
                bag.chunks.append(_Chunk(pos, start, end))
                fh.seek(fh_pos)
        except (BagError, struct.error):
            stopped_at, reason = pos, "corrupt record"
            break
        pos += 9 + length
    bag.recovered = True
    if bag.message_count == 0 and stopped_at is not None:
        raise BagError(f"{bag.path}: truncated MCAP file (no footer, and no complete chunk before byte {stopped_at})")
    if stopped_at is None:
        where = "data complete, summary missing"
    elif reason == "end of file":
        where = "the file ends after the last complete record"
    else:
        where = f"dropped the {reason} at byte {stopped_at} of {bag.size}"
    bag.warning = (f"{bag.path}: no footer (writer killed?); recovered {bag.message_count} messages "
                   f"in {len(bag.chunks)} complete chunks ({where})")


def _count(bag: Bag, cid: int, t: int) -> None:
    if not bag.counts or bag.message_count == 0:
        bag.start_ns = bag.end_ns = t
    bag.counts[cid] = bag.counts.get(cid, 0) + 1
    bag.start_ns, bag.end_ns = min(bag.start_ns, t), max(bag.end_ns, t)


def _check_channels(bag: Bag) -> None:
    for c in bag.channels.values():
        schema = bag.schemas.get(c.schema_id)
        if c.schema_id == 0 or schema is None or not schema.data:
            raise BagError(f"{bag.path}: topic {c.topic} has no schema (message definition missing)")
        if schema.encoding not in SCHEMA_ENCODINGS:
            raise BagError(f"{bag.path}: topic {c.topic} has schema encoding '{schema.encoding}', "
                           f"expected {' or '.join(SCHEMA_ENCODINGS)}")
        if c.message_encoding != MESSAGE_ENCODING:
            raise BagError(f"{bag.path}: topic {c.topic} has message encoding '{c.message_encoding}', "
                           f"expected '{MESSAGE_ENCODING}'")
        c.type = schema.name


# --------------------------------------------------------------------------------------------
# Chunks
# --------------------------------------------------------------------------------------------

def _decompress_chunk(body: bytes, path: Path) -> bytes:
    r = _Reader(body, "chunk")
    r.u64(), r.u64()
    size, crc = r.u64(), r.u32()
    compression = r.string()
    data = r.take(r.u64())
    try:
        if compression == "":
            raw = bytes(data)
        elif compression == "zstd":
            import zstandard

            raw = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        elif compression == "lz4":
            import lz4.frame

            raw = lz4.frame.decompress(data)
        else:
            raise BagError(f"{path}: unsupported chunk compression '{compression}'")
    except BagError:
        raise
    except Exception as exc:  # the codecs raise their own error types
        raise BagError(f"{path}: corrupt {compression} chunk ({exc})") from None
    if len(raw) != size or (crc and zlib.crc32(raw) != crc):
        raise BagError(f"{path}: corrupt chunk (size or CRC mismatch)")
    return raw


def _read_chunk(fh: Any, offset: int, path: Path) -> bytes:
    fh.seek(offset)
    head = fh.read(9)
    if len(head) < 9 or head[0] != Op.CHUNK:
        raise BagError(f"{path}: chunk index points at byte {offset}, which holds no chunk")
    (length,) = struct.unpack_from("<Q", head, 1)
    body = fh.read(length)
    if len(body) < length:
        raise BagError(f"{path}: truncated chunk at byte {offset}")
    return _decompress_chunk(body, path)


def _records(data: bytes) -> Iterator[tuple[int, bytes]]:
    pos, n = 0, len(data)
    while pos + 9 <= n:
        op, length = struct.unpack_from("<BQ", data, pos)
        if pos + 9 + length > n:
            raise BagError("malformed chunk (record overruns it)")
        yield op, data[pos + 9:pos + 9 + length]
        pos += 9 + length


def _chunk_messages(data: bytes) -> Iterator[tuple[int, int, bytes]]:
    for op, body in _records(data):
        if op == Op.MESSAGE:
            cid, _, t = struct.unpack_from("<HIQ", body)
            yield cid, t, body[22:]


# --------------------------------------------------------------------------------------------
# Public helpers
# --------------------------------------------------------------------------------------------

def info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """What ``rtl bag info`` prints, as a dict (times in ns, size in bytes)."""
    bag = open_bag(path)
    size = bag.size
    if bag.directory is not None:
        size = sum(f.stat().st_size for f in bag.directory.iterdir() if f.is_file())
    topics = {}
    for cid, c in sorted(bag.channels.items()):
        topics[c.topic] = {"type": c.type, "count": bag.counts.get(cid, 0), "serialization_format": c.message_encoding,
                           "offered_qos_profiles": c.qos_profiles,
                           "type_hash": c.metadata.get("topic_type_hash", "")}
    count = bag.message_count
    return {
        "path": str(bag.directory or bag.path),
        "files": [bag.path.name],
        "size_bytes": size,
        "storage": "mcap",
        "profile": bag.profile,
        "ros_distro": bag.metadata.get("ros_distro", ""),
        "compression": ",".join(sorted(bag.compressions)) or "none",
        "chunk_count": len(bag.chunks),
        "message_count": count,
        "start_ns": bag.start_ns if count else 0,
        "end_ns": bag.end_ns if count else 0,
        "duration_ns": bag.end_ns - bag.start_ns if count else 0,
        "topics": topics,
        "complete": bag.complete,
        "recovered": bag.recovered,
        "warning": bag.warning,
    }


def iter_messages(path: str | os.PathLike[str] | Bag,
                  topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, bytes, int]]:
    """(topic, type 'pkg/msg/Type', cdr_bytes, log_time_ns) of a bag, in log-time order."""
    bag = path if isinstance(path, Bag) else open_bag(path)
    yield from bag.messages(topics)


def message_class(type_name: str) -> Any:
    """The rosidl Python class of 'pkg/msg/Type' (or 'pkg/Type'); BagError if not installed."""
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise BagError(f"not a message type name: '{type_name}'")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError):
        raise BagError(f"message type {type_name} is not installed (no Python module {parts[0]}.{parts[1]}"
                       f" with {parts[2]})") from None


def deserialize(type_name: str, data: bytes) -> Any:
    """A ROS message object from CDR bytes (needs rclpy and the type's Python package)."""
    from rclpy.serialization import deserialize_message

    return deserialize_message(data, message_class(type_name))


def _qos_of(channel: Channel) -> Any:
    """The QoS to replay a topic with: the first offered profile's reliability and durability."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10)
    profiles = channel.qos_profiles
    if profiles:
        first = profiles[0]
        if str(first.get("reliability", "")).lower() == "best_effort":
            qos.reliability = ReliabilityPolicy.BEST_EFFORT
        if str(first.get("durability", "")).lower() == "transient_local":
            qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


def play(path: str | os.PathLike[str] | Bag, rate: float = 1.0, topics: Iterable[str] | None = None,
         clock: bool = True, loop: bool = False, delay: float = 0.0, clock_hz: float = 40.0,
         log: Callable[[str], None] | None = None) -> int:
    """Publish a bag's messages with their original timing (relative to the first message,
    divided by ``rate``); return how many were published. Stops on Ctrl-C or SIGTERM.

    ``/clock``: a bag that holds ``/clock`` replays it like any topic (it is the recorded sim
    time); otherwise, with ``clock`` true, rosgraph_msgs/Clock is published at ``clock_hz`` with
    the bag's log time at the playback position. ``delay``: wall seconds to wait after creating
    the publishers (lets subscribers match). Confines DDS; inits and shuts down its own context.
    """
    if rate <= 0:
        raise ValueError(f"rate must be > 0 (got {rate})")
    if clock_hz <= 0:
        raise ValueError(f"clock_hz must be > 0 (got {clock_hz})")
    bag = path if isinstance(path, Bag) else open_bag(path)
    wanted = None if topics is None else {t if t.startswith("/") else "/" + t for t in topics}
    if wanted is not None and (missing := wanted - set(bag.topics)):
        raise BagError(f"{bag.path}: no topic {', '.join(sorted(missing))} in the bag")
    channels = [c for c in bag.channels.values() if wanted is None or c.topic in wanted]
    classes = {c.topic: message_class(c.type) for c in channels}
    synthetic_clock = clock and "/clock" not in bag.topics

    from rtl_common.dds import confine

    confine()
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from rtl_common.ros import SignalStop

    ctx = Context()
    rclpy.init(context=ctx)
    node = Node(f"rtl_bag_player_{os.getpid()}", context=ctx)
    published = 0
    # SIGTERM stops the playback like Ctrl-C; the handler only sets a flag (a handler that shut the
    # context down itself could deadlock on the context's lock)
    with SignalStop(ctx.ok, signals=("SIGTERM",)) as running:
        try:
            pubs = {c.topic: node.create_publisher(classes[c.topic], c.topic, _qos_of(c)) for c in channels}
            clock_pub = None
            if synthetic_clock:
                from rosgraph_msgs.msg import Clock
                from rclpy.qos import QoSProfile

                clock_pub = node.create_publisher(Clock, "/clock", QoSProfile(depth=10))
            if log:
                log(f"playing {bag.directory or bag.path}: {len(pubs)} topics, {bag.message_count} messages, "
                    f"rate {rate:g}" + (", /clock at %g Hz" % clock_hz if clock_pub else ""))
            _sleep_until(time.monotonic() + max(0.0, delay), running)
            while running.ok():
                published += _play_once(bag, pubs, clock_pub, rate, clock_hz, running, wanted)
                if not loop:
                    break
            _wait_acked(list(pubs.values()) + ([clock_pub] if clock_pub else []), 1.0)
        except KeyboardInterrupt:
            pass
        finally:
            node.destroy_node()
            ctx.try_shutdown()
    return published


def _wait_acked(publishers: list[Any], timeout: float) -> None:
    """Let reliable subscribers take the last messages before the publishers go away."""
    from rclpy.duration import Duration

    end = time.monotonic() + timeout
    for pub in publishers:
        left = end - time.monotonic()
        if left <= 0:
            return
        try:
            pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
        except Exception:  # best effort: not every rmw supports it
            return


def _sleep_until(deadline: float, running: Any) -> bool:
    """Sleep until ``deadline`` (monotonic s); False if ``running.ok()`` turned false first."""
    while running.ok():
        left = deadline - time.monotonic()
        if left <= 0:
            return True
        time.sleep(min(left, 0.05))
    return False


def _play_once(bag: Bag, pubs: dict[str, Any], clock_pub: Any, rate: float, clock_hz: float,
               running: Any, wanted: set[str] | None) -> int:
    t0: int | None = None
    wall0 = time.monotonic()
    next_clock = wall0
    clock_msg = None
    if clock_pub is not None:
        from rosgraph_msgs.msg import Clock

        clock_msg = Clock()
    n = 0

    def publish_clock(now: float) -> None:
        assert clock_msg is not None and t0 is not None
        t = t0 + int((now - wall0) * rate * 1e9)
        clock_msg.clock.sec, clock_msg.clock.nanosec = divmod(t, 1_000_000_000)
        clock_pub.publish(clock_msg)

    for topic, _, data, t in bag.messages(wanted):
        if t0 is None:
            t0 = t
            wall0 = next_clock = time.monotonic()
        due = wall0 + (t - t0) / rate * 1e-9
        while clock_pub is not None and next_clock <= due:
            if not _sleep_until(next_clock, running):
                return n
            publish_clock(next_clock)
            next_clock += 1.0 / clock_hz
        if not _sleep_until(due, running):
            return n
        pubs[topic].publish(data)
        n += 1
    return n
