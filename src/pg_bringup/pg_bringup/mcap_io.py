"""Record and read ROS 2 runs as MCAP files the way rosbag2 writes them (``rosbag2_storage_mcap``, jazzy).

What a file holds, so that ``ros2 bag``, Foxglove, ``mcap_ros2`` and ``rosbags`` read it:

- profile ``ros2``; one schema per message type, named as the type (``sensor_msgs/msg/JointState``), encoding
  ``ros2msg``: the type's definition followed by every dependency, each once, after a line of 80 ``=`` and
  ``MSG: pkg/msg/Type`` (depth first, dependencies of a type in sorted order, as rosbag2's
  ``LocalMessageDefinitionSource`` builds it), read from the installed interface files
  (``<share>/<pkg>/msg/*.msg``, ``.srv``, ``.action``); the types rosidl generates around an action or a
  service (``Name_FeedbackMessage`` of the ``_action/feedback`` topics, ``Name_Event`` of service
  introspection, the action's ``SendGoal``/``GetResult`` parts), which rosbag2 on jazzy leaves empty, are
  written out in the same form, with fields as rosidl generates them;
- one channel per topic, message encoding ``cdr``, metadata ``offered_qos_profiles`` (YAML, rosbag2's v9
  layout) and ``topic_type_hash`` (``RIHS01_…``, given by the caller);
- messages as the raw CDR bytes of the subscription (``raw=True``), log time = reception time (ns);
- chunked and compressed (zstd or lz4), with the summary section and, at close, a Metadata record ``rosbag2``
  whose ``serialized_metadata`` is the bag's metadata YAML (what ``metadata.yaml`` would hold).

A recording is written to ``<name>.part`` and renamed to ``<name>`` when closed, so a run that is killed never
leaves a half-written file under the final name; every finished chunk reaches the operating system at once,
and :func:`recover` turns the ``.part`` file back into a complete MCAP with the messages of its finished chunks.
rosbags parses every schema into the type rosidl generated (the RIHS01 hash of what it parsed is rosidl's).
mcap_ros2 0.6 parses every section of the schemas of messages, action feedback and service events, but
refuses the generated names as message names: ``Name_FeedbackMessage``, ``Name_Event`` as the schema name
(which ``ros2 bag`` takes as the topic type, so it must stay), ``Name_SendGoal_Request`` and the like
anywhere. :class:`GeneratedTypesDecoderFactory` decodes the first two kinds with mcap_ros2 all the same.
This module does not use rclpy.
"""

from __future__ import annotations

import os
import re
import struct
import sys
import threading
import time
import zlib
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, StreamReader
from mcap.writer import CompressionType
from mcap.writer import Writer as _McapWriter
from mcap_ros2._dynamic import generate_dynamic
from mcap_ros2._vendor.rosidl_adapter.parser import InvalidSpecification
from mcap_ros2.decoder import DecoderFactory

from pg_core.robot import JOINT_NAMES
from pg_pick.tracking import TrackingError, tracking_errors
from pg_pick.ur_interface import JOINT_STATES_TOPIC, OBJECT_POSE_TOPIC, STREAM_TOPIC, TRAJECTORY_TOPIC

PROFILE = "ros2"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
ROS_DISTRO = "jazzy"
BAG_VERSION = 9  # rosbag2 metadata version of jazzy (QoS policies as strings)
DELIMITER = "=" * 80
PART_SUFFIX = ".part"
LIBRARY = "pg_bringup.mcap_io (rosbag2_storage_mcap layout)"
PRIMITIVES = frozenset(
    {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32"}
    | {"int64", "uint64", "string", "wstring"}
)
_ACTION_SECTIONS = {"Goal": 0, "Result": 1, "Feedback": 2}
_SERVICE_SECTIONS = {"Request": 0, "Response": 1}
# The types rosidl generates around an interface's own sections, which no interface file spells out (their
# fields as the type description in ``share/<pkg>/<ns>/<Name>.json`` lists them). ``{base}`` is the action or
# service name; a sibling type is named unqualified, which both mcap_ros2 (same package) and rosbags (same
# namespace as the type that names it) resolve to ``pkg/<ns>/<base>_<Part>``.
_SERVICE_EVENT = "service_msgs/ServiceEventInfo info\n{base}_Request[<=1] request\n{base}_Response[<=1] response\n"
_GENERATED = {
    "srv": {"Event": _SERVICE_EVENT},
    "action": {
        "FeedbackMessage": "unique_identifier_msgs/UUID goal_id\n{base}_Feedback feedback\n",
        "SendGoal_Request": "unique_identifier_msgs/UUID goal_id\n{base}_Goal goal\n",
        "SendGoal_Response": "bool accepted\nbuiltin_interfaces/Time stamp\n",
        "SendGoal_Event": _SERVICE_EVENT.replace("{base}", "{base}_SendGoal"),
        "GetResult_Request": "unique_identifier_msgs/UUID goal_id\n",
        "GetResult_Response": "int8 status\n{base}_Result result\n",
        "GetResult_Event": _SERVICE_EVENT.replace("{base}", "{base}_GetResult"),
    },
}


class DefinitionNotFoundError(LookupError):
    """No interface file for a type in the given share directories."""


# --- message definitions -------------------------------------------------------------------------------------


def default_share_dirs() -> list[Path]:
    """``share`` folders to look for interface files in: each prefix of ``AMENT_PREFIX_PATH``, then the
    running Python's prefix (the venv, where the ROS wheels install ``share/<pkg>``)."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes += [sys.prefix]
    out: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / "share"
        if share.is_dir() and share not in out:
            out.append(share)
    return out


def split_type(type_name: str) -> tuple[str, str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` → (pkg, namespace, Type); the namespace defaults to ``msg``."""
    parts = type_name.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ValueError(f"'{type_name}' is not a ROS type name (pkg/msg/Type)")


def _find(share_dirs: Sequence[Path], pkg: str, namespace: str, filename: str) -> Path:
    for share in share_dirs:
        path = Path(share) / pkg / namespace / filename
        if path.is_file():
            return path
    raise DefinitionNotFoundError(f"{pkg}/{namespace}/{filename} not found under {[str(s) for s in share_dirs]}")


def _sections(text: str) -> list[str]:
    """The parts of a .srv/.action file, split at the ``---`` lines."""
    parts, current = [], []
    for line in text.splitlines(keepends=True):
        if line.strip() == "---":
            parts.append("".join(current))
            current = []
        else:
            current.append(line)
    parts.append("".join(current))
    return parts


_FIELD = re.compile(r"^(\s*)([A-Za-z][A-Za-z0-9_/]*)((?:\[[^\]]*\])?)(?=\s)")


def _field_type(line: str) -> str | None:
    """The type of a field or constant line (without array or bound), or None for blank/comment lines."""
    m = _FIELD.match(line)
    return m.group(2) if m else None


def _qualify(text: str, pkg: str) -> str:
    """Prefix unqualified message types with ``pkg/``: in .srv/.action files they mean ``pkg/msg/Type``,
    which a reader would otherwise look up in the action/srv namespace of the section's header."""
    out = []
    for line in text.splitlines(keepends=True):
        m = _FIELD.match(line)
        if m and "/" not in m.group(2) and m.group(2) not in PRIMITIVES:
            line = f"{m.group(1)}{pkg}/{m.group(2)}{line[m.end(2) :]}"
        out.append(line)
    return "".join(out)


def _normalise(type_token: str, pkg: str, namespace: str) -> str:
    """Full name ``pkg/ns/Type`` of a field type seen in a definition of ``pkg/namespace/...``. An unqualified
    name is a sibling in the same namespace: in a .msg file that is a message of the package; in the text of
    an action or service part, :func:`_qualify` has qualified every name the interface file wrote, so what is
    left unqualified is a generated sibling (``<Name>_Feedback`` in ``<Name>_FeedbackMessage``)."""
    if "/" not in type_token:
        return f"{pkg}/{namespace}/{type_token}"
    p, ns, name = split_type(type_token)
    return f"{p}/{ns}/{name}"


def _split_part(type_name: str, parts: Iterable[str]) -> tuple[str, str]:
    """``Name_Part`` → (Name, Part) for the longest of ``parts`` the name ends with; raises
    :class:`DefinitionNotFoundError` when it ends with none."""
    name = split_type(type_name)[2]
    for part in sorted(parts, key=len, reverse=True):
        base = name[: -len(part) - 1]
        if name.endswith(f"_{part}") and base:
            return base, part
    raise DefinitionNotFoundError(f"{type_name}: not one of the types of an interface ({', '.join(parts)})")


@lru_cache(maxsize=512)
def _spec(type_name: str, share_dirs: tuple[Path, ...]) -> tuple[str, tuple[str, ...]]:
    """(definition text, sorted full names of its non-primitive field types) of one type."""
    pkg, namespace, name = split_type(type_name)
    if namespace == "msg":
        text = _find(share_dirs, pkg, "msg", f"{name}.msg").read_text()
    elif namespace in ("action", "srv"):
        sections = _ACTION_SECTIONS if namespace == "action" else _SERVICE_SECTIONS
        generated = _GENERATED[namespace]
        base, part = _split_part(type_name, [*sections, *generated])
        source = _find(share_dirs, pkg, namespace, f"{base}.{namespace}").read_text()  # fails when it does not exist
        if part in generated:
            text = generated[part].format(base=base)
        else:
            text = _qualify(_sections(source)[sections[part]], pkg)
    else:
        raise DefinitionNotFoundError(f"{type_name}: unknown interface namespace '{namespace}'")
    deps = set()
    for line in text.splitlines():
        token = _field_type(line)
        if token is not None and token not in PRIMITIVES:
            deps.add(_normalise(token, pkg, namespace))
    return text, tuple(sorted(deps))


def message_definition(type_name: str, share_dirs: Iterable[str | Path] | None = None) -> str:
    """The complete ``ros2msg`` definition of ``type_name`` (``pkg/msg/Type``, ``pkg/srv/Name_Request|_Response|
    _Event``, ``pkg/action/Name_Goal|_Result|_Feedback|_FeedbackMessage``, ``pkg/action/Name_SendGoal_Request|
    _Response|_Event``, ``pkg/action/Name_GetResult_Request|_Response|_Event``) from the interface files found
    under ``share_dirs`` (default :func:`default_share_dirs`). Every section is in the .msg grammar, each
    nested type named ``pkg/Type`` or, for a sibling part of the same interface, ``Type``: the forms that
    mcap_ros2 and rosbags both resolve (the module docstring says which names mcap_ros2 still refuses).
    Raises :class:`DefinitionNotFoundError`."""
    dirs = tuple(Path(d) for d in (share_dirs if share_dirs is not None else default_share_dirs()))
    pkg, namespace, name = split_type(type_name)
    root = f"{pkg}/{namespace}/{name}"
    seen: set[str] = set()

    def expand(current: str, depth: int) -> str:
        if depth <= 0:
            raise DefinitionNotFoundError(f"definition of {root} nests deeper than 50 levels")
        text, deps = _spec(current, dirs)
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                text += f"\n{DELIMITER}\nMSG: {dep}\n" + expand(dep, depth - 1)
        return text

    return expand(root, 50)


# --- QoS and rosbag2 metadata -----------------------------------------------------------------------------

INFINITE = {"sec": 9223372036, "nsec": 854775807}  # RMW_DURATION_INFINITE as rosbag2 writes it


@dataclass(frozen=True)
class QosProfile:
    """An offered QoS profile (rmw names: history keep_last/keep_all, reliability reliable/best_effort,
    durability volatile/transient_local, liveliness automatic/manual_by_topic). Durations (sec, nsec);
    None = infinite."""

    history: str = "keep_last"
    depth: int = 10
    reliability: str = "reliable"
    durability: str = "volatile"
    deadline: tuple[int, int] | None = None
    lifespan: tuple[int, int] | None = None
    liveliness: str = "automatic"
    liveliness_lease_duration: tuple[int, int] | None = None
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict[str, Any]:
        """The mapping rosbag2 (metadata v9) writes for one profile."""

        def dur(d: tuple[int, int] | None) -> dict[str, int]:
            return dict(INFINITE) if d is None else {"sec": int(d[0]), "nsec": int(d[1])}

        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dur(self.deadline),
            "lifespan": dur(self.lifespan),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": dur(self.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


def qos_yaml(profiles: Sequence[QosProfile | Mapping[str, Any]]) -> str:
    """``offered_qos_profiles`` channel metadata: the YAML sequence of the profiles."""
    items = [p.to_dict() if isinstance(p, QosProfile) else dict(p) for p in profiles]
    return yaml.safe_dump(items, sort_keys=False, default_flow_style=False) if items else ""


def bag_metadata(
    file_name: str,
    topics: Sequence[tuple[str, str, str, str, int]],
    start_ns: int,
    end_ns: int,
    custom_data: Mapping[str, str] | None = None,
) -> str:
    """The ``serialized_metadata`` YAML. ``topics``: (name, type, offered_qos_profiles YAML, type hash,
    message count) per topic; times are log times in ns."""
    count = sum(t[4] for t in topics)
    duration = max(0, end_ns - start_ns) if count else 0
    start = start_ns if count else 0
    doc = {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": name,
                    "type": type_name,
                    "serialization_format": MESSAGE_ENCODING,
                    "offered_qos_profiles": (yaml.safe_load(qos) or []) if qos else [],
                    "type_description_hash": type_hash,
                },
                "message_count": n,
            }
            for name, type_name, qos, type_hash, n in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": dict(custom_data or {}),
        "ros_distro": ROS_DISTRO,
    }
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=False)


# --- writing -------------------------------------------------------------------------------------------------


class _WriteThrough:
    """A file whose every write goes straight to the operating system (no user-space buffer), so a killed
    process loses only what the MCAP writer still holds in memory (the chunk in progress)."""

    def __init__(self, path: Path) -> None:
        self._f = open(path, "xb", buffering=0)  # noqa: SIM115 (closed by close())

    def write(self, data: bytes) -> int:
        view = memoryview(data)
        while view:
            view = view[self._f.write(view) :]
        return len(data)

    def tell(self) -> int:
        return self._f.tell()

    def flush(self) -> None:
        """Nothing is buffered here."""

    def sync(self) -> None:
        os.fsync(self._f.fileno())

    def close(self) -> None:
        self._f.close()


@dataclass
class _Topic:
    name: str
    type: str
    channel_id: int
    qos: str
    type_hash: str
    count: int = 0
    sequence: int = 0


_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}


class BagWriter:
    """Writes one ROS 2 MCAP file (see the module docstring). Thread-safe; use as a context manager or call
    :meth:`close`. ``flush_interval``: seconds (wall clock) after which the chunk in progress is finished
    and written, bounding what a killed run loses; 0 = only when ``chunk_size`` bytes are reached."""

    def __init__(
        self,
        path: str | Path,
        *,
        compression: str = "zstd",
        chunk_size: int = 1 << 20,
        flush_interval: float = 1.0,
        share_dirs: Iterable[str | Path] | None = None,
        custom_data: Mapping[str, str] | None = None,
        part_suffix: str = PART_SUFFIX,
    ) -> None:
        if compression not in _COMPRESSION:
            raise ValueError(f"compression must be one of {sorted(_COMPRESSION)}, got '{compression}'")
        self.path = Path(path)
        self.part_path = self.path.with_name(self.path.name + part_suffix)
        if self.path.exists():
            raise FileExistsError(f"{self.path} exists: choose a new name for the recording")
        self.share_dirs = tuple(Path(d) for d in (share_dirs if share_dirs is not None else default_share_dirs()))
        self.custom_data = dict(custom_data or {})
        self.flush_interval = float(flush_interval)
        try:
            self._file = _WriteThrough(self.part_path)
        except FileExistsError:
            raise FileExistsError(
                f"{self.part_path} exists (an unfinished recording?): recover() it or remove it first"
            ) from None
        self._writer = _McapWriter(self._file, chunk_size=chunk_size, compression=_COMPRESSION[compression])
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._topics: dict[str, _Topic] = {}
        self._metadata: list[tuple[str, dict[str, str]]] = []
        self._start_ns: int | None = None
        self._end_ns = 0
        self._last_flush = time.monotonic()
        self.closed = False

    # The interface used by recorders ----------------------------------------------------------------------

    def add_topic(
        self,
        topic: str,
        type_name: str,
        *,
        qos: Sequence[QosProfile | Mapping[str, Any]] | str = (QosProfile(),),
        type_hash: str = "",
        definition: str | None = None,
    ) -> int:
        """Register a topic (once) and, for a new type, its schema. ``qos``: the publishers' offered
        profiles or their YAML; ``type_hash``: ``RIHS01_…``; ``definition``: the full ros2msg text (built
        from the share directories when None). Returns the channel id."""
        with self._lock:
            if topic in self._topics:
                known = self._topics[topic]
                if known.type != type_name:
                    raise ValueError(f"topic {topic} is already recorded as {known.type}, not {type_name}")
                return known.channel_id
            if type_name not in self._schemas:
                text = definition if definition is not None else message_definition(type_name, self.share_dirs)
                self._schemas[type_name] = self._writer.register_schema(type_name, SCHEMA_ENCODING, text.encode())
            qos_text = qos if isinstance(qos, str) else qos_yaml(qos)
            channel_id = self._writer.register_channel(
                topic,
                MESSAGE_ENCODING,
                self._schemas[type_name],
                {"offered_qos_profiles": qos_text, "topic_type_hash": type_hash},
            )
            self._topics[topic] = _Topic(topic, type_name, channel_id, qos_text, type_hash)
            return channel_id

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None, sequence: int | None = None
    ) -> None:
        """One message: its raw CDR bytes, reception time (ns) and publication time (ns, default = log time)."""
        with self._lock:
            if self.closed:
                raise ValueError(f"{self.path} is closed")
            t = self._topics.get(topic)
            if t is None:
                raise KeyError(f"topic {topic} was not added")
            t.sequence = t.sequence + 1 if sequence is None else int(sequence)
            self._writer.add_message(
                channel_id=t.channel_id,
                log_time=int(log_time_ns),
                data=bytes(data),
                publish_time=int(log_time_ns if publish_time_ns is None else publish_time_ns),
                sequence=t.sequence,
            )
            t.count += 1
            self._start_ns = int(log_time_ns) if self._start_ns is None else min(self._start_ns, int(log_time_ns))
            self._end_ns = max(self._end_ns, int(log_time_ns))
            if self.flush_interval > 0 and time.monotonic() - self._last_flush >= self.flush_interval:
                self._flush_locked()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """A Metadata record (written at close, beside ``rosbag2``)."""
        with self._lock:
            self._metadata.append((name, {str(k): str(v) for k, v in data.items()}))

    def flush(self) -> None:
        """Finish the chunk in progress and hand it to the operating system."""
        with self._lock:
            self._flush_locked()

    def _flush_locked(self) -> None:
        self._writer.flush()
        self._last_flush = time.monotonic()

    def close(self) -> Path:
        """Write the ``rosbag2`` metadata and the summary, sync, and rename ``.part`` to the final name."""
        with self._lock:
            if self.closed:
                return self.path
            for name, data in self._metadata:
                self._writer.add_metadata(name, data)
            self._writer.add_metadata("rosbag2", {"serialized_metadata": self._bag_metadata()})
            self._writer.finish()
            self._file.sync()
            self._file.close()
            os.replace(self.part_path, self.path)
            _sync_dir(self.path.parent)
            self.closed = True
            return self.path

    def _bag_metadata(self) -> str:
        topics = [(t.name, t.type, t.qos, t.type_hash, t.count) for t in self._topics.values()]
        start = self._start_ns or 0
        return bag_metadata(self.path.name, topics, start, self._end_ns, self.custom_data)

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _sync_dir(folder: Path) -> None:
    """Make a rename in ``folder`` durable (POSIX); a no-op where directories cannot be opened."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


# --- recovery ------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RecoverReport:
    """What :func:`recover` salvaged: ``messages`` per topic, ``total``, and whether the input ended in the
    middle of a record (``truncated``) with the reason."""

    path: Path
    messages: dict[str, int]
    truncated: bool
    reason: str

    @property
    def total(self) -> int:
        return sum(self.messages.values())


def recover(part_path: str | Path, out_path: str | Path | None = None) -> RecoverReport:
    """Rewrite the readable part of an unfinished recording (a ``.part`` file of a killed run) as a
    complete MCAP: every schema, channel and message of its finished chunks, the summary and the
    ``rosbag2`` metadata. ``out_path`` defaults to the name without ``.part``."""
    part_path = Path(part_path)
    if out_path is None:
        if not part_path.name.endswith(PART_SUFFIX):
            raise ValueError(f"{part_path} does not end in {PART_SUFFIX}: give out_path")
        out_path = part_path.with_name(part_path.name[: -len(PART_SUFFIX)])
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: list[Metadata] = []
    truncated, reason = False, "the file is complete"
    with part_path.open("rb") as f:
        try:
            for record in StreamReader(f, validate_crcs=True).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                elif isinstance(record, Message):
                    messages.append(record)
                elif isinstance(record, Metadata) and record.name != "rosbag2":
                    metadata.append(record)
        except (McapError, CRCValidationError, EOFError, struct.error, zlib.error, ValueError, RuntimeError) as exc:
            # zstd/lz4 raise their own errors on a cut chunk; all mean "the rest is unreadable".
            truncated, reason = True, f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    counts: dict[str, int] = {}
    # Not <out>.part: that is usually the file being read.
    with BagWriter(out_path, flush_interval=0.0, part_suffix=".recovering" + PART_SUFFIX) as out:
        for record in metadata:
            out.add_metadata(record.name, record.metadata)
        topics: dict[int, str] = {}  # channel id → topic, for the channels whose schema survived
        for cid, channel in channels.items():
            schema = schemas.get(channel.schema_id)
            if schema is None:
                continue
            out.add_topic(
                channel.topic,
                schema.name,
                qos=channel.metadata.get("offered_qos_profiles", ""),
                type_hash=channel.metadata.get("topic_type_hash", ""),
                definition=schema.data.decode(),
            )
            topics[cid] = channel.topic
        for m in messages:
            topic = topics.get(m.channel_id)
            if topic is None:
                continue
            out.write(topic, m.data, m.log_time, m.publish_time, m.sequence)
            counts[topic] = counts.get(topic, 0) + 1
    return RecoverReport(Path(out_path), counts, truncated, reason)


# --- reading -------------------------------------------------------------------------------------------------


class GeneratedTypesDecoderFactory(DecoderFactory):
    """mcap_ros2's CDR decoder, also for the channels of types that rosidl generates with a name its ``.msg``
    parser refuses as a message name: ``pkg/action/Name_FeedbackMessage`` (the ``_action/feedback`` topics)
    and ``pkg/srv/Name_Event`` (service introspection). mcap_ros2 0.6 validates the schema name itself, so no
    schema text can make ``read_ros2_messages(path)`` decode those channels while the schema keeps the type's
    name (which ``ros2 bag`` takes as the topic type). This factory parses the same schema text under the name
    without its underscores and decodes with it; every other schema goes to mcap_ros2 unchanged. Use it as
    ``read_ros2_messages(make_reader(f, decoder_factories=[GeneratedTypesDecoderFactory()]))``."""

    def __init__(self) -> None:
        super().__init__()
        self._generated: dict[int, Any] = {}

    def decoder_for(self, message_encoding: str, schema: Schema | None):
        try:
            return super().decoder_for(message_encoding, schema)
        except InvalidSpecification:
            if schema is None or "_" not in schema.name.rpartition("/")[2]:
                raise
            if schema.id not in self._generated:
                package, _, name = schema.name.rpartition("/")
                alias = f"{package}/{name.replace('_', '')}"
                self._generated[schema.id] = generate_dynamic(alias, schema.data.decode())[alias]
            return self._generated[schema.id]


def iter_messages(path: str | Path, topics: Iterable[str] | None = None) -> Iterator[tuple[str, str, int, bytes]]:
    """(topic, type, log time ns, raw CDR bytes) of every message in log-time order, for replay."""
    with Path(path).open("rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(topics=topics, log_time_order=True):
            yield channel.topic, (schema.name if schema else ""), message.log_time, message.data


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a recording: type, message count, first/last log time (ns), recorded QoS and hash."""

    topic: str
    type: str
    count: int
    first_ns: int
    last_ns: int
    qos: str = ""
    type_hash: str = ""

    @property
    def rate_hz(self) -> float:
        """Mean message rate, Hz (0 for fewer than two messages)."""
        span = (self.last_ns - self.first_ns) * 1e-9
        return (self.count - 1) / span if self.count > 1 and span > 0 else 0.0


@dataclass(frozen=True)
class ObjectTrack:
    """The heights (m, z in the pose's frame) of the object a simulated arm carried (``/pg/object_pose``):
    the first and last of the recording and the highest."""

    topic: str
    samples: int
    first_z: float
    last_z: float
    highest_z: float

    @property
    def rise(self) -> float:
        """How far (m) the object ended above where it started."""
        return self.last_z - self.first_z

    def format(self) -> str:
        return (
            f"object ({self.topic}): {self.samples} poses, z {self.first_z:.4f} m → {self.last_z:.4f} m "
            f"(rose {1000 * self.rise:.1f} mm, highest {self.highest_z:.4f} m)"
        )


def object_track(poses: list[tuple[int, Any]], topic: str = OBJECT_POSE_TOPIC) -> ObjectTrack | None:
    """The track of (log time, PoseStamped) pairs in log-time order; None without any."""
    if not poses:
        return None
    heights = [float(message.pose.position.z) for _, message in poses]
    return ObjectTrack(topic, len(heights), heights[0], heights[-1], max(heights))


@dataclass(frozen=True)
class BagSummary:
    """What ``pg replay`` prints: topics, total count, duration (s), tracking error (None without both a
    command topic and ``/joint_states``)."""

    path: Path
    topics: dict[str, TopicSummary]
    start_ns: int
    end_ns: int
    tracking: list[TrackingError] = field(default_factory=list)
    carried_object: ObjectTrack | None = None

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    @property
    def duration(self) -> float:
        return max(0, self.end_ns - self.start_ns) * 1e-9

    @property
    def max_tracking_error(self) -> float | None:
        return max((t.max_error for t in self.tracking), default=None)

    def format(self) -> str:
        """A plain-text table."""
        lines = [
            f"{self.path}: {self.message_count} messages, {self.duration:.3f} s",
            f"{'topic':<58} {'type':<48} {'count':>7} {'rate/Hz':>9}",
        ]
        for t in sorted(self.topics.values(), key=lambda t: t.topic):
            lines.append(f"{t.topic:<58} {t.type:<48} {t.count:>7} {t.rate_hz:>9.2f}")
        for tr in self.tracking:
            joints = ", ".join(f"{k} {v:.4g}" for k, v in tr.per_joint.items())
            lines.append(
                f"max tracking error ({tr.command_topic}): {tr.max_error:.4g} rad over {tr.samples} states [{joints}]"
            )
        if not self.tracking:
            lines.append("max tracking error: n/a (needs a command topic and /joint_states)")
        if self.carried_object is not None:
            lines.append(self.carried_object.format())
        return "\n".join(lines)


def summarize(
    path: str | Path,
    *,
    joint_names: Sequence[str] = JOINT_NAMES,
    state_topic: str = JOINT_STATES_TOPIC,
    stream_topic: str = STREAM_TOPIC,
    trajectory_topic: str = TRAJECTORY_TOPIC,
) -> BagSummary:
    """Topics, counts, duration and rates of a finished recording, the tracking error of each command
    topic against ``state_topic`` (joints matched by name, commands and states matched by log time) and the
    heights of the object a simulated arm carried, when it was recorded."""
    decoders = DecoderFactory()
    topics: dict[str, dict[str, Any]] = {}
    states: list[tuple[int, Any]] = []
    stream: list[tuple[int, Any]] = []
    trajectories: list[tuple[int, Any]] = []
    object_poses: list[tuple[int, Any]] = []
    wanted = {
        state_topic: states,
        stream_topic: stream,
        trajectory_topic: trajectories,
        OBJECT_POSE_TOPIC: object_poses,
    }
    decode_cache: dict[int, Any] = {}
    with Path(path).open("rb") as f:
        reader = make_reader(f)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            info = topics.setdefault(
                channel.topic,
                {
                    "type": schema.name if schema else "",
                    "count": 0,
                    "first": message.log_time,
                    "last": message.log_time,
                    "qos": channel.metadata.get("offered_qos_profiles", ""),
                    "hash": channel.metadata.get("topic_type_hash", ""),
                },
            )
            info["count"] += 1
            info["first"] = min(info["first"], message.log_time)
            info["last"] = max(info["last"], message.log_time)
            if channel.topic in wanted and schema is not None:
                if schema.id not in decode_cache:
                    decode_cache[schema.id] = decoders.decoder_for(channel.message_encoding, schema)
                wanted[channel.topic].append((message.log_time, decode_cache[schema.id](message.data)))
    summaries = {
        name: TopicSummary(name, i["type"], i["count"], i["first"], i["last"], i["qos"], i["hash"])
        for name, i in topics.items()
    }
    start = min((t.first_ns for t in summaries.values()), default=0)
    end = max((t.last_ns for t in summaries.values()), default=0)
    tracking = tracking_errors(states, stream, trajectories, joint_names, stream_topic, trajectory_topic)
    return BagSummary(Path(path), summaries, start, end, tracking, object_track(object_poses))
