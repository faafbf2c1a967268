"""MCAP as rosbag2 writes it: read back identically by mcap_ros2 and rosbags, recoverable after SIGKILL,
summarized with the tracking error between commands and joint states."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Chunk, Schema
from mcap.stream_reader import StreamReader
from mcap_ros2._dynamic import generate_dynamic, serialize_dynamic
from mcap_ros2.reader import read_ros2_messages
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from pg_bringup.mcap_io import (
    DELIMITER,
    BagWriter,
    GeneratedTypesDecoderFactory,
    QosProfile,
    default_share_dirs,
    iter_messages,
    message_definition,
    qos_yaml,
    recover,
    summarize,
)
from pg_bringup.recorder_node import DEFAULT_TOPICS, parse_topics, type_hash_from_share
from pg_core.robot import JOINT_NAMES

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "tests"))
from decoded import plain, sample

SRC = Path(__file__).resolve().parents[2]  # src/: holds pg_msgs/action/*.action like a share folder
SHARE = [SRC, *default_share_dirs()]
T0 = 1_700_000_000_000_000_000  # ns
HASH = "RIHS01_" + "ab" * 32


def encoder(type_name: str):
    return serialize_dynamic(type_name, message_definition(type_name))[type_name]


def joint_state(k: int) -> dict:
    t = T0 + k * 8_000_000
    return {
        "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": ""},
        "name": list(JOINT_NAMES),
        "position": [0.1 * k + j for j in range(6)],
        "velocity": [0.01 * k] * 6,
        "effort": [],
    }


def multi_array(k: int) -> dict:
    return {"layout": {"dim": [], "data_offset": 0}, "data": [0.1 * k + j + 0.5 for j in range(6)]}


def write_sample(path: Path, compression: str = "zstd", n: int = 50) -> dict[str, list]:
    """JointState, Float64MultiArray and String messages (CDR by mcap_ros2's encoder), plus action feedback
    and status (CDR by rosbags' serializer); returns what was written per topic."""
    enc_js, enc_cmd = encoder("sensor_msgs/msg/JointState"), encoder("std_msgs/msg/Float64MultiArray")
    enc_str = encoder("std_msgs/msg/String")
    fb_type = "pg_msgs/action/ExecutePick_FeedbackMessage"
    store = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg(message_definition(fb_type, SHARE), fb_type))
    Fb, Inner, Uuid = (
        store.types[t] for t in (fb_type, "pg_msgs/action/ExecutePick_Feedback", "unique_identifier_msgs/msg/UUID")
    )
    written: dict[str, list] = {"/joint_states": [], "/forward_position_controller/commands": [], "/log": [], "/fb": []}
    with BagWriter(path, compression=compression, share_dirs=SHARE, chunk_size=2048) as bag:
        bag.add_topic(
            "/joint_states", "sensor_msgs/msg/JointState", qos=[QosProfile(reliability="best_effort")], type_hash=HASH
        )
        bag.add_topic("/forward_position_controller/commands", "std_msgs/msg/Float64MultiArray")
        bag.add_topic("/log", "std_msgs/msg/String", qos=[QosProfile(durability="transient_local", depth=1)])
        bag.add_topic("/execute_pick/_action/feedback", fb_type)
        for k in range(n):
            t = T0 + k * 8_000_000
            bag.write("/joint_states", enc_js(joint_state(k)), t)
            bag.write("/forward_position_controller/commands", enc_cmd(multi_array(k)), t + 1000)
            written["/joint_states"].append(joint_state(k))
            written["/forward_position_controller/commands"].append(multi_array(k))
            if k % 10 == 0:
                bag.write("/log", enc_str({"data": f"step {k} ✓"}), t + 2000)
                written["/log"].append(f"step {k} ✓")
                msg = Fb(
                    goal_id=Uuid(uuid=np.arange(16, dtype=np.uint8)),
                    feedback=Inner(phase="insert", progress=k / n, elapsed=k * 0.008),
                )
                bag.write("/execute_pick/_action/feedback", bytes(store.serialize_cdr(msg, fb_type)), t + 3000)
                written["/fb"].append(k / n)
    return written


def test_definitions_carry_every_dependency_once():
    text = message_definition("sensor_msgs/msg/JointState")
    head = (Path(default_share_dirs()[-1]) / "sensor_msgs/msg/JointState.msg").read_text()
    assert text.startswith(head)
    assert text.count(f"{DELIMITER}\nMSG: std_msgs/msg/Header\n") == 1
    assert text.count(f"{DELIMITER}\nMSG: builtin_interfaces/msg/Time\n") == 1
    assert len(DELIMITER) == 80
    # Deep and shared dependencies: MarkerArray → Marker → Header, Pose, Point, ... each once.
    markers = message_definition("visualization_msgs/msg/MarkerArray")
    for dep in ("visualization_msgs/msg/Marker", "geometry_msgs/msg/Point", "std_msgs/msg/ColorRGBA"):
        assert markers.count(f"MSG: {dep}\n") == 1
    get_types_from_msg(markers, "visualization_msgs/msg/MarkerArray")  # a strict parser accepts it


def test_action_feedback_and_status_definitions():
    fb = message_definition("pg_msgs/action/OptimizeTrajectory_FeedbackMessage", SHARE)
    assert fb.startswith("unique_identifier_msgs/UUID goal_id\nOptimizeTrajectory_Feedback feedback\n")
    assert "MSG: pg_msgs/msg/CostTerms\n" in fb  # an unqualified type of the .action, resolved to the package
    types = get_types_from_msg(fb, "pg_msgs/action/OptimizeTrajectory_FeedbackMessage")
    assert set(types) >= {
        "pg_msgs/action/OptimizeTrajectory_Feedback",
        "pg_msgs/msg/CostTerms",
        "unique_identifier_msgs/msg/UUID",
    }
    status = message_definition("action_msgs/msg/GoalStatusArray")
    assert "MSG: action_msgs/msg/GoalInfo\n" in status and "MSG: unique_identifier_msgs/msg/UUID\n" in status
    goal = message_definition("pg_msgs/action/ExecutePick_Goal", SHARE)
    assert goal.startswith("# Drive the arm") and "MSG: trajectory_msgs/msg/JointTrajectory\n" in goal


def recorded_types() -> list[str]:
    """Every type a design run's recording holds: the recorder's default topics, and the feedback and status
    topics of every action of the graph (the recorder's ``actions`` default to all, and the graph serves
    every action of pg_msgs)."""
    actions = sorted(path.stem for path in (SRC / "pg_msgs" / "action").glob("*.action"))
    assert {"DesignGripper", "ExecutePick", "OptimizeTrajectory", "OptimizeTopology"} <= set(actions)
    feedback = [f"pg_msgs/action/{action}_FeedbackMessage" for action in actions]
    return sorted({*parse_topics(list(DEFAULT_TOPICS)).values(), "action_msgs/msg/GoalStatusArray", *feedback})


def generated_types() -> list[str]:
    """The types rosidl generates around pg_msgs' actions and service, which no interface file spells out."""
    parts = ["FeedbackMessage", "SendGoal_Request", "SendGoal_Response", "GetResult_Request", "GetResult_Response"]
    actions = sorted(path.stem for path in (SRC / "pg_msgs" / "action").glob("*.action"))
    return [f"pg_msgs/action/{action}_{part}" for action in actions for part in parts]


def _name_mcap_ros2_accepts(type_name: str) -> str:
    """``pkg/ns/Name_Part`` → ``pkg/ns/NamePart``: mcap_ros2's encoder refuses the generated names as it does
    for decoding (the text of the first section is parsed under the name given)."""
    package, _, name = type_name.rpartition("/")
    return f"{package}/{name.replace('_', '')}"


def _decode_with_mcap_ros2(type_name: str, text: str):
    """mcap_ros2's decoder of ``type_name`` (under the name the factory gives the types whose names its parser
    refuses)."""
    schema = Schema(id=1, name=type_name, encoding="ros2msg", data=text.encode())
    return GeneratedTypesDecoderFactory().decoder_for("cdr", schema)


@pytest.mark.parametrize("type_name", recorded_types() + generated_types())
def test_every_recorded_type_parses_with_both_libraries(type_name):
    """rosbags parses the definition into exactly the type rosidl generated (the RIHS01 hash of what it parsed
    is the one in ``share/<pkg>/<ns>/<Name>.json``, which covers every field's name, type and bound, nested
    types included); mcap_ros2 parses every section of it; a message encoded from sample values decodes to
    those values with both."""
    text = message_definition(type_name, SHARE)
    types = get_types_from_msg(text, type_name)
    store = get_typestore(Stores.EMPTY)
    store.register(types)
    assert store.hash_rihs01(type_name) == type_hash_from_share(type_name)
    values = sample(types, type_name)
    alias = _name_mcap_ros2_accepts(type_name)
    data = serialize_dynamic(alias, text)[alias](values)
    assert plain(store.deserialize_cdr(data, type_name)) == values
    assert plain(_decode_with_mcap_ros2(type_name, text)(data)) == values


def test_mcap_ros2_refuses_the_names_of_generated_types():
    """Why :class:`GeneratedTypesDecoderFactory` exists: mcap_ros2 0.6's parser validates the schema name as a
    ``.msg`` message name, and ``Name_FeedbackMessage`` is none, whatever the schema text. Every section of
    the text is valid (under another name it parses). When this fails, mcap_ros2 accepts the generated names
    and the factory can go."""
    type_name = "pg_msgs/action/DesignGripper_FeedbackMessage"
    text = message_definition(type_name, SHARE)
    with pytest.raises(Exception, match="DesignGripper_FeedbackMessage' is an invalid message name"):
        generate_dynamic(type_name, text)
    assert "pg_msgs/DesignGripperFeedbackMessage" in generate_dynamic("pg_msgs/DesignGripperFeedbackMessage", text)


def test_service_event_definition_parses_with_both_libraries():
    """Service introspection's ``Name_Event`` (not recorded by default): the request and response as bounded
    sequences of at most one. rosbags files a ``srv`` type under ``pkg/srv/msg/...`` (so its readers cannot
    look the topic type up), and computes another hash for ``char[16]`` than rosidl: only the parse and the
    decoded values are checked here."""
    type_name = "std_srvs/srv/Trigger_Event"
    text = message_definition(type_name)
    assert text.startswith("service_msgs/ServiceEventInfo info\nTrigger_Request[<=1] request\n")
    types = get_types_from_msg(text, type_name)
    assert set(types) >= {"std_srvs/srv/msg/Trigger_Request", "service_msgs/msg/ServiceEventInfo"}
    fields = dict(types["std_srvs/srv/msg/Trigger_Event"][1])
    assert fields["request"][1][1] == 1  # bounded: at most one
    values = sample(types, "std_srvs/srv/msg/Trigger_Event")
    alias = _name_mcap_ros2_accepts(type_name)
    data = serialize_dynamic(alias, text)[alias](values)
    assert plain(_decode_with_mcap_ros2(type_name, text)(data)) == values


@pytest.mark.parametrize("compression", ["zstd", "lz4"])
def test_mcap_ros2_and_rosbags_read_identical_contents(tmp_path, compression):
    path = tmp_path / "run.mcap"
    written = write_sample(path, compression)
    assert path.exists() and not (tmp_path / "run.mcap.part").exists()

    with path.open("rb") as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
        assert header.profile == "ros2"
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["sensor_msgs/msg/JointState"].encoding == "ros2msg"
        channels = {c.topic: c for c in summary.channels.values()}
        js = channels["/joint_states"]
        assert js.message_encoding == "cdr" and js.metadata["topic_type_hash"] == HASH
        assert yaml.safe_load(js.metadata["offered_qos_profiles"])[0]["reliability"] == "best_effort"
        assert {ci.compression for ci in summary.chunk_indexes} == {compression}
        assert len(summary.chunk_indexes) > 1
        meta = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
        info = yaml.safe_load(meta[0].metadata["serialized_metadata"])
        assert info["message_count"] == sum(len(v) for v in written.values())
        assert info["ros_distro"] == "jazzy" and info["storage_identifier"] == "mcap"
        counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
        assert counts["/joint_states"] == 50

    ros2 = {"/joint_states": [], "/forward_position_controller/commands": [], "/log": []}
    for m in read_ros2_messages(str(path), topics=list(ros2)):
        ros2[m.channel.topic].append(m.ros_msg)
    for got, want in zip(ros2["/joint_states"], written["/joint_states"], strict=True):
        assert list(got.name) == want["name"] and list(got.position) == want["position"]
        assert list(got.velocity) == want["velocity"] and got.header.stamp.nanosec == want["header"]["stamp"]["nanosec"]
    for got, want in zip(
        ros2["/forward_position_controller/commands"], written["/forward_position_controller/commands"], strict=True
    ):
        assert list(got.data) == want["data"]
    assert [m.data for m in ros2["/log"]] == written["/log"]

    bags: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for conn, _stamp, raw in reader.messages():
            bags.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
        qos = {c.topic: c.ext.offered_qos_profiles for c in reader.connections}
    assert qos["/log"][0].depth == 1
    for a, b in zip(bags["/joint_states"], ros2["/joint_states"], strict=True):
        assert list(a.name) == list(b.name) and a.position.tolist() == list(b.position)
        assert a.velocity.tolist() == list(b.velocity) and a.header.stamp.sec == b.header.stamp.sec
    for a, b in zip(
        bags["/forward_position_controller/commands"], ros2["/forward_position_controller/commands"], strict=True
    ):
        assert a.data.tolist() == list(b.data)
    assert [m.data for m in bags["/log"]] == written["/log"]
    assert [m.feedback.progress for m in bags["/execute_pick/_action/feedback"]] == written["/fb"]


WRITER = textwrap.dedent(
    """
    import sys, time
    sys.path[:0] = {paths!r}
    from mcap_ros2._dynamic import serialize_dynamic
    from pg_bringup.mcap_io import BagWriter, message_definition
    enc = serialize_dynamic("std_msgs/msg/String", message_definition("std_msgs/msg/String"))["std_msgs/msg/String"]
    bag = BagWriter({path!r}, chunk_size=4096, flush_interval=0.0)
    bag.add_topic("/count", "std_msgs/msg/String")
    for k in range(200):
        bag.write("/count", enc({{"data": f"message {{k:04d}}"}}), {t0} + k * 1000)
    bag.flush()  # everything so far is in finished chunks
    for k in range(200, 210):
        bag.write("/count", enc({{"data": f"message {{k:04d}}"}}), {t0} + k * 1000)  # stays in memory
    print("READY", 200, flush=True)
    time.sleep(60)
    """
)


def test_a_writer_killed_with_sigkill_leaves_a_recoverable_part_file(tmp_path):
    final = tmp_path / "killed.mcap"
    paths = [str(SRC / "pg_bringup"), str(SRC / "pg_core"), str(SRC / "pg_traj")]
    script = WRITER.format(paths=paths, path=str(final), t0=T0)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        line = proc.stdout.readline().split()
        assert line[:1] == ["READY"], line
        flushed = int(line[1])
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL
    part = tmp_path / "killed.mcap.part"
    assert not final.exists()
    assert part.exists() and part.stat().st_size > 0
    with part.open("rb") as f, pytest.raises(Exception):  # noqa: B017 (no summary: any reader error)
        list(make_reader(f).iter_messages())
    with part.open("rb") as f:  # the finished chunks are all there, the file just ends after them
        chunks = []
        with pytest.raises(EndOfFile):
            for record in StreamReader(f, emit_chunks=True).records:
                chunks += [record] if isinstance(record, Chunk) else []
    assert len(chunks) >= 2 and {c.compression for c in chunks} == {"zstd"}

    report = recover(part)
    assert report.path == final and report.truncated
    assert report.messages == {"/count": flushed}
    texts = [m.ros_msg.data for m in read_ros2_messages(str(final))]
    assert texts == [f"message {k:04d}" for k in range(flushed)]
    with AnyReader([final]) as reader:
        assert [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()] == texts
    # recover() of a finished file keeps everything.
    again = recover(final, tmp_path / "copy.mcap")
    assert not again.truncated and again.total == flushed


def test_iter_messages_gives_raw_bytes_in_log_time_order(tmp_path):
    path = tmp_path / "raw.mcap"
    enc = encoder("std_msgs/msg/String")
    payloads = [enc({"data": f"m{k}"}) for k in range(5)]
    with BagWriter(path) as bag:
        bag.add_topic("/a", "std_msgs/msg/String")
        bag.add_topic("/b", "std_msgs/msg/String")
        for k in (3, 1, 4, 0, 2):  # out of order on purpose
            bag.write("/a" if k % 2 else "/b", payloads[k], T0 + k)
    got = list(iter_messages(path))
    assert [g[2] for g in got] == [T0 + k for k in range(5)]
    assert [g[3] for g in got] == payloads
    assert {g[1] for g in got} == {"std_msgs/msg/String"}
    assert [g[0] for g in iter_messages(path, topics=["/a"])] == ["/a", "/a"]


def test_writer_refuses_to_overwrite_and_mismatched_topics(tmp_path):
    path = tmp_path / "x.mcap"
    with BagWriter(path) as bag:
        bag.add_topic("/a", "std_msgs/msg/String")
        with pytest.raises(ValueError, match="already recorded"):
            bag.add_topic("/a", "std_msgs/msg/Bool")
        with pytest.raises(KeyError):
            bag.write("/nope", b"", 0)
    with pytest.raises(FileExistsError):
        BagWriter(path)


def test_qos_yaml_is_rosbag2s_layout():
    doc = yaml.safe_load(qos_yaml([QosProfile()]))
    assert doc == [
        {
            "history": "keep_last",
            "depth": 10,
            "reliability": "reliable",
            "durability": "volatile",
            "deadline": {"sec": 9223372036, "nsec": 854775807},
            "lifespan": {"sec": 9223372036, "nsec": 854775807},
            "liveliness": "automatic",
            "liveliness_lease_duration": {"sec": 9223372036, "nsec": 854775807},
            "avoid_ros_namespace_conventions": False,
        }
    ]


def _stamp(t: int) -> dict:
    return {"sec": t // 10**9, "nanosec": t % 10**9}


def test_summary_and_stream_tracking_error(tmp_path):
    """States lag the streamed commands by one period: the error is the largest step between commands."""
    path = tmp_path / "stream.mcap"
    enc_js, enc_cmd = encoder("sensor_msgs/msg/JointState"), encoder("std_msgs/msg/Float64MultiArray")
    period = 8_000_000
    t = np.arange(100)
    cmd = np.outer(np.sin(t * 0.05), [0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    order = [5, 3, 1, 0, 2, 4]  # joint states in another order: matched by name
    with BagWriter(path) as bag:
        bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        bag.add_topic("/forward_position_controller/commands", "std_msgs/msg/Float64MultiArray")
        for k in t:
            bag.write(
                "/forward_position_controller/commands",
                enc_cmd({"layout": {"dim": [], "data_offset": 0}, "data": cmd[k].tolist()}),
                T0 + k * period,
            )
            state = cmd[k - 1] if k > 0 else cmd[0]
            msg = {
                "header": {"stamp": _stamp(T0), "frame_id": ""},
                "name": [JOINT_NAMES[j] for j in order],
                "position": state[order].tolist(),
                "velocity": [],
                "effort": [],
            }
            bag.write("/joint_states", enc_js(msg), T0 + k * period + 1000)
    s = summarize(path)
    assert s.message_count == 200 and s.topics["/joint_states"].count == 100
    assert s.duration == pytest.approx((99 * period + 1000) * 1e-9)
    assert s.topics["/forward_position_controller/commands"].rate_hz == pytest.approx(125.0)
    expected = np.abs(np.diff(cmd, axis=0)).max(axis=0)
    (tr,) = s.tracking
    assert tr.command_topic == "/forward_position_controller/commands"
    np.testing.assert_allclose([tr.per_joint[j] for j in JOINT_NAMES], expected, rtol=1e-12)
    assert s.max_tracking_error == pytest.approx(expected.max())
    assert "max tracking error" in s.format() and "/joint_states" in s.format()


def test_trajectory_tracking_error(tmp_path):
    """States on a JointTrajectory's spline except for a 0.01 rad offset on one joint during the motion."""
    from pg_pick.joint_trajectory import TrajectoryPoint, build_trajectory

    path = tmp_path / "traj.mcap"
    enc_js, enc_traj = encoder("sensor_msgs/msg/JointState"), encoder("trajectory_msgs/msg/JointTrajectory")
    q0 = np.zeros(6)
    pts = [(0.5, np.full(6, 0.2)), (1.0, np.full(6, 0.3))]
    msg = {
        "header": {"stamp": _stamp(0), "frame_id": ""},
        "joint_names": list(JOINT_NAMES),
        "points": [
            {
                "positions": q.tolist(),
                "velocities": [],
                "accelerations": [],
                "effort": [],
                "time_from_start": {"sec": 0, "nanosec": int(tt * 1e9)},
            }
            for tt, q in pts
        ],
    }
    ref = build_trajectory(JOINT_NAMES, [TrajectoryPoint(q, time_from_start=tt) for tt, q in pts], q0, None)
    start = T0 + 12 * 8_000_000
    with BagWriter(path) as bag:
        bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        bag.add_topic("/scaled_joint_trajectory_controller/joint_trajectory", "trajectory_msgs/msg/JointTrajectory")
        for k in range(200):
            t = T0 + k * 8_000_000
            if t == start:
                bag.write("/scaled_joint_trajectory_controller/joint_trajectory", enc_traj(msg), t)
            rel = (t - start) * 1e-9
            q = ref.sample(rel)[0][0] if rel >= 0 else q0
            if 0 < rel < 1.0:
                q = q + np.array([0, 0, 0.01, 0, 0, 0])
            bag.write(
                "/joint_states",
                enc_js(
                    {
                        "header": {"stamp": _stamp(t), "frame_id": ""},
                        "name": list(JOINT_NAMES),
                        "position": q.tolist(),
                        "velocity": [0.0] * 6,
                        "effort": [],
                    }
                ),
                t + 1,
            )
    (tr,) = summarize(path).tracking
    assert tr.command_topic == "/scaled_joint_trajectory_controller/joint_trajectory"
    assert tr.per_joint["elbow_joint"] == pytest.approx(0.01, abs=1e-6)
    assert tr.per_joint["shoulder_pan_joint"] < 1e-6
    assert tr.samples == 125  # states logged 1 ns after each 8 ms tick within [start, start + 1 s]


def test_no_tracking_without_commands(tmp_path):
    path = tmp_path / "states.mcap"
    enc = encoder("sensor_msgs/msg/JointState")
    with BagWriter(path) as bag:
        bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        bag.write("/joint_states", enc(joint_state(0)), T0)
    s = summarize(path)
    assert s.tracking == [] and s.max_tracking_error is None and s.topics["/joint_states"].rate_hz == 0.0


def test_the_summary_says_how_far_the_carried_object_rose(tmp_path):
    """Poses of an object lifted 10 cm and set 2 cm lower again: the summary gives first, last and highest z
    and the rise; a recording without the topic has no object line."""
    path = tmp_path / "object.mcap"
    enc = encoder("geometry_msgs/msg/PoseStamped")
    heights = np.concatenate([np.full(10, 0.02), np.linspace(0.02, 0.12, 50), np.linspace(0.12, 0.10, 10)])
    with BagWriter(path) as bag:
        bag.add_topic("/pg/object_pose", "geometry_msgs/msg/PoseStamped")
        for k, z in enumerate(heights):
            t = T0 + k * 20_000_000
            pose = {"position": {"x": 0.1, "y": 0.6, "z": float(z)}, "orientation": {"x": 0, "y": 0, "z": 0, "w": 1}}
            bag.write(
                "/pg/object_pose", enc({"header": {"stamp": _stamp(t), "frame_id": "base_link"}, "pose": pose}), t
            )
    track = summarize(path).carried_object
    assert track.samples == 70 and track.first_z == pytest.approx(0.02) and track.last_z == pytest.approx(0.10)
    assert track.highest_z == pytest.approx(0.12) and track.rise == pytest.approx(0.08)
    assert "rose 80.0 mm, highest 0.1200 m" in summarize(path).format()
    bare = tmp_path / "states.mcap"
    with BagWriter(bare) as bag:
        bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        bag.write("/joint_states", encoder("sensor_msgs/msg/JointState")(joint_state(0)), T0)
    assert summarize(bare).carried_object is None and "object (" not in summarize(bare).format()
