"""The ``recorder`` node: writes the topics of a run into one MCAP file as rosbag2 writes it.

What it records: the topics of the ``topics`` parameter (``name`` or ``name:pkg/msg/Type``; by default the
two UR command topics, ``/joint_states``, ``/pg/markers``, ``/pg/design_record`` and ``/pg/object_pose``) and
the feedback and status topics (``<action>/_action/feedback``, ``<action>/_action/status``) of every action
whose name matches one of the ``actions`` patterns (fnmatch; default ``*``: every action in the graph). A topic is
subscribed as soon as a publisher of it is discovered (the graph is scanned every ``scan_period`` s); its
type comes from the parameter or else from the graph (``get_topic_names_and_types``).

How (see :mod:`pg_bringup.mcap_io` for the file layout):

- messages are taken as the raw CDR bytes of the subscription (``raw=True``), log time = reception time and
  publish time = source time from the message info (ns, system clock); the subscriptions live on a helper
  node ``<name>_tap`` that no executor spins, and a timer takes everything they have queued every
  ``drain_period`` s, so the recorder costs one executor cycle per period, not one per message (see
  :meth:`RecorderNode.drain`);
- the subscription's QoS is adapted to the publishers as rosbag2 does (reliable only when every publisher
  is, transient-local only when every publisher is, keep-last ``depth``), and the publishers' offered QoS
  profiles (``get_publishers_info_by_topic``) go into the channel metadata;
- the type hash (``RIHS01_…``) is the one the publishers announce in the graph (``TopicEndpointInfo.
  topic_type_hash``, rclpy 7.1); when the graph has none (``INVALID``), the hash rosidl generated into
  ``share/<pkg>/<ns>/<Type>.json`` (``type_hashes``);
- the file is ``output`` + ``.part`` while recording; finished chunks reach the disk at least every
  ``flush_interval`` s; SIGINT or SIGTERM closes it (``rosbag2`` metadata, summary) and renames it to
  ``output``. A killed recorder leaves the ``.part``, which ``./pg replay --recover`` turns into a file.

Parameters (node-local, not in the shared params file since they name files of one run): ``output``
(default ``pg_run_<UTC time>.mcap`` in the working directory), ``topics``, ``actions``, ``compression``
(zstd, lz4, none), ``depth`` (messages each subscription keeps between two drains), ``drain_period`` (s),
``scan_period`` (s), ``flush_interval`` (s).
"""

from __future__ import annotations

import contextlib
import fnmatch
import importlib
import json
import sys
import threading
import time
from pathlib import Path

import rclpy
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, LivelinessPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

from pg_bringup.mcap_io import PART_SUFFIX, BagWriter, QosProfile, default_share_dirs, split_type
from pg_bringup.signals import ignored_signals
from pg_ros.helper_node import helper_node, take_queued

DEFAULT_TOPICS = (
    "/forward_position_controller/commands:std_msgs/msg/Float64MultiArray",
    "/scaled_joint_trajectory_controller/joint_trajectory:trajectory_msgs/msg/JointTrajectory",
    "/joint_states:sensor_msgs/msg/JointState",
    "/pg/markers:visualization_msgs/msg/MarkerArray",
    "/pg/design_record:std_msgs/msg/String",
    "/pg/object_pose:geometry_msgs/msg/PoseStamped",
)
ACTION_SUFFIXES = ("/_action/feedback", "/_action/status")
_HISTORY = {HistoryPolicy.KEEP_LAST: "keep_last", HistoryPolicy.KEEP_ALL: "keep_all"}
_RELIABILITY = {ReliabilityPolicy.RELIABLE: "reliable", ReliabilityPolicy.BEST_EFFORT: "best_effort"}
_DURABILITY = {DurabilityPolicy.TRANSIENT_LOCAL: "transient_local", DurabilityPolicy.VOLATILE: "volatile"}
_LIVELINESS = {LivelinessPolicy.AUTOMATIC: "automatic", LivelinessPolicy.MANUAL_BY_TOPIC: "manual_by_topic"}
INFINITE_NS = 9223372036854775807  # RMW_DURATION_INFINITE


def message_class(type_name: str):
    """The Python class of ``pkg/msg/Type``, ``pkg/srv/Name_Request`` or ``pkg/action/Name_FeedbackMessage``
    (the parts of an action or service live under the interface's ``Impl``)."""
    pkg, namespace, name = split_type(type_name)
    try:
        module = importlib.import_module(f"{pkg}.{namespace}")
    except ImportError as exc:
        raise LookupError(f"no Python module for {type_name}: is {pkg} installed and sourced?") from exc
    if hasattr(module, name):
        return getattr(module, name)
    base, _, part = name.partition("_")
    impl = getattr(getattr(module, base, None), "Impl", None)
    if impl is not None and hasattr(impl, part):
        return getattr(impl, part)
    if impl is None and hasattr(module, base) and hasattr(getattr(module, base), part):
        return getattr(getattr(module, base), part)  # a service's Request / Response
    raise LookupError(f"{type_name} is not a type of {pkg}.{namespace}")


def type_hash_from_share(type_name: str) -> str:
    """``RIHS01_…`` of a type from the ``<Type>.json`` rosidl installs beside the interface file, or ""."""
    pkg, namespace, name = split_type(type_name)
    base = name if namespace == "msg" else name.partition("_")[0]
    full = f"{pkg}/{namespace}/{name}"
    for share in default_share_dirs():
        path = Path(share) / pkg / namespace / f"{base}.json"
        if not path.is_file():
            continue
        try:
            hashes = json.loads(path.read_text()).get("type_hashes", [])
        except (OSError, ValueError):
            continue
        for entry in hashes:
            if entry.get("type_name") == full:
                return str(entry.get("hash_string", ""))
    return ""


def offered_qos(profile) -> QosProfile:
    """An ``rclpy.qos.QoSProfile`` of a publisher (from the graph) as mcap_io's record of it; policies the
    graph reports as unknown are written as rosbag2 writes them (``unknown``; depth 0)."""

    def dur(d) -> tuple[int, int] | None:
        ns = int(d.nanoseconds)
        return None if ns >= INFINITE_NS else divmod(ns, 1_000_000_000)

    return QosProfile(
        history=_HISTORY.get(profile.history, "unknown"),
        depth=int(profile.depth),
        reliability=_RELIABILITY.get(profile.reliability, "unknown"),
        durability=_DURABILITY.get(profile.durability, "unknown"),
        deadline=dur(profile.deadline),
        lifespan=dur(profile.lifespan),
        liveliness=_LIVELINESS.get(profile.liveliness, "unknown"),
        liveliness_lease_duration=dur(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def subscription_qos(publisher_profiles: list, depth: int) -> QoSProfile:
    """rosbag2's adaptation: reliable when every publisher offers reliable, transient-local when every one
    offers transient-local (so latched messages such as action status arrive), else the weaker policy."""
    reliable = bool(publisher_profiles) and all(p.reliability == ReliabilityPolicy.RELIABLE for p in publisher_profiles)
    latched = bool(publisher_profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publisher_profiles
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def parse_topics(entries: list[str]) -> dict[str, str]:
    """``["/a:pkg/msg/T", "/b"]`` → ``{"/a": "pkg/msg/T", "/b": ""}`` (empty: type from the graph)."""
    out: dict[str, str] = {}
    for entry in entries:
        entry = entry.strip()
        if not entry:
            continue
        name, _, type_name = entry.partition(":")
        if not name.startswith("/"):
            raise ValueError(f"recorder: topic '{name}' must be an absolute name (start with '/')")
        if type_name:
            split_type(type_name)  # raises ValueError for a malformed type
        out[name] = type_name
    return out


def free_output(path: Path) -> Path:
    """``path``, or ``<stem>_restart<n><suffix>`` with the smallest free n when a recording of that name (or
    its unfinished ``.part``) exists: a recorder restarted after a crash starts cleanly beside the file of
    the one before, which stays for ``./pg replay`` to read."""
    candidate, n = path, 0
    while candidate.exists() or candidate.with_name(candidate.name + PART_SUFFIX).exists():
        n += 1
        candidate = path.with_name(f"{path.stem}_restart{n}{path.suffix}")
    return candidate


class RecorderNode(Node):
    """Subscribes and writes; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__("recorder", **kwargs)
        stamp = time.strftime("%Y%m%d_%H%M%S", time.gmtime())
        output = self.declare_parameter("output", "").value or f"pg_run_{stamp}.mcap"
        self.wanted = parse_topics(list(self.declare_parameter("topics", list(DEFAULT_TOPICS)).value))
        self.action_patterns = [p for p in self.declare_parameter("actions", ["*"]).value if p]
        compression = self.declare_parameter("compression", "zstd").value
        self.depth = int(self.declare_parameter("depth", 1000).value)
        drain_period = float(self.declare_parameter("drain_period", 0.05).value)
        scan_period = float(self.declare_parameter("scan_period", 0.1).value)
        flush_interval = float(self.declare_parameter("flush_interval", 1.0).value)
        self._lock = threading.Lock()
        self._output = free_output(Path(output).expanduser().resolve())
        self._writer_args = dict(
            compression=compression,
            flush_interval=flush_interval,
            custom_data={"recorder": self.get_fully_qualified_name()},
        )
        self.bag = BagWriter(self._output, **self._writer_args)
        self._splits = 0
        self._channels: dict[str, tuple] = {}  # topic → (type, qos, type hash), to re-add after a split
        self._recorded: dict[str, object] = {}
        self._unwritten = 0
        self.largest_batch = 0  # most messages one drain took from one subscription
        self.tap = helper_node(self, "tap")
        self.create_service(Trigger, "~/split", self.on_split)
        self.create_timer(drain_period, self.drain)
        self.create_timer(scan_period, self.scan)
        if flush_interval > 0:
            self.create_timer(flush_interval, self.flush)
        self.get_logger().info(f"recording to {self.bag.part_path} (renamed to {self.bag.path.name} when closed)")
        self.scan()

    def wants(self, topic: str) -> bool:
        if topic in self.wanted:
            return True
        for suffix in ACTION_SUFFIXES:
            if topic.endswith(suffix):
                action = topic[: -len(suffix)]
                return any(fnmatch.fnmatchcase(action, p) for p in self.action_patterns)
        return False

    def scan(self) -> None:
        """Subscribe to every wanted topic that has a publisher now."""
        if not self.context.ok():  # shutting down: the graph can no longer be asked
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or not self.wants(topic):
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers:
                continue
            type_name = self.wanted.get(topic) or types[0]
            try:
                self.subscribe(topic, type_name, publishers)
            except (LookupError, ValueError) as exc:
                self.get_logger().error(f"cannot record {topic} ({type_name}): {exc}")
                self._recorded[topic] = None  # do not retry every scan

    def subscribe(self, topic: str, type_name: str, publishers: list) -> None:
        cls = message_class(type_name)
        type_hash = next((str(p.topic_type_hash) for p in publishers if p.topic_type == type_name), "INVALID")
        if type_hash == "INVALID":
            type_hash = type_hash_from_share(type_name)
        profiles = [p.qos_profile for p in publishers if p.topic_type == type_name]
        self._channels[topic] = (type_name, [offered_qos(p) for p in profiles], type_hash)
        self.bag.add_topic(topic, type_name, qos=self._channels[topic][1], type_hash=type_hash)
        self._recorded[topic] = self.tap.create_subscription(
            cls, topic, lambda _data: None, subscription_qos(profiles, self.depth), raw=True
        )
        self.get_logger().info(f"recording {topic} ({type_name}, {len(profiles)} publisher(s))")

    def drain(self) -> None:
        """Write what every subscription has queued, oldest first. Why not one executor callback per message:
        rclpy's executor rebuilds and waits on the node's whole wait set and wraps each callback in a task,
        for every single message: 120–150 µs of CPU each on a quiet machine (``bench/bench_recorder.py``) and
        ~1 ms on a loaded one, so 125 Hz joint states alone kept a fifth of a core busy while nothing moved.
        Taken here a message costs its take and write; the queue (``depth``) holds what arrives between two
        drains. A subscription is taken at most ``depth`` messages a drain, so one that is fed faster than
        it is written cannot hold the executor."""
        for topic, sub in list(self._recorded.items()):
            if sub is None:
                continue
            batch = 0
            try:
                for data, info in take_queued(sub, self.depth):
                    self.write(topic, data, info)
                    batch += 1
            except InvalidHandle:
                return  # destroyed while shutting down
            self.largest_batch = max(self.largest_batch, batch)

    def write(self, topic: str, data: bytes, info: dict) -> None:
        received = info.get("received_timestamp") or time.time_ns()
        try:
            self.bag.write(topic, data, received, info.get("source_timestamp") or received)
        except ValueError:
            return  # closed while shutting down
        with self._lock:
            self._unwritten += 1

    def flush(self) -> None:
        """Hand the chunk in progress to the disk when messages came since the last flush (a quiet topic
        would otherwise keep its last messages in memory, lost if the recorder is killed)."""
        with self._lock:
            pending, self._unwritten = self._unwritten, 0
        if pending and not self.bag.closed:
            self.bag.flush()

    def on_split(self, _request, response):
        """Close the current file (renamed to its final name) and go on in a new one: one file per design
        run while the recorder keeps running. Answers the closed file's path."""
        self._splits += 1
        old = self.bag
        self.bag = BagWriter(
            self._output.with_name(f"{self._output.stem}_{self._splits}{self._output.suffix}"), **self._writer_args
        )
        for topic, (type_name, qos, type_hash) in self._channels.items():
            self.bag.add_topic(topic, type_name, qos=qos, type_hash=type_hash)
        path = old.close()
        self.get_logger().info(f"split: wrote {old.message_count} messages to {path}, going on in {self.bag.part_path}")
        response.success, response.message = True, str(path)
        return response

    def close(self) -> Path:
        with contextlib.suppress(_rclpy.RCLError):  # what came since the last drain, while the context allows a take
            self.drain()
        path = self.bag.close()
        # Not a ROS logger: at shutdown the /rosout publisher is gone already.
        print(
            f"[recorder] wrote {self.bag.message_count} messages to {path} (largest batch {self.largest_batch})",
            file=sys.stderr,
            flush=True,
        )
        return path

    def destroy_node(self) -> None:
        self.close()
        self.tap.destroy_node()
        super().destroy_node()


def main(argv: list[str] | None = None) -> int:
    """Like :func:`pg_ros.stage_server.run_node`, on a single-threaded executor: rclpy's multi-threaded one
    costs several times more CPU per message, enough to fall behind a 125–500 Hz run on a busy machine."""
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    try:
        node = RecorderNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        with ignored_signals():  # the supervisor's SIGTERM after its SIGINT must not leave the file unfinished
            if node is not None:
                node.destroy_node()
            rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
