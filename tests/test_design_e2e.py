"""End to end through the real node graph: ``./pg design`` starts the supervisor and every node as its own
process, and writes a complete, verified design record; an object that cannot be gripped ends with its
specific reason and exit code (no hang, no traceback)."""

from __future__ import annotations

import json
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pytest
import rosproc
import trimesh
from decoded import channel_types, read_with_mcap_ros2, read_with_rosbags

from pg_core.record import read_record
from pg_core.transforms import pose_to_matrix, transform_points

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]
# Even smaller than --quick, to keep the suite's time: coarse voxels and few SIMP iterations.
FASTER = ["--set", "topopt.voxel=0.004", "--set", "topopt.iterations=12", "--set", "traj.max_time=90.0"]
NO_PHYSICS = ["--set", "sim.trials=0"]  # for the runs whose point is elsewhere: the pallet's run has the physics


def pg(*args: str, timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(ROOT / "pg"), *args], capture_output=True, text=True, timeout=timeout, env=dict(os.environ)
    )


@pytest.fixture(autouse=True)
def domain():
    rosproc.isolate_domain()


# A grasp of the pallet (two contacts under its deck, one under its top board), mm in the mesh's frame.
PALLET_CONTACTS_MM = np.array([[-14.5316, -27.1462, 35.0], [26.7186, -30.2614, 35.0], [11.2077, -33.9229, 50.0]])


def test_design_and_execute_the_pallet_given_in_millimetres_with_its_contacts(tmp_path):
    mesh_mm = tmp_path / "pallet_mm.stl"
    trimesh.load(ROOT / "bench/objects/pallet.stl").apply_scale(1000.0).export(mesh_mm)
    contacts = tmp_path / "contacts.txt"
    contacts.write_text("\n".join(" ".join(map(str, point)) for point in PALLET_CONTACTS_MM))
    out = tmp_path / "pallet"
    run = pg(
        "design", str(mesh_mm), "--units", "mm", "--contacts", str(contacts), "--quick", "--execute", "--out",
        str(out), *FASTER,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-5000:]
    assert "Traceback" not in run.stderr
    rec = read_record(out)
    assert rec["success"] is True and rec["error"]["code"] == 0
    assert rec["object"]["units"] == "mm"
    # The grasp is the one given, converted to metres and placed with the object.
    assert rec["grasp"]["given"] is True and rec["counts"]["candidates"] == 1
    assert "grasp: the contacts given (--contacts)" in run.stdout + run.stderr
    placed = transform_points(pose_to_matrix(rec["object"]["pose_in_base"]), PALLET_CONTACTS_MM / 1000.0)
    np.testing.assert_allclose([c["position"] for c in rec["grasp"]["contacts"]], placed, atol=1e-6)
    obj = trimesh.load(out / "object.stl")
    assert 0.11 < obj.extents.max() < 0.13  # converted: the record's object is in metres
    assert all(c["passed"] for c in rec["verification"].values()), rec["verification"]
    # The physics stage ran over the graph: --quick's one trial, the object placed as designed, came up.
    assert rec["physics"]["pickups"] == 1 and rec["physics"]["trials"][0]["success"] is True, rec["physics"]
    for name in (
        "object.stl",
        "gripper.stl",
        "gripper_pads.stl",
        "gripper.3mf",
        "trajectory.csv",
        "run.mcap",
        "report.html",
    ):
        assert (out / name).is_file(), name
    assert b"millimetres" in (out / "gripper.stl").read_bytes()[:80]  # the header says so
    gripper = trimesh.load(out / "gripper.stl")
    assert gripper.is_watertight and 20 < gripper.extents.max() < 300  # millimetres
    assert rec["parameters"]["grasp"]["mu"] == 0.5 and rec["parameters"]["traj"]["floor_clearance"] == 0.05
    replay = pg("replay", str(out / "run.mcap"), timeout=120)
    assert replay.returncode == 0, replay.stderr
    assert "/joint_states" in replay.stdout and "/pg/design_record" in replay.stdout
    assert "/pg/object_pose" in replay.stdout
    # Every message of every channel of the real run decodes with both standard readers.
    counts = {topic: count for topic, (_, count) in channel_types(out / "run.mcap").items()}
    assert "/design_gripper/_action/feedback" in counts and "/driver/execute_pick/_action/feedback" in counts
    for read in (read_with_rosbags, read_with_mcap_ros2):
        decoded = read(out / "run.mcap")
        assert {topic: len(messages) for topic, messages in decoded.items()} == {t: c for t, c in counts.items() if c}
    # The simulated arm carried the object's twin: the pick says it came up, and the recording shows it rise
    # by about the lift (0.1 m by default) above where it stood.
    lift = rec["verification"]["object_lift"]
    assert lift["passed"] and lift["value"] > 0.05, lift
    heights = [message.pose.position.z for message in decoded["/pg/object_pose"]]
    assert len(heights) > 50 and abs(heights[0] - rec["object"]["pose_in_base"][2]) < 0.005
    assert max(heights) - heights[0] > 0.09
    rose = re.search(r"object \(/pg/object_pose\): (\d+) poses, .*highest ([0-9.]+) m", replay.stdout)
    assert rose and int(rose.group(1)) == len(heights), replay.stdout
    assert float(rose.group(2)) == pytest.approx(max(heights), abs=1e-4)


def test_an_upright_cylinder_cannot_be_gripped(tmp_path):
    mesh = tmp_path / "cylinder_mm.stl"
    cyl = trimesh.creation.cylinder(radius=30.0, height=80.0, sections=48)  # millimetres, standing on its base
    cyl.export(mesh)
    out = tmp_path / "cyl"
    run = pg("design", str(mesh), "--units", "mm", "--quick", "--out", str(out), timeout=600)
    assert run.returncode == 1, run.stdout + run.stderr
    assert "NO_STABLE_CANDIDATE" in run.stderr and "Traceback" not in run.stderr
    rec = json.loads((out / "design.json").read_text())
    assert rec["success"] is False and rec["error"]["name"] == "NO_STABLE_CANDIDATE"
    assert rec["object"]["units"] == "mm" and rec["error"]["stage"] == "candidates"


def test_a_design_past_its_timeout_is_cancelled_and_still_recorded(tmp_path):
    out = tmp_path / "late"
    run = pg("design", str(ROOT / "bench/objects/pallet.stl"), "--quick", "--timeout", "15", "--out", str(out))
    assert run.returncode == 124, run.stdout[-2000:] + run.stderr[-3000:]
    assert "gave up after 15 s" in run.stderr and "Traceback" not in run.stderr
    rec = json.loads((out / "design.json").read_text())
    assert rec["success"] is False and rec["error"]["name"] == "CANCELED"


def low_table(path: Path, underside: float) -> None:
    """An 8 × 3 cm bar, 1.5 cm thick, on a 2 cm wide stem, its underside ``underside`` (m) above the floor:
    the only surface that can carry it is too low for the default floors."""
    bar = trimesh.creation.box(bounds=[(-0.04, -0.015, underside), (0.04, 0.015, underside + 0.015)])
    stem = trimesh.creation.box(bounds=[(-0.01, -0.015, 0.0), (0.01, 0.015, underside + 0.001)])
    trimesh.boolean.union([bar, stem], engine="manifold").export(path)


def test_a_part_held_only_near_the_floor_is_designed_at_lower_floors_and_says_so(tmp_path):
    """A table whose bar is 9 mm up: the defaults find no stable GC, the run finds the floors its hold
    needs, designs at them and records the change; a bar 6 mm up is too low for any finger, and the error
    says how high a hold must be."""
    low_table(tmp_path / "table9.stl", 0.009)
    out = tmp_path / "table9"
    run = pg("design", str(tmp_path / "table9.stl"), "--quick", "--out", str(out), *FASTER, *NO_PHYSICS, timeout=900)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-3000:]
    assert "adjusted (candidates): grasp.contact_floor_clearance 0.01 → 0.001" in run.stdout
    rec = read_record(out)
    (adjustment,) = rec["adjustments"]
    assert "9.0 mm above the floor" in adjustment["reason"] and adjustment["first_error"]
    changed = {change["parameter"]: change["to"] for change in adjustment["changes"]}
    assert rec["parameters"]["grasp"]["contact_floor_clearance"] == changed["grasp.contact_floor_clearance"]
    assert rec["parameters"]["traj"]["skeleton_floor_clearance"] == changed["traj.skeleton_floor_clearance"] < 0.0075
    contacts = np.array([contact["position"] for contact in rec["grasp"]["contacts"]])
    assert np.isclose(contacts[:, 2], 0.009, atol=1e-6).any()  # held by the bar's underside
    low_table(tmp_path / "table6.stl", 0.006)
    run = pg("design", str(tmp_path / "table6.stl"), "--quick", "--out", str(tmp_path / "table6"), timeout=600)
    assert run.returncode == 1 and "NO_STABLE_CANDIDATE" in run.stderr
    assert "a finger needs a hold at least 8.2 mm up" in run.stderr
    assert read_record(tmp_path / "table6")["adjustments"] == []
