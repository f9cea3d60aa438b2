"""Read bags with libraries that share no code with ours: `rosbags` and `mcap` (+ `mcap_ros2`).

Each reader returns ``{topic: [(log_time_ns, raw_cdr, plain_value), ...]}`` where ``plain_value``
is the decoded message as nested dicts/lists/scalars, so decoders can be compared field by field.
"""
from __future__ import annotations

import array
import dataclasses
import math
import struct
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np


def plain(value: Any) -> Any:
    """A decoded message of any of the three decoders (rosidl, rosbags, mcap_ros2) as plain data."""
    if hasattr(value, "get_fields_and_field_types"):  # rosidl (rclpy)
        return {k: plain(getattr(value, k)) for k in value.get_fields_and_field_types()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):  # rosbags
        return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name[:1].islower()}  # fields are lower case; constants (upper case) are not data
    if hasattr(value, "__slots__") and hasattr(value, "_type"):  # mcap_ros2 dynamic types
        return {k: plain(getattr(value, k)) for k in value.__slots__}
    if isinstance(value, (list, tuple, array.array, np.ndarray, bytes, bytearray)):
        return [plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    return value


def same(a: Any, b: Any) -> bool:
    """Deep equality of plain data, NaN equal to NaN, bool equal to 0/1."""
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def read_rosbags(bag_dir: Path) -> dict[str, list[tuple[int, bytes, Any]]]:
    """Through ``rosbags.rosbag2.Reader`` (needs metadata.yaml), custom types registered from
    the bag's own message definitions."""
    from rosbags.rosbag2 import Reader
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    out: dict[str, list[tuple[int, bytes, Any]]] = defaultdict(list)
    with Reader(bag_dir) as reader:
        types: dict[str, Any] = {}
        for conn in reader.connections:
            types.update(get_types_from_msg(conn.msgdef.data, conn.msgtype))
        store.register(types)
        for conn, t, raw in reader.messages():
            out[conn.topic].append((t, bytes(raw), plain(store.deserialize_cdr(raw, conn.msgtype))))
    return out


def read_mcap(mcap_file: Path) -> dict[str, list[tuple[int, bytes, Any]]]:
    """Through ``mcap.reader.make_reader`` (indexed reading) with the ``mcap_ros2`` decoder."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list[tuple[int, bytes, Any]]] = defaultdict(list)
    with open(mcap_file, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=True):
            out[channel.topic].append((message.log_time, bytes(message.data), plain(decoded)))
    return out


def stream_records(mcap_file: Path) -> tuple[int, list[tuple[str, int, bytes]], str]:
    """Read a (possibly footer-less) file record by record with ``mcap``'s stream reader until it
    stops: (complete chunks, [(topic, log_time, raw)], why it stopped)."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    chunks, messages, channels = 0, [], {}
    why = "end"
    with open(mcap_file, "rb") as fh:
        try:
            for record in StreamReader(fh, emit_chunks=True, validate_crcs=True).records:
                if isinstance(record, Chunk):
                    chunks += 1
                    for sub in breakup_chunk(record, validate_crc=True):
                        if isinstance(sub, Channel):
                            channels[sub.id] = sub.topic
                        elif isinstance(sub, Message):
                            messages.append((channels[sub.channel_id], sub.log_time, bytes(sub.data)))
                elif isinstance(record, Channel):
                    channels[record.id] = record.topic
        except (McapError, EOFError, ValueError, struct.error) as exc:
            why = f"{type(exc).__name__}: {exc}"
    return chunks, messages, why

