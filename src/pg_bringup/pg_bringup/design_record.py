"""Assemble the design record (design.json and its files) from the stages' outputs (plain values).

The orchestrator calls :func:`build_record` once at the end of a run, successful or not, then
:func:`pg_core.record.write_record` writes it atomically and :func:`pg_bringup.report.write_report`
renders ``report.html`` beside it.
"""

from __future__ import annotations

import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from pg_core.errors import ErrorCode
from pg_core.params import Params
from pg_core.robot import BASE_FRAME, FLANGE_FRAME, JOINT_NAMES, default_robot
from pg_core.scene import Scene
from pg_core.transforms import matrix_to_pose
from pg_topopt import robot_description

FILE_NOTES = {
    "object.stl": "the object in its own frame, metres",
    "gripper.stl": "the gripper body, tool0 frame, millimetres",
    "gripper_pads.stl": "contact pads for a high-friction material, tool0 frame, millimetres",
    "gripper.3mf": "body + pads as two objects, millimetres",
    "gripper.urdf": "the gripper as a robot description: tool0 → gripper (mass, inertia) → gripper_tcp at the grasp",
    "gripper.urdf.xacro": "xacro macro passive_gripper(prefix, parent) that mounts the gripper on a UR tool0",
    "trajectory.csv": "the timed pick (approach, insert, lift, retreat) at the control rate",
    "run.mcap": "the ROS 2 recording of the run (rosbag2-compatible MCAP)",
}


@dataclass
class RunOutcome:
    """What a design run produced; missing stages stay None."""

    scene: Scene | None = None
    params: Params = field(default_factory=Params)
    error_code: int = ErrorCode.OK
    error_message: str = ""
    error_stage: str = ""
    candidate: dict[str, Any] | None = None  # contacts, normals, forces (3×3 base frame), wrench, finger_length, rank
    keyframes: np.ndarray | None = None
    skeleton: np.ndarray | None = None
    gripper: dict[str, Any] | None = None  # mass_kg, volume_m3, voxel_m, bbox_min/max (m), paths
    topology: dict[str, Any] | None = None  # the last topology run's grid and cost (see the schema)
    verification: dict[str, dict] = field(default_factory=dict)
    physics: dict[str, Any] | None = None  # pg_sim.physics.protocol.PhysicsResult.to_record()
    timing: dict[str, float] = field(default_factory=dict)
    counts: dict[str, int] = field(default_factory=dict)
    trajectory_jobs: list[dict[str, Any]] = field(default_factory=list)  # rank, worker, host, seconds, outcome
    adjustments: list[dict[str, Any]] = field(default_factory=list)  # parameters the run changed on its own
    history: dict[str, list] = field(default_factory=dict)
    trajectory_csv: Path | None = None
    trajectory_start: str = ""  # where trajectory.csv starts: /joint_states (the arm's state) or a parameter
    mcap_path: Path | None = None
    source: str = ""

    @property
    def success(self) -> bool:
        return (
            self.error_code == ErrorCode.OK
            and self.gripper is not None
            and bool(self.verification)
            and all(c["passed"] for c in self.verification.values())
        )


def build_record(run: RunOutcome) -> tuple[dict[str, Any], dict[str, bytes | Path]]:
    """The design.json dict and the files (name → bytes or a path to copy) of a run."""
    files: dict[str, bytes | Path] = {}
    code = ErrorCode(run.error_code)
    if code == ErrorCode.OK and not run.success:
        failed = [k for k, c in run.verification.items() if not c["passed"]]
        code, run.error_stage = ErrorCode.VERIFICATION_FAILED, "verification"
        run.error_message = "verification failed: " + ", ".join(failed) if failed else "no gripper was produced"
    robot = default_robot()
    record: dict[str, Any] = {
        "success": run.success,
        "error": {"code": int(code), "name": code.name, "message": run.error_message, "stage": run.error_stage},
        "robot": {
            "urdf": str(robot.urdf),
            "base_frame": BASE_FRAME,
            "flange_frame": FLANGE_FRAME,
            "joint_names": list(JOINT_NAMES),
        },
        "parameters": run.params.to_dict(),
        "timing": {**run.timing, "total_s": float(run.timing.get("total_s", sum(run.timing.values())))},
        "counts": run.counts,
        "trajectory_jobs": run.trajectory_jobs,
        "adjustments": run.adjustments,
        "history": run.history,
        "files": {},
    }
    if run.scene is not None:
        buf = io.BytesIO()
        run.scene.mesh_object.export(buf, file_type="stl")
        files["object.stl"] = buf.getvalue()
        record["object"] = {
            "mesh": "object.stl",
            "source": run.source or run.scene.source,
            "units": run.scene.units,
            "pose_in_base": matrix_to_pose(run.scene.T_base_object),
            "repairs": list(run.scene.repairs),
        }
    else:
        record["object"] = {
            "mesh": "object.stl",
            "source": run.source,
            "units": "m",
            "pose_in_base": [0, 0, 0, 0, 0, 0, 1],
        }
    if run.candidate is not None:
        c = run.candidate
        record["grasp"] = {
            "contacts": [
                {"position": c["contacts"][i], "normal": c["normals"][i], "force": c["forces"][i]} for i in range(3)
            ],
            "partial_min_wrench": c["partial_min_wrench"],
            "finger_length": c["finger_length"],
            "rank": c["rank"],
            "given": run.scene is not None and run.scene.contacts_object is not None,
        }
    if run.keyframes is not None:
        record["keyframes"] = np.asarray(run.keyframes)
    if run.skeleton is not None:
        record["skeleton"] = np.asarray(run.skeleton)
    if run.topology is not None:
        record["topology"] = run.topology
    if run.gripper is not None:
        g = run.gripper
        record["gripper"] = {
            "mesh": "gripper.stl",
            "pads": "gripper_pads.stl",
            "threemf": "gripper.3mf",
            "mesh_units": "mm",
            "frame": FLANGE_FRAME,
            "mass_g": g["mass_kg"] * 1000.0,
            "volume_cm3": g["volume_m3"] * 1e6,
            "voxel_mm": g["voxel_m"] * 1000.0,
            "bbox_mm": [np.asarray(g["bbox_min"]) * 1000.0, np.asarray(g["bbox_max"]) * 1000.0],
        }
        for name, key in (("gripper.stl", "stl"), ("gripper_pads.stl", "pads"), ("gripper.3mf", "threemf")):
            if g.get(key) and Path(g[key]).is_file():
                files[name] = Path(g[key])
        described = _robot_description(run, has_pads="gripper_pads.stl" in files)
        if described is not None:
            record["gripper"].update(described[0])
            files.update(described[1])
    if run.verification:
        record["verification"] = run.verification
    if run.physics is not None:
        record["physics"] = run.physics
    if run.trajectory_csv is not None and Path(run.trajectory_csv).is_file():
        files["trajectory.csv"] = Path(run.trajectory_csv)
        record["trajectory_start"] = run.trajectory_start
    if run.mcap_path is not None and Path(run.mcap_path).is_file():
        files["run.mcap"] = Path(run.mcap_path)
    record["files"] = {name: FILE_NOTES.get(name, "") for name in files}
    record["files"]["report.html"] = "the human-readable report of this record"
    return record, files


def _robot_description(run: RunOutcome, has_pads: bool) -> tuple[dict[str, Any], dict[str, bytes]] | None:
    """gripper.urdf and gripper.urdf.xacro (the held object on the TCP: commented out, or the macro's
    ``attach_object``) and the fields they add to ``record["gripper"]`` (tool0 frame, metres, kg).

    None without a grasp, a scene or a written gripper.stl, or when that body encloses no volume (no mass
    or inertia to state): the record then has no robot description rather than a wrong one."""
    stl = (run.gripper or {}).get("stl")
    if run.scene is None or run.candidate is None or not stl or not Path(stl).is_file():
        return None
    try:
        body = robot_description.read_stl_mm(stl)
        T_flange_tcp = robot_description.grasp_tcp(np.asarray(run.candidate["contacts"]), run.scene.T_base_flange)
        obj = robot_description.held_object(
            run.scene.mesh_object,
            run.params.topopt.object_mass,
            run.scene.T_base_object,
            run.scene.T_base_flange,
            T_flange_tcp,
        )
        pads = robot_description.MeshFile("gripper_pads.stl", robot_description.MILLIMETRE) if has_pads else None
        desc = robot_description.describe_gripper(
            body, T_flange_tcp, run.params.topopt.density, pads_file=pads, obj=obj
        )
    except (OSError, ValueError):
        return None
    fields = {
        "urdf": "gripper.urdf",
        "xacro": "gripper.urdf.xacro",
        "tcp_in_tool0": matrix_to_pose(desc.T_flange_tcp),
        "com_m": desc.inertial.com,
        "inertia_kg_m2": desc.inertial.inertia,
    }
    files = {
        "gripper.urdf": robot_description.gripper_urdf(desc).encode(),
        "gripper.urdf.xacro": robot_description.gripper_xacro(desc).encode(),
    }
    return fields, files
