"""Messages as plain data, whichever library decoded them, so that the values of one message read by rclpy,
mcap_ros2 and rosbags compare with ``==``; and sample values for any type rosbags parsed from a definition.

Shared by the recorder test (a real recording) and the MCAP unit test (every recorded type).
"""

from __future__ import annotations

import array
import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader
from rosbags.typesys.base import Nodetype

from pg_bringup.mcap_io import GeneratedTypesDecoderFactory

_INTEGER_RANGES = {
    "int8": (-128, 127),
    "uint8": (0, 255),
    # ROS 2 says both are 8-bit unsigned, but rosbags reads byte and mcap_ros2 writes char as signed: 0..127
    # is what every reader agrees on.
    "byte": (0, 127),
    "char": (0, 127),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
}


def plain(message: Any) -> Any:
    """A decoded message → nested dicts (field name → value) and lists of Python scalars. Knows rclpy messages
    (``get_fields_and_field_types``), rosbags' dataclasses and mcap_ros2's namespaces (fields in ``__slots__``);
    byte strings, numpy arrays and ``array.array`` become lists of numbers."""
    if hasattr(message, "get_fields_and_field_types"):
        return {name: plain(getattr(message, name)) for name in message.get_fields_and_field_types()}
    if dataclasses.is_dataclass(message) and not isinstance(message, type):
        # rosbags' dataclasses also carry the type name and the constants as fields.
        names = [f.name for f in dataclasses.fields(message) if not f.name.startswith("__") and not f.name.isupper()]
        return {name: plain(getattr(message, name)) for name in names}
    if hasattr(message, "_type") and hasattr(type(message), "__slots__"):
        return {name: plain(getattr(message, name)) for name in type(message).__slots__}
    if isinstance(message, (bytes, bytearray)):
        return list(message)
    if isinstance(message, np.ndarray):
        return message.tolist()
    if isinstance(message, (list, tuple, array.array)):
        return [plain(value) for value in message]
    if isinstance(message, np.generic):
        return message.item()
    return message


def sample(types: dict, type_name: str, seed: int = 1) -> dict:
    """Values for every field of ``type_name`` (recursively) from a rosbags types dict
    (``get_types_from_msg``), deterministic in ``seed``: integers at both ends of their range, floats that
    float32 holds exactly, non-ASCII strings, two elements per sequence."""
    counter = iter(range(seed * 1000, seed * 1000 + 100_000))

    def base(kind: str) -> Any:
        k = next(counter)
        if kind == "bool":
            return k % 2 == 0
        if kind in _INTEGER_RANGES:
            low, high = _INTEGER_RANGES[kind]
            return (low, high, (low + high) // 2 + k % 7)[k % 3]
        if kind in ("float32", "float64"):
            return (k % 97) * 0.25 - 8.0
        if kind in ("string", "wstring"):
            return f"s{k} é✓"
        raise ValueError(f"no sample value for '{kind}'")

    def value(desc: tuple, depth: int) -> Any:
        node, rest = desc
        if node == Nodetype.BASE:
            return base(rest[0])
        if node == Nodetype.NAME:
            return message(rest, depth + 1)
        if node == Nodetype.ARRAY:
            return [value(rest[0], depth) for _ in range(rest[1])]
        if node == Nodetype.SEQUENCE:
            count = 0 if depth > 4 else (1 if rest[1] == 1 else 2)
            return [value(rest[0], depth) for _ in range(count)]
        raise ValueError(f"no sample value for {desc}")

    def message(name: str, depth: int) -> dict:
        _constants, fields = types[name]
        return {field_name: value(desc, depth) for field_name, desc in fields}

    return message(type_name, 0)


def read_with_rosbags(path: Path) -> dict[str, list]:
    """rosbags' messages per topic, in log-time order."""
    messages: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for conn, _stamp, raw in reader.messages():
            messages.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return messages


def read_with_mcap_ros2(path: Path) -> dict[str, list]:
    """mcap_ros2's messages per topic, in log-time order: ``read_ros2_messages`` with the mcap_io factory that
    also decodes the channels of ``_FeedbackMessage`` types (whose names mcap_ros2 0.6 refuses)."""
    messages: dict[str, list] = {}
    with path.open("rb") as f:
        reader = make_reader(f, decoder_factories=[GeneratedTypesDecoderFactory()])
        for m in read_ros2_messages(reader):
            messages.setdefault(m.channel.topic, []).append(m.ros_msg)
    return messages


def channel_types(path: Path) -> dict[str, tuple[str, int]]:
    """topic → (schema name, message count) from the file's summary."""
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    return {
        c.topic: (summary.schemas[c.schema_id].name, summary.statistics.channel_message_counts.get(c.id, 0))
        for c in summary.channels.values()
    }
