"""The recorder node across processes: a streamed pick (driver + simulated UR5), markers and a design record
recorded into one MCAP that mcap_ros2 and rosbags read back with identical contents, byte for byte what an
independent subscriber received; a recorder killed with SIGKILL leaves only a ``.part`` that recover() turns
into a readable file; a burst faster than the executor is recorded whole and in order."""

from __future__ import annotations

import json
import os
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest
import rosproc
import yaml
from mcap.reader import make_reader
from mcap_ros2.reader import read_ros2_messages
from msgfill import fill, to_data
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from std_msgs.msg import Float64MultiArray, String
from test_driver_nodes import KEYFRAMES
from visualization_msgs.msg import MarkerArray

from pg_bringup.mcap_io import recover
from pg_bringup.recorder_node import type_hash_from_share
from pg_msgs.action import ExecutePick
from pg_ros.action_client import LockedActionClient
from pg_ros.convert import keyframes_msg

pytestmark = pytest.mark.ros
RATE_ARGS = ["-p", "driver.control_rate:=125.0"]
STREAM = "/forward_position_controller/commands"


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


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory):
    """Record a streamed pick, 5 marker arrays and 3 design-record strings; return what a second subscriber
    received (raw bytes per topic), the file, and the driver's result."""
    rosproc.isolate_domain()
    tmp = tmp_path_factory.mktemp("recorder")
    out = tmp / "run.mcap"
    sim = rosproc.start(
        [str(rosproc.node_executable("pg_traj", "sim_ur5_node")), "--ros-args", *RATE_ARGS], tmp / "sim.log"
    )
    driver = rosproc.start(
        [
            str(rosproc.node_executable("pg_traj", "driver_node")),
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
            seen: dict[str, list[bytes]] = {STREAM: [], "/pg/design_record": [], "/pg/markers": []}
            for topic, cls in (
                (STREAM, Float64MultiArray),
                ("/pg/design_record", String),
                ("/pg/markers", MarkerArray),
            ):
                node.create_subscription(cls, topic, lambda data, t=topic: seen[t].append(data), 1000, raw=True)
            latched = QoSProfile(depth=10, durability=DurabilityPolicy.TRANSIENT_LOCAL)
            record_pub = node.create_publisher(String, "/pg/design_record", latched)
            marker_pub = node.create_publisher(MarkerArray, "/pg/markers", 10)
            client = LockedActionClient(node, ExecutePick, "/driver/execute_pick")
            assert client.wait_for_server(timeout_sec=30), rosproc.log_text(driver)
            rec = recorder(tmp, out)
            procs.append(rec)
            action = "/driver/execute_pick/_action"
            for topic in (STREAM, "/joint_states", "/pg/markers", "/pg/design_record", f"{action}/status"):
                wait_for_log(rec, f"recording {topic} ")
            wait_for_log(rec, f"recording {action}/feedback ")
            time.sleep(0.3)  # the recorder's subscriptions match the publishers
            for k in range(3):
                record_pub.publish(String(data=json.dumps({"step": k, "note": "design record ✓"})))
            for k in range(5):
                marker_pub.publish(fill(MarkerArray(), 100 + k))
                time.sleep(0.02)
            goal = ExecutePick.Goal(keyframes=keyframes_msg(KEYFRAMES), mode="stream")
            handle = client.send_goal_answered(goal)
            result = rosproc.wait_future(handle.get_result_async(), 60, "result").result
            time.sleep(0.5)
            rec.send_signal(signal.SIGINT)
            rec.wait(timeout=20)
            yield {"file": out, "seen": seen, "result": result, "log": rosproc.log_text(rec), "rc": rec.returncode}
    finally:
        for proc in procs:
            rosproc.stop(proc)


def test_sigint_closes_the_file_under_its_final_name(recorded_run):
    out = recorded_run["file"]
    assert recorded_run["rc"] == 0, recorded_run["log"]
    assert out.exists() and not out.with_name(out.name + ".part").exists()
    assert recorded_run["result"].success, recorded_run["result"].error.message


def test_file_layout_is_rosbag2s(recorded_run):
    with recorded_run["file"].open("rb") as f:
        reader = make_reader(f)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = {s.id: s for s in summary.schemas.values()}
        for topic in (STREAM, "/joint_states", "/pg/markers", "/pg/design_record"):
            assert topic in channels, sorted(channels)
        assert "/driver/execute_pick/_action/feedback" in channels
        assert "/driver/execute_pick/_action/status" in channels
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


def test_mcap_ros2_and_rosbags_read_identical_contents(recorded_run):
    path = recorded_run["file"]
    fb = "/driver/execute_pick/_action/feedback"
    bags: dict[str, list] = {}
    with AnyReader([path]) as reader:
        for conn, _stamp, raw in reader.messages():
            bags.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    # mcap_ros2 0.6 rejects the action feedback schema (its parser refuses the field type
    # 'pg_msgs/action/ExecutePick_Feedback' that mcap_io writes): every other topic is compared with it.
    ros2: dict[str, list] = {}
    for m in read_ros2_messages(str(path), topics=[t for t in bags if t != fb]):
        ros2.setdefault(m.channel.topic, []).append(m.ros_msg)
    assert set(ros2) == set(bags) - {fb}
    assert {k: len(v) for k, v in ros2.items()} == {k: len(v) for k, v in bags.items() if k != fb}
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
    assert {m.feedback.phase for m in bags[fb]} >= {"approach", "insert", "lift", "retreat"}
    assert all(0.0 <= m.feedback.progress <= 1.0 for m in bags[fb])
    st = "/driver/execute_pick/_action/status"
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
        assert [m.ros_msg.data for m in read_ros2_messages(str(out))] == sent
        return
    assert not out.exists(), "a killed recorder left a file under the final name"
    assert part.exists() and part.stat().st_size > 0
    report = recover(part)
    assert report.path == out and out.exists()
    texts = [m.ros_msg.data for m in read_ros2_messages(str(out))]
    assert len(texts) >= 50 and texts == sent[: len(texts)]
    with AnyReader([out]) as reader:
        assert [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()] == texts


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
    assert [m.ros_msg.data for m in read_ros2_messages(str(out))] == sent
    batch = int(re.search(r"largest batch (\d+)", log).group(1))
    assert batch > 1, f"the burst never queued up, so the batched take was not exercised:\n{log}"
