"""``./pg replay`` end to end: the summary of a recording with known contents (counts, rates, duration,
tracking error), republishing its commands drives the simulated UR5 to where the recording went, ``--layout``
writes a Foxglove layout of what the recording holds, and bad input ends with an exit code and one line on
stderr, never a traceback. Also the shipped RViz config."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
from pathlib import Path
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree

import numpy as np
import pytest
import rosproc
import yaml
from mcap_ros2._dynamic import serialize_dynamic
from sensor_msgs.msg import JointState

from pg_bringup.mcap_io import BagWriter, message_definition, summarize
from pg_bringup.recorder_node import DEFAULT_TOPICS, parse_topics
from pg_core.params import DriverParams
from pg_core.record import foreign_entries
from pg_core.robot import JOINT_NAMES

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
T0 = 1_700_000_000_000_000_000  # ns
RATE = 125.0
N = 126  # one second of commands at 125 Hz
OFFSET = 0.0125  # rad: the recorded states trail the commands by this on the elbow
Q0 = np.array(DriverParams().sim_initial_joints)
RAMP = np.array([0.0, 0.0, 0.0, 0.2, 0.0, 0.4])  # rad over the second: 0.2 and 0.4 rad/s


CONFIG = ROOT / "src" / "pg_bringup" / "config"
MARKERS = next(
    topic for topic, type_name in parse_topics(list(DEFAULT_TOPICS)).items() if type_name.endswith("/MarkerArray")
)
FEEDBACK = "/driver/execute_pick/_action/feedback"


def pg(*args: str, timeout: float = 120, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(ROOT / "pg"), *args], capture_output=True, text=True, timeout=timeout, env={**os.environ, **(env or {})}
    )


def encoder(type_name: str):
    return serialize_dynamic(type_name, message_definition(type_name))[type_name]


def commands(k: int) -> np.ndarray:
    return Q0 + RAMP * k / (N - 1)


def write_recording(path: Path) -> None:
    """One second of streamed commands (a ramp from Q0) and joint states OFFSET behind on the elbow, 2 ms
    after each command; 3 strings."""
    enc_js, enc_cmd = encoder("sensor_msgs/msg/JointState"), encoder("std_msgs/msg/Float64MultiArray")
    enc_str = encoder("std_msgs/msg/String")
    with BagWriter(path, chunk_size=4096) as bag:  # many chunks: half the file holds whole ones
        bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        bag.add_topic("/forward_position_controller/commands", "std_msgs/msg/Float64MultiArray")
        bag.add_topic("/pg/design_record", "std_msgs/msg/String")
        for k in range(N):
            t = T0 + round(k * 1e9 / RATE)
            q = commands(k)
            bag.write(
                "/forward_position_controller/commands",
                enc_cmd({"layout": {"dim": [], "data_offset": 0}, "data": q.tolist()}),
                t,
            )
            measured = q.copy()
            measured[2] -= OFFSET
            stamp = {"sec": (t + 2_000_000) // 10**9, "nanosec": (t + 2_000_000) % 10**9}
            state = {
                "header": {"stamp": stamp, "frame_id": ""},
                "name": list(JOINT_NAMES),
                "position": measured.tolist(),
                "velocity": [0.0] * 6,
                "effort": [],
            }
            bag.write("/joint_states", enc_js(state), t + 2_000_000)
        for k in range(3):
            bag.write("/pg/design_record", enc_str({"data": f"record {k}"}), T0 + k * 400_000_000)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    rosproc.isolate_domain()
    path = tmp_path_factory.mktemp("replay") / "run.mcap"
    write_recording(path)
    return path


def test_summary(recording):
    out = pg("replay", str(recording))
    assert out.returncode == 0, out.stderr
    text = out.stdout
    assert f"{2 * N + 3} messages, 1.002 s" in text  # the last state, 2 ms after the last command at 1 s
    lines = {line.split()[0]: line.split() for line in text.splitlines() if line.startswith("/")}
    assert lines["/joint_states"][1:3] == ["sensor_msgs/msg/JointState", str(N)]
    assert float(lines["/joint_states"][3]) == pytest.approx(RATE, rel=1e-3)
    assert lines["/forward_position_controller/commands"][1:3] == ["std_msgs/msg/Float64MultiArray", str(N)]
    assert lines["/pg/design_record"][2] == "3"
    # Each state against the newest command: the elbow trails by OFFSET, the others by nothing.
    tracking = [line for line in text.splitlines() if line.startswith("max tracking error")]
    assert len(tracking) == 1 and "/forward_position_controller/commands" in tracking[0]
    # Compared: the states logged from the first to the last command (the last state comes after it).
    assert f"{OFFSET:.4g} rad over {N - 1} states" in tracking[0]


def test_republished_commands_drive_the_sim(recording, tmp_path):
    """Twice as fast: the arm follows the ramp to its end in about half a second."""
    sim = rosproc.start(
        [str(rosproc.node_executable("pg_sim", "sim_ur5_node")), "--ros-args", "-p", f"driver.control_rate:={RATE}"],
        tmp_path / "sim.log",
    )
    try:
        with rosproc.client_node("replay_test") as node:
            states = []
            node.create_subscription(
                JointState, "/joint_states", lambda m: states.append((time.monotonic(), np.array(m.position))), 100
            )
            deadline = time.monotonic() + 30
            while not states:
                assert time.monotonic() < deadline, rosproc.log_text(sim)
                time.sleep(0.05)
            np.testing.assert_allclose(states[-1][1], Q0, atol=1e-9)
            out = pg(
                "replay",
                str(recording),
                "--publish",
                "--rate",
                "2",
                "--topics",
                "/forward_position_controller/commands",
            )
            assert out.returncode == 0, out.stderr
            assert f"published {N} messages on 1 topic(s)" in out.stdout
            elapsed = float(out.stdout.split(" in ")[-1].split(" s")[0])
            assert 0.45 < elapsed < 1.5
            time.sleep(0.5)
            np.testing.assert_allclose(states[-1][1], commands(N - 1), atol=1e-6)
            moving = [t for t, q in states if np.abs(q - Q0).max() > 1e-4 and np.abs(q - commands(N - 1)).max() > 1e-4]
            assert moving and 0.3 < moving[-1] - moving[0] < 1.5  # it moved for about the replay's duration
        assert "refused" not in rosproc.log_text(sim)
    finally:
        rosproc.stop(sim)


def write_viewer_recording(path: Path) -> None:
    """What the layout's other panels show, beside the joint states: a marker array and pick feedback."""
    enc_js, enc_markers = encoder("sensor_msgs/msg/JointState"), encoder("visualization_msgs/msg/MarkerArray")
    feedback_type = "pg_msgs/action/ExecutePick_FeedbackMessage"
    # mcap_ros2's encoder refuses the generated name; the text is the same under another.
    enc_feedback = serialize_dynamic("pg_msgs/ExecutePickFeedbackMessage", message_definition(feedback_type))
    with BagWriter(path) as bag:
        bag.add_topic("/joint_states", "sensor_msgs/msg/JointState")
        bag.add_topic(MARKERS, "visualization_msgs/msg/MarkerArray")
        bag.add_topic(FEEDBACK, feedback_type)
        for k in range(3):
            state = {"header": {}, "name": list(JOINT_NAMES), "position": Q0.tolist(), "velocity": [], "effort": []}
            bag.write("/joint_states", enc_js(state), T0 + k * 8_000_000)
        bag.write(MARKERS, enc_markers({"markers": []}), T0 + 1000)
        message = {
            "goal_id": {"uuid": list(range(16))},
            "feedback": {"phase": "insert", "progress": 0.5, "elapsed": 1.0},
        }
        bag.write(FEEDBACK, enc_feedback["pg_msgs/ExecutePickFeedbackMessage"](message), T0 + 2000)


def _layout_topics(layout: dict) -> dict[str, set[str]]:
    """The topics each panel of a Foxglove layout reads (plot series, raw-message path, 3D topics)."""
    out = {}
    for panel_id, config in layout["configById"].items():
        if panel_id.startswith("Plot!"):
            out[panel_id] = {path["value"].split(".", 1)[0] for path in config["paths"]}
        elif panel_id.startswith("RawMessages!"):
            out[panel_id] = {config["topicPath"].split(".", 1)[0]}
        elif panel_id.startswith("3D!"):
            out[panel_id] = set(config["topics"])
    return out


def _mosaic_panels(tree) -> list[str]:
    return [tree] if isinstance(tree, str) else _mosaic_panels(tree["first"]) + _mosaic_panels(tree["second"])


def _check_layout(layout: dict, recorded: set[str]) -> None:
    """Every panel reads only recorded topics and reads at least one (the 3D panel may show the robot
    alone); the mosaic places exactly the configured panels; the robot's URDF and its meshes exist."""
    for panel_id, topics in _layout_topics(layout).items():
        assert topics <= recorded, (panel_id, topics - recorded)
        assert topics or panel_id.startswith("3D!"), panel_id
    assert sorted(_mosaic_panels(layout["layout"])) == sorted(layout["configById"])
    robot = layout["configById"]["3D!pg"]["layers"]["robot"]
    assert robot["layerId"] == "foxglove.Urdf" and robot["sourceType"] == "filePath"
    urdf = ElementTree.parse(robot["filePath"]).getroot()
    meshes = [m.get("filename") for m in urdf.iter("mesh")]
    assert meshes and all(m.startswith("file://") for m in meshes), meshes[:3]
    assert all(Path(unquote(urlparse(m).path)).is_file() for m in meshes)
    assert {j.get("name") for j in urdf.iter("joint") if j.get("type") == "revolute"} == set(JOINT_NAMES)


def test_layout_of_a_recording_without_markers(recording, tmp_path):
    """Joint states, streamed commands and the design record: their plots and raw view; no pick-progress
    plot (no feedback recorded); the 3D panel has the joint states for the robot, no markers."""
    folder = tmp_path / "plain"
    folder.mkdir()
    rec = shutil.copy(recording, folder / "run.mcap")
    out = pg("replay", str(rec), "--layout", env={"PG_CACHE_DIR": str(tmp_path / "cache")})
    assert out.returncode == 0, out.stderr
    path = folder / "run.foxglove-layout.json"
    assert f"wrote the Foxglove layout {path}" in out.stdout and "note:" not in out.stdout
    layout = json.loads(path.read_text())
    recorded = set(summarize(rec).topics)
    _check_layout(layout, recorded)
    panels = _layout_topics(layout)
    assert set(panels) == {"3D!pg", "Plot!joints", "Plot!commands", "RawMessages!record"}
    assert panels["3D!pg"] == {"/joint_states"}
    joints = [p["value"] for p in layout["configById"]["Plot!joints"]["paths"]]
    assert joints == [f"/joint_states.position[{k}]" for k in range(6)]
    commands = [p["value"] for p in layout["configById"]["Plot!commands"]["paths"]]
    assert commands == [f"/forward_position_controller/commands.data[{k}]" for k in range(6)]
    assert (tmp_path / "cache" / "viewer" / "ur5.urdf").is_file()


def test_layout_of_a_design_record_shows_markers_and_progress(tmp_path):
    """A recording with markers and pick feedback, in a design record's folder: every panel of the shipped
    layout, and the folder still one ./pg design may replace (the layout of its recording is the record's)."""
    folder = tmp_path / "record"
    folder.mkdir()
    rec = folder / "run.mcap"
    write_viewer_recording(rec)
    (folder / "design.json").write_text(json.dumps({"schema_version": 1, "files": {"run.mcap": ""}}))
    out = pg("replay", str(rec), "--layout", env={"PG_CACHE_DIR": str(tmp_path / "cache")})
    assert out.returncode == 0, out.stderr
    assert "note:" not in out.stdout and foreign_entries(folder) == []
    layout = json.loads((folder / "run.foxglove-layout.json").read_text())
    _check_layout(layout, set(summarize(rec).topics))
    panels = _layout_topics(layout)
    assert set(panels) == {"3D!pg", "Plot!joints", "Plot!pick"}
    assert panels["3D!pg"] == {MARKERS, "/joint_states"} and panels["Plot!pick"] == {FEEDBACK}
    assert layout["configById"]["3D!pg"]["followTf"] == "base_link"
    # The template itself references every topic its panels can show; the recording above drops none of
    # the 3D panel's.
    template = json.loads((CONFIG / "foxglove-layout.json").read_text())
    assert MARKERS in template["configById"]["3D!pg"]["topics"]


def test_layout_to_a_chosen_path(recording, tmp_path):
    target = tmp_path / "views" / "mine.json"
    target.parent.mkdir()
    out = pg("replay", str(recording), "--layout", str(target), env={"PG_CACHE_DIR": str(tmp_path / "cache")})
    assert out.returncode == 0, out.stderr
    assert json.loads(target.read_text())["configById"]
    assert not recording.with_name("run.foxglove-layout.json").exists()


def test_rviz_config_shows_the_markers_and_the_robot():
    config = yaml.safe_load((CONFIG / "pg.rviz").read_text())
    manager = config["Visualization Manager"]
    assert manager["Global Options"]["Fixed Frame"] == "base_link"
    displays = {d["Class"]: d for d in manager["Displays"]}
    markers = displays["rviz_default_plugins/MarkerArray"]
    assert markers["Topic"]["Value"] == MARKERS and markers["Enabled"]
    robot = displays["rviz_default_plugins/RobotModel"]
    assert robot["Description Source"] == "Topic" and robot["Description Topic"]["Value"] == "/robot_description"
    assert robot["Description Topic"]["Durability Policy"] == "Transient Local"  # robot_state_publisher latches it


def _part_of(recording: Path, tmp: Path) -> Path:
    part = tmp / "cut.mcap.part"
    data = recording.read_bytes()
    part.write_bytes(data[: len(data) // 2])
    return part


BAD = {
    "missing file": (lambda rec, tmp: ["replay", str(tmp / "nope.mcap")], "no such file"),
    "not an mcap": (lambda rec, tmp: ["replay", str(_text(tmp))], "not an MCAP file"),
    "a .part file to publish": (lambda rec, tmp: ["replay", str(_part_of(rec, tmp)), "--publish"], "--recover"),
    "truncated": (lambda rec, tmp: ["replay", str(_truncated(rec, tmp))], "incomplete"),
    "unknown topic": (lambda rec, tmp: ["replay", str(rec), "--publish", "--topics", "/nope"], "/nope not in"),
    "recover a missing file": (
        lambda rec, tmp: ["replay", "--recover", str(tmp / "x.part"), str(tmp / "y")],
        "no such",
    ),
}


def _text(tmp: Path) -> Path:
    path = tmp / "notes.mcap"
    path.write_text("not a recording\n")
    return path


def _truncated(recording: Path, tmp: Path) -> Path:
    path = tmp / "truncated.mcap"
    data = recording.read_bytes()
    path.write_bytes(data[: len(data) - 100])
    return path


@pytest.mark.parametrize("case", list(BAD))
def test_bad_input_is_one_line_and_an_exit_code(recording, tmp_path, case):
    make, needle = BAD[case]
    out = pg(*make(recording, tmp_path))
    assert out.returncode == 2, (out.stdout, out.stderr)
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("pg replay: "), out.stderr
    assert needle in lines[0]
    assert "Traceback" not in out.stderr + out.stdout


def test_an_unfinished_recording_is_summarized_from_what_it_holds(recording, tmp_path):
    part = _part_of(recording, tmp_path)
    before = part.read_bytes()
    out = pg("replay", str(part))
    assert out.returncode == 0, out.stderr
    assert "is unfinished" in out.stdout and "recovered" in out.stdout and "/joint_states" in out.stdout
    assert part.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == [part.name]


def test_recover_then_replay(recording, tmp_path):
    part = _part_of(recording, tmp_path)
    fixed = tmp_path / "fixed.mcap"
    out = pg("replay", "--recover", str(part), str(fixed))
    assert out.returncode == 0, out.stderr
    assert "recovered" in out.stdout and "ended mid-record" in out.stdout
    summary = pg("replay", str(fixed))
    assert summary.returncode == 0, summary.stderr
    assert "/joint_states" in summary.stdout
