"""Rigid transforms as 4×4 homogeneous matrices; poses as ``[x, y, z, qx, qy, qz, qw]`` (metres, ROS order)."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation


def pose_to_matrix(pose: np.ndarray | list[float]) -> np.ndarray:
    """``[x, y, z, qx, qy, qz, qw]`` → 4×4. The quaternion must have a non-zero norm (it is normalised)."""
    pose = np.asarray(pose, dtype=float)
    if pose.shape != (7,) or not np.all(np.isfinite(pose)):
        raise ValueError(f"a pose is 7 finite numbers [x y z qx qy qz qw], got {pose.tolist()}")
    q = pose[3:]
    if np.linalg.norm(q) < 1e-9:
        raise ValueError("the pose's quaternion has zero length")
    out = np.eye(4)
    out[:3, :3] = Rotation.from_quat(q / np.linalg.norm(q)).as_matrix()
    out[:3, 3] = pose[:3]
    return out


def matrix_to_pose(t: np.ndarray) -> list[float]:
    """4×4 → ``[x, y, z, qx, qy, qz, qw]`` with qw ≥ 0."""
    q = Rotation.from_matrix(t[:3, :3]).as_quat()
    if q[3] < 0:
        q = -q
    return [*map(float, t[:3, 3]), *map(float, q)]


def xyzrpy_to_matrix(xyz: np.ndarray | list[float], rpy: np.ndarray | list[float]) -> np.ndarray:
    """Translation + roll/pitch/yaw (radians, fixed axes x then y then z, as in URDF) → 4×4."""
    out = np.eye(4)
    out[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    out[:3, 3] = xyz
    return out


def transform_points(t: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Apply 4×4 ``t`` to (..., 3) points."""
    return points @ t[:3, :3].T + t[:3, 3]


def transform_points_batch(ts: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(N, K, 3): the K points (K, 3) under each of the N 4×4 transforms ``ts`` (N, 4, 4)."""
    return np.einsum("nij,kj->nki", ts[:, :3, :3], points) + ts[:, None, :3, 3]


def transform_vectors(t: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Rotate (..., 3) direction vectors by ``t``."""
    return vectors @ t[:3, :3].T


def invert(t: np.ndarray) -> np.ndarray:
    """Inverse of a rigid 4×4 transform."""
    out = np.eye(4)
    out[:3, :3] = t[:3, :3].T
    out[:3, 3] = -t[:3, :3].T @ t[:3, 3]
    return out
