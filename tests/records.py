"""A design record for tests that need one on disk without running a design."""

from __future__ import annotations

from pg_core.robot import JOINT_NAMES


def minimal_record() -> dict:
    """The smallest record the schema accepts, as a design that failed at once writes it."""
    return {
        "success": False,
        "error": {"code": 20, "name": "NO_STABLE_CANDIDATE", "message": "none"},
        "object": {"mesh": "object.stl", "units": "m", "pose_in_base": [0.1, 0.6, 0.0, 0, 0, 0, 1.0]},
        "robot": {
            "urdf": "ur5_robot.urdf",
            "base_frame": "base_link",
            "flange_frame": "tool0",
            "joint_names": JOINT_NAMES,
        },
        "parameters": {"grasp": {"mu": 0.5}, "traj": {"floor_clearance": 0.05}},
        "timing": {"total_s": 0.0},
    }


def object_away_record(folder, object_xy: tuple[float, float] = (-0.5, -0.5)) -> None:
    """A design record folder a simulated arm can load as its twin's scene: a 4 cm cube on the floor at
    ``object_xy`` (m, base frame; by default behind the robot, where no pick goes), a 2 cm cube as the
    gripper body and a 1 cm pad on the flange, and a trajectory of two samples at the arm's default start."""
    import json
    from pathlib import Path

    import trimesh

    from pg_core.params import DriverParams

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    record = minimal_record()
    record["object"]["pose_in_base"] = [object_xy[0], object_xy[1], 0.0, 0, 0, 0, 1.0]
    record["gripper"] = {"mesh": "gripper.stl", "pads": "gripper_pads.stl", "voxel_mm": 2.0}
    record["parameters"]["topopt"] = {"object_mass": 0.1}
    (folder / "design.json").write_text(json.dumps(record))
    cube = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    cube.apply_translation((0.0, 0.0, 0.02))
    cube.export(folder / "object.stl")
    body = trimesh.creation.box(extents=(20.0, 20.0, 20.0))  # millimetres, tool0 frame
    body.apply_translation((0.0, 0.0, 10.0))
    body.export(folder / "gripper.stl")
    pad = trimesh.creation.box(extents=(10.0, 10.0, 4.0))
    pad.apply_translation((0.0, 0.0, 22.0))
    pad.export(folder / "gripper_pads.stl")
    start = DriverParams().sim_initial_joints
    header = "time,phase," + ",".join(f"{name}_position" for name in JOINT_NAMES)
    rows = [f"{t},{phase}," + ",".join(str(v) for v in start) for t, phase in ((0.0, "approach"), (0.1, "lift"))]
    (folder / "trajectory.csv").write_text("\n".join([header, *rows]) + "\n")
