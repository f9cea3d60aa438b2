"""MCAP writer in the rosbag2 layout (ROS-free): what the recorder and the coordinator log with.

A bag is a directory ``<dir>/`` holding ``<name>_0.mcap`` and, once closed, ``metadata.yaml``,
laid out as rosbag2 (Jazzy, storage ``mcap``, metadata version 9) writes it, so ``ros2 bag``,
the ``rosbags`` and ``mcap`` libraries and Foxglove read it:

* header profile ``ros2``; one schema per message type, named ``pkg/msg/Type``, encoding
  ``ros2msg``, whose data is the type's ``.msg`` text followed by every type it depends on, once
  each, each preceded by a line of 80 ``=`` and ``MSG: pkg/Type``; message encoding ``cdr``;
* channel metadata ``offered_qos_profiles`` (YAML list, rosbag2 v9 spelling) and
  ``topic_type_hash`` (``RIHS01_...``, from the ``.json`` type description next to the ``.msg``);
* chunked records (zstd, lz4 or uncompressed), a message index after every chunk, and a summary
  with schemas, channels, statistics, chunk indexes and the index of the ``rosbag2`` metadata
  record (key ``serialized_metadata``: the same YAML as ``metadata.yaml``).

Crash safety: schemas and channels are written to the file as soon as a topic is added, and a
chunk is written and flushed to the OS when it reaches ``chunk_size`` bytes or when
``flush_interval_s`` (wall time) has passed since its first message. A process killed with
SIGKILL therefore leaves a file without summary or footer whose complete chunks all hold;
:mod:`rtl_bringup.bag` recovers them. Call :meth:`BagWriter.flush_if_due` from a timer when
messages may stop arriving, so the last chunk does not wait for the next message.

Message definitions are read from ``.msg`` files on disk (``<prefix>/share/<pkg>/msg/``, with
prefixes from ``AMENT_PREFIX_PATH``, ``sys.prefix`` and the install location of the ``<pkg>``
Python package); nothing here imports rclpy, except :meth:`BagWriter.write_message`, which
serialises a message object with ``rclpy.serialization`` when rclpy is importable.
"""
from __future__ import annotations

import importlib.util
import json
import os
import struct
import sys
import threading
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import yaml

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
METADATA_VERSION = 9  # rosbag2 metadata.yaml version written by Jazzy
ROSBAG2_METADATA_NAME = "rosbag2"
ROSBAG2_METADATA_KEY = "serialized_metadata"
DEFINITION_SEPARATOR = "=" * 80


class Op:
    """MCAP record opcodes."""

    HEADER = 0x01
    FOOTER = 0x02
    SCHEMA = 0x03
    CHANNEL = 0x04
    MESSAGE = 0x05
    CHUNK = 0x06
    MESSAGE_INDEX = 0x07
    CHUNK_INDEX = 0x08
    ATTACHMENT = 0x09
    ATTACHMENT_INDEX = 0x0A
    STATISTICS = 0x0B
    METADATA = 0x0C
    METADATA_INDEX = 0x0D
    SUMMARY_OFFSET = 0x0E
    DATA_END = 0x0F


# Types of the ROS 2 interface definition language that are not messages.
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

_INFINITE = {"sec": 9223372036, "nsec": 854775807}  # rmw's "infinite" duration, as rosbag2 writes it
QOS_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration", "avoid_ros_namespace_conventions")


class MessageDefinitionError(LookupError):
    """A message type whose ``.msg`` definition (or a dependency's) cannot be found or parsed."""


# --------------------------------------------------------------------------------------------
# Message definitions from .msg files
# --------------------------------------------------------------------------------------------

def split_type_name(type_name: str) -> tuple[str, str]:
    """``(pkg, Type)`` of ``pkg/msg/Type`` or ``pkg/Type``; ValueError for anything else."""
    parts = type_name.strip().split("/")
    if len(parts) == 3 and parts[1] == "msg" and all(parts):
        return parts[0], parts[2]
    if len(parts) == 2 and all(parts):
        return parts[0], parts[1]
    raise ValueError(f"not a message type name: {type_name!r} (expected 'pkg/msg/Type')")


def share_prefixes(package: str | None = None) -> list[Path]:
    """Install prefixes to search for ``share/<pkg>/msg``: AMENT_PREFIX_PATH, sys.prefix, and the
    nearest parent of the Python package ``package``'s directory that has ``share/<package>``."""
    prefixes = [Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(Path(sys.prefix))
    if package:
        try:
            spec = importlib.util.find_spec(package)
        except (ImportError, ValueError):
            spec = None
        for location in (spec.submodule_search_locations or []) if spec else []:
            found = next((p for p in Path(location).resolve().parents if (p / "share" / package).is_dir()), None)
            if found is not None:
                prefixes.append(found)
    unique: list[Path] = []
    for p in prefixes:
        if p not in unique:
            unique.append(p)
    return unique


def msg_path(type_name: str) -> Path:
    """The ``.msg`` file of ``pkg/msg/Type``; MessageDefinitionError if none is installed."""
    package, name = split_type_name(type_name)
    prefixes = share_prefixes(package)
    for prefix in prefixes:
        path = prefix / "share" / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path
    searched = ", ".join(str(p / "share" / package / "msg") for p in prefixes)
    raise MessageDefinitionError(f"no definition of {package}/msg/{name} (searched {searched})")


def field_types(text: str, package: str) -> list[str]:
    """The message types (``pkg/Type``) that the fields of a ``.msg`` text refer to, in order."""
    found: list[str] = []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        token = line.split()[0]
        base = token.split("[", 1)[0].split("<=", 1)[0]
        if base in PRIMITIVE_TYPES:
            continue
        if "/" in base:
            pkg, name = split_type_name(base)
        elif base == "Header":
            pkg, name = "std_msgs", "Header"
        else:
            pkg, name = package, base
        ref = f"{pkg}/{name}"
        if ref not in found:
            found.append(ref)
    return found


def message_definition(type_name: str) -> str:
    """The rosbag2 ``ros2msg`` schema text of ``type_name``: its ``.msg`` text, then each type it
    depends on (recursively, depth first, once each) after a ``====...`` line and ``MSG: pkg/Type``."""
    package, name = split_type_name(type_name)
    root = msg_path(type_name).read_text()
    parts = [root]
    seen = {f"{package}/{name}"}

    def visit(text: str, pkg: str) -> None:
        for ref in field_types(text, pkg):
            if ref in seen:
                continue
            seen.add(ref)
            dep_text = msg_path(ref).read_text()
            parts.append(f"\n{DEFINITION_SEPARATOR}\nMSG: {ref}\n{dep_text}")
            visit(dep_text, ref.split("/")[0])

    visit(root, package)
    return "".join(parts)


def type_hash(type_name: str) -> str:
    """The ``RIHS01_...`` hash of ``type_name`` from its installed ``.json`` description, or ''."""
    try:
        path = msg_path(type_name).with_suffix(".json")
        package, name = split_type_name(type_name)
        for entry in json.loads(path.read_text()).get("type_hashes", []):
            if entry.get("type_name") == f"{package}/msg/{name}":
                return str(entry.get("hash_string", ""))
    except (OSError, ValueError, MessageDefinitionError):
        pass
    return ""


# --------------------------------------------------------------------------------------------
# QoS profiles as rosbag2 records them
# --------------------------------------------------------------------------------------------

def default_qos() -> dict[str, Any]:
    """rclpy's default publisher profile (keep_last 10, reliable, volatile) as a rosbag2 dict."""
    return {"history": "keep_last", "depth": 10, "reliability": "reliable", "durability": "volatile",
            "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE), "liveliness": "automatic",
            "liveliness_lease_duration": dict(_INFINITE), "avoid_ros_namespace_conventions": False}


def _duration_dict(value: Any) -> dict[str, int]:
    if isinstance(value, Mapping):
        return {"sec": int(value["sec"]), "nsec": int(value["nsec"])}
    ns = int(getattr(value, "nanoseconds", value))
    if ns >= 2**63 - 1 or ns < 0:
        return dict(_INFINITE)
    sec, nsec = divmod(ns, 1_000_000_000)
    return {"sec": sec, "nsec": nsec}


def _policy_name(value: Any) -> str:
    name = getattr(value, "name", value)
    return str(name).lower()


def qos_dict(profile: Any = None) -> dict[str, Any]:
    """A QoS profile in rosbag2's v9 spelling, from a dict (merged over :func:`default_qos`), an
    rclpy ``QoSProfile`` (duck-typed, rclpy is not imported) or None (the default profile)."""
    out = default_qos()
    if profile is None:
        return out
    if isinstance(profile, Mapping):
        unknown = set(profile) - set(QOS_KEYS)
        if unknown:
            raise ValueError(f"unknown QoS keys {sorted(unknown)} (known: {', '.join(QOS_KEYS)})")
        items = dict(profile)
    else:
        items = {k: getattr(profile, k) for k in QOS_KEYS if hasattr(profile, k)}
    for key, value in items.items():
        if key in ("deadline", "lifespan", "liveliness_lease_duration"):
            out[key] = _duration_dict(value)
        elif key == "depth":
            out[key] = int(value)
        elif key == "avoid_ros_namespace_conventions":
            out[key] = bool(value)
        else:
            out[key] = _policy_name(value)
    return out


def qos_yaml(profiles: Iterable[Mapping[str, Any]]) -> str:
    """The ``offered_qos_profiles`` channel metadata value: a YAML list ('' for none)."""
    items = [dict(p) for p in profiles]
    return yaml.safe_dump(items, default_flow_style=False, sort_keys=False).strip() if items else ""


# --------------------------------------------------------------------------------------------
# Serialising message objects (rclpy only when called)
# --------------------------------------------------------------------------------------------

_PRIMITIVE_SIZES = {"boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "int16": 2, "uint16": 2,
                    "int32": 4, "uint32": 4, "float": 4, "int64": 8, "uint64": 8, "double": 8}


class _NoLength(Exception):
    """A field whose CDR length this module does not compute (e.g. wstring)."""


def _align(pos: int, n: int) -> int:
    return pos + (-pos) % n


def _cdr_end(value: Any, ftype: str, pos: int) -> int:
    """Offset after ``value`` of rosidl type string ``ftype`` serialised (plain CDR) at ``pos``."""
    if ftype in _PRIMITIVE_SIZES:
        n = _PRIMITIVE_SIZES[ftype]
        return _align(pos, n) + n
    if ftype == "string" or ftype.startswith("string<"):
        return _align(pos, 4) + 4 + len(value.encode("utf-8")) + 1
    if ftype.startswith("sequence<"):
        inner = ftype[len("sequence<"):-1].rsplit(",", 1)[0].strip() if "," in ftype else ftype[9:-1]
        pos = _align(pos, 4) + 4
        return _cdr_items(value, inner, pos)
    if ftype.endswith("]"):
        return _cdr_items(value, ftype[:ftype.rindex("[")], pos)
    if "/" in ftype:
        return _cdr_message_end(value, pos)
    raise _NoLength(ftype)


def _cdr_items(values: Any, ftype: str, pos: int) -> int:
    if ftype in _PRIMITIVE_SIZES:
        n, count = _PRIMITIVE_SIZES[ftype], len(values)
        return _align(pos, n) + n * count if count else pos
    for v in values:
        pos = _cdr_end(v, ftype, pos)
    return pos


def _cdr_message_end(msg: Any, pos: int) -> int:
    fields = msg.get_fields_and_field_types()
    if not fields:  # rosidl gives empty messages one uint8 member
        return pos + 1
    for name, ftype in fields.items():
        pos = _cdr_end(getattr(msg, name), ftype, pos)
    return pos


def cdr_length(msg: Any) -> int | None:
    """Exact byte length of ``msg`` in plain little-endian CDR with its 4-byte encapsulation
    header, or None for field types not handled here (wstring)."""
    try:
        return 4 + _cdr_message_end(msg, 0)
    except _NoLength:
        return None


def serialize(msg: Any) -> bytes:
    """CDR bytes of a ROS message object, through ``rclpy.serialization`` (imported lazily).

    rclpy's ``serialize_message`` (rmw_fastrtps, Jazzy) returns a buffer sized by Fast CDR's upper
    bound, so a message ending in an empty sequence of 8-byte elements carries 4-8 junk bytes
    that strict readers (rosbags) reject; the buffer is cut to the exact CDR length, which is
    what the same message carries over DDS.
    """
    try:
        from rclpy.serialization import serialize_message
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise RuntimeError("serialising message objects needs rclpy; pass CDR bytes to write() instead") from exc
    data = serialize_message(msg)
    if data[:2] in (b"\x00\x01", b"\x00\x00"):  # plain CDR (LE or BE) encapsulation
        n = cdr_length(msg)
        if n is not None and n < len(data):
            return data[:n]
    return data


# --------------------------------------------------------------------------------------------
# MCAP primitives
# --------------------------------------------------------------------------------------------

def _string(s: str) -> bytes:
    b = s.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def _string_map(m: Mapping[str, str]) -> bytes:
    body = b"".join(_string(k) + _string(v) for k, v in m.items())
    return struct.pack("<I", len(body)) + body


def _record(op: int, body: bytes) -> bytes:
    return struct.pack("<BQ", op, len(body)) + body


def _compressor(compression: str) -> tuple[str, Callable[[bytes], bytes]]:
    """(MCAP compression name, function) for 'zstd', 'lz4' or 'none'."""
    if compression == "zstd":
        import zstandard

        return "zstd", zstandard.ZstdCompressor(level=3).compress
    if compression == "lz4":
        import lz4.frame

        return "lz4", lz4.frame.compress
    if compression in ("none", ""):
        return "", bytes  # not called: uncompressed chunks are written from the buffer itself
    raise ValueError(f"compression must be 'zstd', 'lz4' or 'none' (got {compression!r})")


@dataclass
class _Channel:
    id: int
    topic: str
    type_name: str
    schema_id: int
    qos: list[dict[str, Any]]
    type_hash: str
    count: int = 0
    sequence: int = 0


@dataclass
class _ChunkIndex:
    start: int
    end: int
    offset: int
    length: int
    index_offsets: dict[int, int]
    index_length: int
    compressed_size: int
    uncompressed_size: int


@dataclass
class _OpenChunk:
    data: bytearray = field(default_factory=bytearray)
    index: dict[int, list[int]] = field(default_factory=dict)  # channel id -> [t0, off0, t1, off1, ...]
    start: int = 0
    end: int = 0
    opened: float = 0.0


class BagWriter:
    """Write one rosbag2-layout MCAP bag into ``directory`` (see the module docstring).

    ``compression``: 'zstd' (default), 'lz4' or 'none', per chunk. ``chunk_size``: uncompressed
    bytes after which a chunk is written. ``flush_interval_s``: wall seconds after which an open
    chunk is written even if small (bounds what a SIGKILL can lose). ``name``: file stem, default
    the directory's name (rosbag2 writes ``<dir>/<dir>_0.mcap``). Thread-safe.
    """

    def __init__(self, directory: str | os.PathLike[str], compression: str = "zstd",
                 chunk_size: int = 1 << 20, flush_interval_s: float = 1.0, name: str | None = None,
                 ros_distro: str | None = None) -> None:
        if chunk_size <= 0:
            raise ValueError(f"chunk_size must be > 0 (got {chunk_size})")
        if flush_interval_s <= 0:
            raise ValueError(f"flush_interval_s must be > 0 (got {flush_interval_s})")
        self.directory = Path(directory)
        self.compression, self._compress = _compressor(compression)
        self.chunk_size = int(chunk_size)
        self.flush_interval_s = float(flush_interval_s)
        self.ros_distro = ros_distro or os.environ.get("ROS_DISTRO") or "jazzy"
        stem = name or self.directory.resolve().name
        self.directory.mkdir(parents=True, exist_ok=True)
        existing = [p.name for p in self.directory.iterdir() if p.suffix == ".mcap" or p.name == "metadata.yaml"]
        if existing:
            raise FileExistsError(f"{self.directory} already holds a bag ({', '.join(sorted(existing))})")
        self.path = self.directory / f"{stem}_0.mcap"
        self.metadata_path = self.directory / "metadata.yaml"
        self._lock = threading.RLock()
        self._fh = open(self.path, "wb")
        self._pos = 0
        self._crc = 0
        self._schemas: dict[str, tuple[int, bytes]] = {}  # type name -> (id, schema record)
        self._channels: dict[str, _Channel] = {}
        self._channel_records: list[bytes] = []
        self._chunks: list[_ChunkIndex] = []
        self._chunk = _OpenChunk()
        self.message_count = 0
        self._start = 0
        self._end = 0
        self.closed = False
        self._emit(MAGIC + _record(Op.HEADER, _string(PROFILE) + _string("rtl_common.mcap_writer")))
        self._fh.flush()

    # -- topics ---------------------------------------------------------------------------------

    def add_topic(self, topic: str, type_name: str, qos_profile: Any = None,
                  type_description_hash: str | None = None) -> int:
        """Register ``topic`` of ``type_name`` ('pkg/msg/Type'); return its channel id.

        ``qos_profile``: the publishers' offered QoS, one profile (dict in rosbag2 spelling, or an
        rclpy QoSProfile) or a list of them; None records no profile. Adding a known topic again
        with the same type is a no-op; with another type it is a ValueError.
        """
        package, name = split_type_name(type_name)
        type_name = f"{package}/msg/{name}"
        with self._lock:
            self._check_open()
            known = self._channels.get(topic)
            if known is not None:
                if known.type_name != type_name:
                    raise ValueError(f"topic {topic} is already recorded as {known.type_name}, not {type_name}")
                return known.id
            if qos_profile is None:
                profiles: list[dict[str, Any]] = []
            elif isinstance(qos_profile, (list, tuple)):
                profiles = [qos_dict(p) for p in qos_profile]
            else:
                profiles = [qos_dict(qos_profile)]
            schema = self._schemas.get(type_name)
            out = bytearray()
            if schema is None:
                data = message_definition(type_name).encode("utf-8")
                schema_id = len(self._schemas) + 1
                rec = _record(Op.SCHEMA, struct.pack("<H", schema_id) + _string(type_name)
                              + _string(SCHEMA_ENCODING) + struct.pack("<I", len(data)) + data)
                self._schemas[type_name] = (schema_id, rec)
                out += rec
            else:
                schema_id = schema[0]
            digest = type_hash(type_name) if type_description_hash is None else type_description_hash
            channel = _Channel(len(self._channels) + 1, topic, type_name, schema_id, profiles, digest)
            meta = {"offered_qos_profiles": qos_yaml(profiles), "topic_type_hash": digest}
            rec = _record(Op.CHANNEL, struct.pack("<HH", channel.id, schema_id) + _string(topic)
                          + _string(MESSAGE_ENCODING) + _string_map(meta))
            self._channel_records.append(rec)
            out += rec
            self._channels[topic] = channel
            # Outside any chunk, right away: a reader of a killed recorder's file finds them.
            self._emit(bytes(out))
            self._fh.flush()
            return channel.id

    @property
    def topics(self) -> dict[str, str]:
        """Recorded topics and their types."""
        return {t: c.type_name for t, c in self._channels.items()}

    # -- messages -------------------------------------------------------------------------------

    def write(self, topic: str, data: bytes | bytearray | memoryview, log_time_ns: int,
              publish_time_ns: int | None = None) -> None:
        """Append one CDR-serialised message of a registered topic (times in ns)."""
        log_time = int(log_time_ns)
        publish_time = log_time if publish_time_ns is None else int(publish_time_ns)
        with self._lock:
            self._check_open()
            channel = self._channels.get(topic)
            if channel is None:
                raise KeyError(f"topic {topic} was not added (call add_topic first)")
            channel.sequence += 1
            channel.count += 1
            chunk = self._chunk
            if not chunk.data:
                chunk.start = chunk.end = log_time
                chunk.opened = time.monotonic()
            offset = len(chunk.data)
            chunk.data += struct.pack("<BQHIQQ", Op.MESSAGE, 22 + len(data), channel.id,
                                      channel.sequence & 0xFFFFFFFF, log_time, publish_time)
            chunk.data += data
            entries = chunk.index.get(channel.id)
            if entries is None:
                entries = chunk.index[channel.id] = []
            entries.append(log_time)
            entries.append(offset)
            chunk.start = min(chunk.start, log_time)
            chunk.end = max(chunk.end, log_time)
            if self.message_count == 0:
                self._start = self._end = log_time
            else:
                self._start = min(self._start, log_time)
                self._end = max(self._end, log_time)
            self.message_count += 1
            if len(chunk.data) >= self.chunk_size or time.monotonic() - chunk.opened >= self.flush_interval_s:
                self._write_chunk()

    def write_message(self, topic: str, msg: Any, t_ns: int, publish_time_ns: int | None = None) -> None:
        """Serialise a ROS message object with rclpy and write it; adds the topic on first use
        (type from the message class, default QoS). Needs rclpy; :meth:`write` does not."""
        if topic not in self._channels:
            cls = type(msg)
            self.add_topic(topic, f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}", qos_dict())
        self.write(topic, serialize(msg), t_ns, publish_time_ns)

    def flush(self) -> None:
        """Write the open chunk (if any) and flush the file to the OS."""
        with self._lock:
            if not self.closed:
                self._write_chunk()
                self._fh.flush()

    def flush_if_due(self) -> None:
        """Write the open chunk if it is older than ``flush_interval_s`` (call from a timer)."""
        with self._lock:
            if not self.closed and self._chunk.data and \
                    time.monotonic() - self._chunk.opened >= self.flush_interval_s:
                self._write_chunk()

    # -- closing --------------------------------------------------------------------------------

    def close(self) -> None:
        """Write the last chunk, the rosbag2 metadata record, the summary and footer, then
        ``metadata.yaml``. Safe to call twice."""
        with self._lock:
            if self.closed:
                return
            self._write_chunk()
            info = self.bag_metadata()
            body = _string(ROSBAG2_METADATA_NAME) + _string_map(
                {ROSBAG2_METADATA_KEY: yaml.safe_dump(info, default_flow_style=False, sort_keys=False)})
            metadata_offset = self._pos
            metadata_record = _record(Op.METADATA, body)
            self._emit(metadata_record)
            self._emit(_record(Op.DATA_END, struct.pack("<I", self._crc)))
            self._write_summary(metadata_offset, len(metadata_record))
            self._fh.close()
            self.closed = True
            tmp = self.metadata_path.with_suffix(".yaml.tmp")
            tmp.write_text(yaml.safe_dump({"rosbag2_bagfile_information": info},
                                          default_flow_style=False, sort_keys=False))
            tmp.replace(self.metadata_path)

    def bag_metadata(self) -> dict[str, Any]:
        """The rosbag2 ``rosbag2_bagfile_information`` mapping for what was written so far."""
        duration = self._end - self._start if self.message_count else 0
        start = self._start if self.message_count else 0
        return {
            "version": METADATA_VERSION,
            "storage_identifier": "mcap",
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": self.message_count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": c.topic, "type": c.type_name, "serialization_format": MESSAGE_ENCODING,
                                    "offered_qos_profiles": c.qos, "type_description_hash": c.type_hash},
                 "message_count": c.count}
                for c in self._channels.values()],
            # rosbag2's own (file/message) compression; MCAP chunk compression is internal to the file.
            "compression_format": "",
            "compression_mode": "",
            "relative_file_paths": [self.path.name],
            "files": [{"path": self.path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": self.message_count}],
            "custom_data": None,
            "ros_distro": self.ros_distro,
        }

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- internals ------------------------------------------------------------------------------

    def _check_open(self) -> None:
        if self.closed:
            raise ValueError(f"bag {self.path} is closed")

    def _emit(self, data: bytes | bytearray | memoryview) -> None:
        self._fh.write(data)
        self._crc = zlib.crc32(data, self._crc)
        self._pos += len(data)

    def _write_chunk(self) -> None:
        chunk = self._chunk
        if not chunk.data:
            return
        raw = chunk.data
        compressed = self._compress(raw) if self.compression else memoryview(raw)
        comp_name = _string(self.compression)
        body_len = 8 + 8 + 8 + 4 + len(comp_name) + 8 + len(compressed)
        head = (struct.pack("<BQQQQI", Op.CHUNK, body_len, chunk.start, chunk.end, len(raw), zlib.crc32(raw))
                + comp_name + struct.pack("<Q", len(compressed)))
        chunk_offset = self._pos
        chunk_length = len(head) + len(compressed)
        indexes = bytearray()
        index_offsets: dict[int, int] = {}
        for channel_id in sorted(chunk.index):
            entries = chunk.index[channel_id]
            index_offsets[channel_id] = chunk_offset + chunk_length + len(indexes)
            pairs = struct.pack(f"<{len(entries)}Q", *entries)
            indexes += _record(Op.MESSAGE_INDEX, struct.pack("<HI", channel_id, len(pairs)) + pairs)
        self._emit(head)
        self._emit(compressed)
        self._emit(indexes)
        self._fh.flush()
        self._chunks.append(_ChunkIndex(chunk.start, chunk.end, chunk_offset, chunk_length, index_offsets,
                                        len(indexes), len(compressed), len(raw)))
        self._chunk = _OpenChunk()

    def _write_summary(self, metadata_offset: int, metadata_length: int) -> None:
        summary_start = self._pos
        groups: list[tuple[int, bytes]] = []
        groups.append((Op.SCHEMA, b"".join(rec for _, rec in self._schemas.values())))
        groups.append((Op.CHANNEL, b"".join(self._channel_records)))
        counts = b"".join(struct.pack("<HQ", c.id, c.count) for c in self._channels.values())
        stats = struct.pack("<QHIIIIQQ", self.message_count, len(self._schemas), len(self._channels), 0, 1,
                            len(self._chunks), self._start, self._end) + struct.pack("<I", len(counts)) + counts
        groups.append((Op.STATISTICS, _record(Op.STATISTICS, stats)))
        indexes = bytearray()
        for c in self._chunks:
            offsets = b"".join(struct.pack("<HQ", k, v) for k, v in c.index_offsets.items())
            indexes += _record(Op.CHUNK_INDEX, struct.pack("<QQQQ", c.start, c.end, c.offset, c.length)
                               + struct.pack("<I", len(offsets)) + offsets
                               + struct.pack("<Q", c.index_length) + _string(self.compression)
                               + struct.pack("<QQ", c.compressed_size, c.uncompressed_size))
        groups.append((Op.CHUNK_INDEX, bytes(indexes)))
        metadata_index = struct.pack("<QQ", metadata_offset, metadata_length) + _string(ROSBAG2_METADATA_NAME)
        groups.append((Op.METADATA_INDEX, _record(Op.METADATA_INDEX, metadata_index)))
        summary = bytearray()
        offsets = bytearray()
        for op, data in groups:
            if data:
                offsets += _record(Op.SUMMARY_OFFSET, struct.pack("<BQQ", op, summary_start + len(summary), len(data)))
                summary += data
        summary_offset_start = summary_start + len(summary)
        footer_head = struct.pack("<BQQQ", Op.FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(bytes(summary) + bytes(offsets) + footer_head)
        self._fh.write(bytes(summary) + bytes(offsets) + footer_head + struct.pack("<I", crc) + MAGIC)
        self._fh.flush()
