"""The recorder node across processes: a streamed pick (driver + simulated UR5), markers, a design record and
a design goal (a small ``/design_gripper`` server in this process) recorded into one MCAP in which every
message of every channel, action feedback and status included, decodes with mcap_ros2 and with rosbags to
the same values, those an independent subscriber received, byte for byte; a recorder killed with SIGKILL
leaves only a ``.part`` that recover() turns into a readable file; a burst faster than the executor is
recorded whole and in order."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import rosproc
import yaml
from action_msgs.msg import GoalStatus, GoalStatusArray
from decoded import channel_types, plain, read_with_mcap_ros2, read_with_rosbags
from geometry_msgs.msg import PoseStamped
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from msgfill import fill, to_data
from rclpy.action import ActionServer
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from records import object_away_record
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from test_driver_nodes import KEYFRAMES
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from pg_bringup.mcap_io import recover
from pg_bringup.recorder_node import type_hash_from_share
from pg_msgs.action import DesignGripper, ExecutePick
from pg_msgs.srv import LoadScene
from pg_ros.action_client import LockedActionClient
from pg_ros.convert import keyframes_msg

pytestmark = pytest.mark.ros
RATE_ARGS = ["-p", "driver.control_rate:=125.0"]
STREAM = "/forward_position_controller/commands"
TRAJECTORY = "/scaled_joint_trajectory_controller/joint_trajectory"
PICK = "/driver/execute_pick/_action"
DESIGN = "/design_gripper/_action"
# What the design server publishes as feedback: (stage, progress, detail).
DESIGN_FEEDBACK = [("candidates", 0.0, "3 candidates ✓"), ("trajectory", 0.5, "rank 2 of 3"), ("topology", 1.0, "")]
SUBSCRIBED = {  # topic → message class, for the independent subscriber
    STREAM: Float64MultiArray,
    TRAJECTORY: JointTrajectory,
    "/joint_states": JointState,
    "/pg/design_record": String,
    "/pg/markers": MarkerArray,
    "/pg/object_pose": PoseStamped,
    f"{PICK}/feedback": ExecutePick.Impl.FeedbackMessage,
    f"{PICK}/status": GoalStatusArray,
    f"{DESIGN}/feedback": DesignGripper.Impl.FeedbackMessage,
    f"{DESIGN}/status": GoalStatusArray,
}


def recorder(tmp: Path, output: Path, *extra: str):
    return rosproc.start(
        [
            str(rosproc.node_executable("pg_bringup", "recorder_node")),
            "--ros-args",
            "-p",
            f"output:={output}",
            *extra,
        ],
        tmp / f"recorder_{output.stem}.log",
    )


def wait_for_log(proc, needle: str, timeout: float = 30.0) -> None:
    deadline = time.monotonic() + timeout
    while needle not in rosproc.log_text(proc):
        assert proc.poll() is None, rosproc.log_text(proc)
        assert time.monotonic() < deadline, f"'{needle}' not logged:\n{rosproc.log_text(proc)}"
        time.sleep(0.05)


def _design(goal_handle):
    """A stand-in for the orchestrator's ``/design_gripper``: the feedback of DESIGN_FEEDBACK, then success."""
    for stage, progress, detail in DESIGN_FEEDBACK:
        goal_handle.publish_feedback(DesignGripper.Feedback(stage=stage, progress=progress, detail=detail))
    goal_handle.succeed()
    return DesignGripper.Result(success=True, record_path="/tmp/out/design.json", total_seconds=1.25)


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory):
    """Record a streamed pick, a pick by one JointTrajectory, 5 marker arrays, 3 design-record strings and a
    design goal; return what a second subscriber received (raw bytes per topic), the file, the driver's
    results (streamed pick first) and the design goal's id."""
    rosproc.isolate_domain()
    tmp = tmp_path_factory.mktemp("recorder")
    out = tmp / "run.mcap"
    sim = rosproc.start(
        [str(rosproc.node_executable("pg_sim", "sim_ur5_node")), "--ros-args", *RATE_ARGS], tmp / "sim.log"
    )
    driver = rosproc.start(
        [
            str(rosproc.node_executable("pg_pick", "driver_node")),
            "--ros-args",
            *RATE_ARGS,
            "-p",
            "driver.lift_height:=0.03",
            "-p",
            "driver.stale_timeout:=0.5",
        ],
        tmp / "driver.log",
    )
    procs = [sim, driver]
    try:
        with rosproc.client_node("recorder_test") as node:
            seen: dict[str, list[bytes]] = {topic: [] for topic in SUBSCRIBED}
            latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            for topic, cls in SUBSCRIBED.items():
                qos = latched if topic.endswith("/status") else 1000  # action status is latched
                node.create_subscription(cls, topic, lambda data, t=topic: seen[t].append(data), qos, raw=True)
            record_pub = node.create_publisher(String, "/pg/design_record", latched)
            marker_pub = node.create_publisher(MarkerArray, "/pg/markers", 10)
            design_server = ActionServer(node, DesignGripper, "/design_gripper", _design)
            design_client = LockedActionClient(node, DesignGripper, "/design_gripper")
            client = LockedActionClient(node, ExecutePick, "/driver/execute_pick")
            assert client.wait_for_server(timeout_sec=30), rosproc.log_text(driver)
            assert design_client.wait_for_server(timeout_sec=30)
            object_away_record(tmp / "scene")  # the sim's twin publishes the object's pose during the picks
            load_scene = node.create_client(LoadScene, "/sim_ur5/load_scene")
            assert load_scene.wait_for_service(timeout_sec=10)
            loaded = rosproc.wait_future(
                load_scene.call_async(LoadScene.Request(record_dir=str(tmp / "scene"))), 60, "load_scene"
            )
            assert loaded.success, loaded.message
            rec = recorder(tmp, out)
            procs.append(rec)
            for topic in SUBSCRIBED:
                wait_for_log(rec, f"recording {topic} ")
            time.sleep(0.3)  # the recorder's subscriptions match the publishers
            for k in range(3):
                record_pub.publish(String(data=json.dumps({"step": k, "note": "design record ✓"})))
            for k in range(5):
                marker_pub.publish(fill(MarkerArray(), 100 + k))
                time.sleep(0.02)
            design = design_client.send_goal_answered(DesignGripper.Goal(output_dir="/tmp/out", quick=True))
            design_result = rosproc.wait_future(design.get_result_async(), 30, "design result").result
            results = []
            for mode in ("stream", "trajectory"):
                handle = client.send_goal_answered(ExecutePick.Goal(keyframes=keyframes_msg(KEYFRAMES), mode=mode))
                results.append(rosproc.wait_future(handle.get_result_async(), 60, f"{mode} result").result)
            time.sleep(0.5)
            rec.send_signal(signal.SIGINT)
            rec.wait(timeout=20)
            design_server.destroy()  # no /design_gripper left on the domain once the fixture is done
            outcome = {
                "file": out,
                "seen": seen,
                "result": results[0],
                "trajectory_result": results[1],
                "design_goal_id": design.goal_id.uuid.tolist(),
                "design_result": design_result,
                "log": rosproc.log_text(rec),
                "rc": rec.returncode,
            }
    finally:
        for proc in procs:
            rosproc.stop(proc)
    yield outcome  # every node stopped: the tests after these see none of this run's topics


def test_sigint_closes_the_file_under_its_final_name(recorded_run):
    out = recorded_run["file"]
    assert recorded_run["rc"] == 0, recorded_run["log"]
    assert out.exists() and not out.with_name(out.name + ".part").exists()
    assert recorded_run["result"].success, recorded_run["result"].error.message
    assert recorded_run["trajectory_result"].success, recorded_run["trajectory_result"].error.message
    assert recorded_run["design_result"].success


def test_file_layout_is_rosbag2s(recorded_run):
    with recorded_run["file"].open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = {s.id: s for s in summary.schemas.values()}
        for topic in (STREAM, "/joint_states", "/pg/markers", "/pg/design_record"):
            assert topic in channels, sorted(channels)
        for action in (PICK, DESIGN):
            assert f"{action}/feedback" in channels and f"{action}/status" in channels, sorted(channels)
        for topic, channel in channels.items():
            schema = schemas[channel.schema_id]
            assert channel.message_encoding == "cdr" and schema.encoding == "ros2msg"
            # The type hash the publisher announced equals the one rosidl generated.
            assert channel.metadata["topic_type_hash"] == type_hash_from_share(schema.name), topic
            assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
            profiles = yaml.safe_load(channel.metadata["offered_qos_profiles"])
            assert profiles and {"reliability", "durability", "history", "depth"} <= set(profiles[0])
        record_qos = yaml.safe_load(channels["/pg/design_record"].metadata["offered_qos_profiles"])
        assert record_qos[0]["durability"] == "transient_local"
        status_qos = yaml.safe_load(channels["/driver/execute_pick/_action/status"].metadata["offered_qos_profiles"])
        assert status_qos[0]["durability"] == "transient_local"
        assert schemas[channels["/joint_states"].schema_id].name == "sensor_msgs/msg/JointState"
        assert "MSG: std_msgs/msg/Header" in schemas[channels["/joint_states"].schema_id].data.decode()
        meta = {m.name: m for m in reader.iter_metadata()}
        info = yaml.safe_load(meta["rosbag2"].metadata["serialized_metadata"])
        counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
        assert info["message_count"] == sum(counts.values()) > 0
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}


def test_recorded_bytes_are_what_a_subscriber_received(recorded_run):
    recorded: dict[str, list[bytes]] = {}
    with recorded_run["file"].open("rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages(log_time_order=True):
            recorded.setdefault(channel.topic, []).append(message.data)
    seen = recorded_run["seen"]
    assert len(seen[STREAM]) > 300
    # The driver's commands, received by this process and by the recorder over the wire: the same bytes.
    assert recorded[STREAM] == seen[STREAM], f"{len(recorded[STREAM])} recorded, {len(seen[STREAM])} received"
    # What this process published reached its own subscriber in-process, without the 0–3 bytes that pad the
    # CDR payload to a multiple of 4 on the wire (as the recorder, and rosbag2, receive it).
    for topic in ("/pg/design_record", "/pg/markers"):
        assert len(recorded[topic]) == len(seen[topic]), topic
        for rec, own in zip(recorded[topic], seen[topic], strict=True):
            assert rec[: len(own)] == own and len(rec) - len(own) < 4 and len(rec) % 4 == 0, topic
    assert len(recorded["/joint_states"]) > 300


def _read_with_plain_mcap_ros2(path: Path, topics: list[str]) -> dict[str, list]:
    """mcap_ros2's messages of ``topics`` as a user reads them, ``read_ros2_messages(path)``."""
    messages: dict[str, list] = {}
    for m in read_ros2_messages(str(path), topics=topics):
        messages.setdefault(m.channel.topic, []).append(m.ros_msg)
    return messages


def _in_order_within(recorded: list, received: list) -> bool:
    """Every recorded message is one of the received ones, in the order received (a subsequence)."""
    remaining = iter(received)
    return all(any(message == other for other in remaining) for message in recorded)


def test_every_message_of_every_channel_decodes_with_mcap_ros2_and_rosbags(recorded_run):
    """Both libraries decode every message of every channel, to the same values; those values are what the
    independent subscriber received (deserialized by rclpy), message for message; the design goal's feedback
    and status carry what the server published."""
    path = recorded_run["file"]
    channels = channel_types(path)
    assert set(channels) == set(SUBSCRIBED), sorted(channels)
    counts = {topic: count for topic, (_type, count) in channels.items()}
    assert all(counts.values()), counts
    bags = {topic: [plain(m) for m in messages] for topic, messages in read_with_rosbags(path).items()}
    ros2 = {topic: [plain(m) for m in messages] for topic, messages in read_with_mcap_ros2(path).items()}
    assert {topic: len(messages) for topic, messages in bags.items()} == counts
    assert {topic: len(messages) for topic, messages in ros2.items()} == counts
    for topic in channels:
        assert ros2[topic] == bags[topic], topic
    # The standard reader, no factory: every channel but those of the _FeedbackMessage types.
    standard = [topic for topic, (type_name, _count) in channels.items() if not type_name.endswith("_FeedbackMessage")]
    assert len(standard) == len(channels) - 2
    plain_reader = {
        topic: [plain(m) for m in messages] for topic, messages in _read_with_plain_mcap_ros2(path, standard).items()
    }
    assert plain_reader == {topic: bags[topic] for topic in standard}
    seen = {topic: list(raw) for topic, raw in recorded_run["seen"].items()}
    for topic, cls in SUBSCRIBED.items():
        received = [plain(deserialize_message(raw, cls)) for raw in seen[topic]]
        assert _in_order_within(bags[topic], received), (
            f"{topic}: {len(bags[topic])} recorded, {len(received)} received"
        )

    feedback = bags[f"{DESIGN}/feedback"]
    assert [(m["feedback"]["stage"], m["feedback"]["progress"], m["feedback"]["detail"]) for m in feedback] == (
        DESIGN_FEEDBACK
    )
    goal_id = recorded_run["design_goal_id"]
    assert all(m["goal_id"]["uuid"] == goal_id for m in feedback)
    final = bags[f"{DESIGN}/status"][-1]["status_list"]
    assert [(s["goal_info"]["goal_id"]["uuid"], s["status"]) for s in final] == [(goal_id, GoalStatus.STATUS_SUCCEEDED)]
    phases = {m["feedback"]["phase"] for m in bags[f"{PICK}/feedback"]}
    assert phases >= {"approach", "insert", "lift", "retreat"}


def test_rosbag2_directory_reader_checks_every_type_hash(recorded_run, tmp_path):
    """The recording as ``ros2 bag`` lays out a bag folder (the MCAP and its ``metadata.yaml``, from the
    ``rosbag2`` metadata record): rosbags' reader then compares each topic's type hash, as the publisher
    announced it, with the RIHS01 hash of the type it parsed from the schema, for every topic, and decodes
    every message."""
    path = recorded_run["file"]
    bag = tmp_path / "bag"
    bag.mkdir()
    shutil.copy(path, bag / path.name)
    with path.open("rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    info = yaml.safe_load(meta["rosbag2"]["serialized_metadata"])
    (bag / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}))
    with AnyReader([bag]) as reader:
        digests = {c.topic: c.digest for c in reader.connections}
        assert set(digests) == set(SUBSCRIBED) and all(d.startswith("RIHS01_") for d in digests.values()), digests
        decoded = Counter(
            conn.topic for conn, _stamp, raw in reader.messages() if reader.deserialize(raw, conn.msgtype)
        )
    assert decoded == {topic: count for topic, (_type, count) in channel_types(path).items()}


def test_mcap_ros2_and_rosbags_read_identical_contents(recorded_run):
    path = recorded_run["file"]
    fb = f"{PICK}/feedback"
    bags = read_with_rosbags(path)
    ros2 = read_with_mcap_ros2(path)
    assert set(ros2) == set(bags)
    assert {k: len(v) for k, v in ros2.items()} == {k: len(v) for k, v in bags.items()}
    for a, b in zip(ros2["/joint_states"], bags["/joint_states"], strict=True):
        assert list(a.name) == list(b.name) and list(a.position) == b.position.tolist()
        assert list(a.velocity) == b.velocity.tolist()
        assert (a.header.stamp.sec, a.header.stamp.nanosec) == (b.header.stamp.sec, b.header.stamp.nanosec)
    for a, b in zip(ros2[STREAM], bags[STREAM], strict=True):
        assert list(a.data) == b.data.tolist()
    assert [m.data for m in ros2["/pg/design_record"]] == [m.data for m in bags["/pg/design_record"]]
    assert [json.loads(m.data)["step"] for m in ros2["/pg/design_record"]] == [0, 1, 2]
    for a, b in zip(ros2["/pg/markers"], bags["/pg/markers"], strict=True):
        assert len(a.markers) == len(b.markers)
        for ma, mb in zip(a.markers, b.markers, strict=True):
            assert (ma.ns, ma.id, ma.text, ma.type) == (mb.ns, mb.id, mb.text, mb.type)
            assert [p.x for p in ma.points] == [p.x for p in mb.points]
            assert ma.pose.position.x == mb.pose.position.x and ma.color.a == mb.color.a
    assert [m.feedback.phase for m in ros2[fb]] == [m.feedback.phase for m in bags[fb]]
    assert {m.feedback.phase for m in bags[fb]} >= {"approach", "insert", "lift", "retreat"}
    assert all(0.0 <= m.feedback.progress <= 1.0 for m in bags[fb])
    st = f"{PICK}/status"
    assert [[s.status for s in m.status_list] for m in ros2[st]] == [
        [s.status for s in m.status_list] for m in bags[st]
    ]
    assert any(s.status == 4 for m in ros2[st] for s in m.status_list)  # SUCCEEDED


def test_markers_survive_the_round_trip(recorded_run):
    """Every marker array as published (seeded fill) equals what mcap_ros2 decodes."""
    decoded = [m.ros_msg for m in read_ros2_messages(str(recorded_run["file"]), topics=["/pg/markers"])]
    assert len(decoded) == 5
    for k, msg in enumerate(decoded):
        want = to_data(fill(MarkerArray(), 100 + k))
        assert len(msg.markers) == len(want["markers"])
        for got, ref in zip(msg.markers, want["markers"], strict=True):
            assert got.ns == ref["ns"] and got.id == ref["id"] and got.text == ref["text"]
            assert np.allclose([p.x for p in got.points], [p["x"] for p in ref["points"]])


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_a_killed_recorder_leaves_a_recoverable_part_and_sigterm_closes(tmp_path, sig):
    """SIGKILL: no file under the final name, a ``.part`` that recover() completes with every message of
    the flushed chunks. SIGTERM: closed and renamed like SIGINT."""
    rosproc.isolate_domain()
    out = tmp_path / "killed.mcap"
    with rosproc.client_node("recorder_kill") as node:
        pub = node.create_publisher(String, "/pg/design_record", 100)
        rec = recorder(tmp_path, out, "-p", "flush_interval:=0.2", "-p", "topics:=['/pg/design_record']")
        try:
            wait_for_log(rec, "recording /pg/design_record")
            time.sleep(0.3)
            sent = []
            for k in range(60):
                text = f"record {k:03d}"
                pub.publish(String(data=text))
                sent.append(text)
                time.sleep(0.02)
            time.sleep(0.6)  # at least two flush intervals after the last message
            os.kill(rec.pid, sig)
            rec.wait(timeout=20)
        finally:
            rosproc.stop(rec)
    part = out.with_name(out.name + ".part")
    if sig == signal.SIGTERM:
        assert rec.returncode == 0 and out.exists() and not part.exists()
        assert [m.ros_msg.data for m in read_ros2_messages(str(out), topics=["/pg/design_record"])] == sent
        return
    assert not out.exists(), "a killed recorder left a file under the final name"
    assert part.exists() and part.stat().st_size > 0
    report = recover(part)
    assert report.path == out and out.exists()
    texts = [m.ros_msg.data for m in read_ros2_messages(str(out), topics=["/pg/design_record"])]
    assert len(texts) >= 50 and texts == sent[: len(texts)]
    with AnyReader([out]) as reader:
        record = [c for c in reader.connections if c.topic == "/pg/design_record"]
        assert [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages(record)] == texts


def test_a_burst_is_recorded_whole_and_in_order(tmp_path):
    """2000 messages published back to back, faster than one executor cycle per message: the recorder takes
    what queued in batches (every ``drain_period``), and writes every message once, in order, byte for byte. The
    publisher keeps all (reliable) and the recorder's queue holds the burst, so a message can only go
    missing, repeat or reorder in the recorder's own taking."""
    rosproc.isolate_domain()
    out = tmp_path / "burst.mcap"
    sent = [f"burst {k:04d}" for k in range(2000)]
    keep_all = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    with rosproc.client_node("recorder_burst") as node:
        pub = node.create_publisher(String, "/pg/design_record", keep_all)
        rec = recorder(tmp_path, out, "-p", "depth:=5000", "-p", "topics:=['/pg/design_record']")
        try:
            wait_for_log(rec, "recording /pg/design_record")
            deadline = time.monotonic() + 10
            while pub.get_subscription_count() < 1 and time.monotonic() < deadline:
                time.sleep(0.02)
            time.sleep(0.3)
            for text in sent:
                pub.publish(String(data=text))
            assert pub.wait_for_all_acked(Duration(seconds=10))
            time.sleep(1.0)
            rec.send_signal(signal.SIGINT)
            rec.wait(timeout=20)
            log = rosproc.log_text(rec)
        finally:
            rosproc.stop(rec)
    assert rec.returncode == 0, log
    assert [m.ros_msg.data for m in read_ros2_messages(str(out), topics=["/pg/design_record"])] == sent
    batch = int(re.search(r"largest batch (\d+)", log).group(1))
    assert batch > 1, f"the burst never queued up, so the batched take was not exercised:\n{log}"


def test_a_restarted_recorder_never_writes_over_the_file_of_the_one_before(tmp_path):
    from pg_bringup.recorder_node import free_output

    path = tmp_path / "session.mcap"
    assert free_output(path) == path
    (tmp_path / "session.mcap.part").write_bytes(b"killed")
    assert free_output(path) == tmp_path / "session_restart1.mcap"
    (tmp_path / "session_restart1.mcap").write_bytes(b"finished")
    assert free_output(path) == tmp_path / "session_restart2.mcap"
