"""The UR ROS 2 driver's interfaces as this project uses them: topic names and message conversions, once
for the driver, the simulated arm and the recording's analysis.

Works on rclpy messages and on any object with the same fields (e.g. what an MCAP decoder returns).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from pg_pick.joint_trajectory import TrajectoryPoint

JOINT_STATES_TOPIC = "/joint_states"  # sensor_msgs/JointState, the arm's measured state
TRAJECTORY_TOPIC = "/scaled_joint_trajectory_controller/joint_trajectory"  # trajectory_msgs/JointTrajectory
STREAM_TOPIC = "/forward_position_controller/commands"  # std_msgs/Float64MultiArray, streamed positions
# Not the UR driver's: geometry_msgs/PoseStamped of the picked object (base_link), published by the simulated
# arm while it carries the object's digital twin, heard by the driver to tell whether the object came up.
OBJECT_POSE_TOPIC = "/pg/object_pose"


def seconds(duration: Any) -> float:
    """``builtin_interfaces/Duration`` or ``Time`` → seconds."""
    return float(duration.sec) + float(duration.nanosec) * 1e-9


def stamp_ns(stamp: Any) -> int:
    """``builtin_interfaces/Time`` → integer nanoseconds (0 for the zero stamp, "start at reception")."""
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def set_stamp(stamp: Any, nanoseconds: int) -> None:
    """Write integer nanoseconds into a ``builtin_interfaces/Time`` (the inverse of :func:`stamp_ns`)."""
    stamp.sec, stamp.nanosec = divmod(int(nanoseconds), 1_000_000_000)


def trajectory_points(msg: Any) -> list[TrajectoryPoint]:
    """A JointTrajectory's points as :class:`TrajectoryPoint` (values in the message's joint order)."""
    return [
        TrajectoryPoint(
            list(p.positions), list(p.velocities), list(p.accelerations), list(p.effort), seconds(p.time_from_start)
        )
        for p in msg.points
    ]


def joint_vectors(msg: Any, joint_names: Sequence[str]) -> tuple[np.ndarray, np.ndarray] | None:
    """(positions, velocities) of a JointState in ``joint_names`` order (velocities NaN where absent), or
    None when a joint of ``joint_names`` is missing from the message."""
    index = {name: k for k, name in enumerate(msg.name)}
    if any(name not in index or index[name] >= len(msg.position) for name in joint_names):
        return None
    q = np.array([msg.position[index[name]] for name in joint_names], dtype=float)
    qd = np.array(
        [msg.velocity[index[name]] if index[name] < len(msg.velocity) else np.nan for name in joint_names],
        dtype=float,
    )
    return q, qd
