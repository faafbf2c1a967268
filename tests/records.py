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
