"""The whole UR5 against the object and the floor along a trajectory.

The paper keeps only the flange origin above the floor; here every link's collision mesh (the STL files of
``ur_description``, :attr:`pg_core.robot.UR5.link_meshes`) is tested with python-fcl against the object
(the real one, not the offset surface) and the floor (a large thin box under z = ``floor_z``) at a dense
sampling of the joint-space trajectory.

Which pairs are checked: every moving link against the object and the floor, and the fixed base link against
the object only (it stands on the floor by construction). The gripper is not part of the arm: it is what the
optimizer designs, so the object may and will come close to the flange face, but no link mesh reaches past
the flange face (wrist_3's mesh ends at it), so wrist_3 is checked like the others.

Frames: base frame (``base_link``), metres, radians.
"""

from __future__ import annotations

import math
from itertools import pairwise

import fcl
import numpy as np
import trimesh

from pg_core.robot import UR5, default_robot
from pg_core.scene import Scene

SAMPLE_STEP = 0.005  # rad: the largest joint change between two checked configurations
FLOOR_SIZE = 4.0  # m, side of the floor box
FLOOR_THICKNESS = 0.1  # m


def _bvh(mesh: trimesh.Trimesh) -> fcl.BVHModel:
    model = fcl.BVHModel()
    model.beginModel(len(mesh.vertices), len(mesh.faces))
    model.addSubModel(np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int32))
    model.endModel()
    return model


def sample_trajectory(keyframes: np.ndarray, step: float = SAMPLE_STEP) -> np.ndarray:
    """(N, 6) configurations along the piecewise-linear joint path, no joint moving more than ``step`` rad
    between neighbours; the keyframes themselves included."""
    keys = np.asarray(keyframes, dtype=float)
    out = [keys[:1]]
    for a, b in pairwise(keys):
        n = max(1, math.ceil(float(np.max(np.abs(b - a))) / step))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.vstack(out)


def arm_clearance(
    scene: Scene,
    keyframes: np.ndarray,
    robot: UR5 | None = None,
    step: float = SAMPLE_STEP,
    object_mesh: trimesh.Trimesh | None = None,
) -> float:
    """Least distance (m) between the arm's links and the object or the floor along the trajectory;
    0.0 when a link touches or penetrates either."""
    robot = robot or default_robot()
    q = sample_trajectory(keyframes, step)
    frames = robot.joint_transforms_batch(q)  # (N, 7, 4, 4): joint frames 0–5, tool0
    mesh = object_mesh if object_mesh is not None else scene.mesh
    obstacle = fcl.CollisionObject(_bvh(mesh), fcl.Transform())
    floor = fcl.CollisionObject(
        fcl.Box(FLOOR_SIZE, FLOOR_SIZE, FLOOR_THICKNESS),
        fcl.Transform(np.array([0.0, 0.0, scene.floor_z - FLOOR_THICKNESS / 2])),
    )
    best = math.inf
    for link in robot.link_meshes:
        body = fcl.CollisionObject(_bvh(link.mesh), fcl.Transform())
        targets = [obstacle] if link.joint < 0 else [obstacle, floor]
        poses = [np.eye(4)] if link.joint < 0 else frames[:, link.joint]
        for t in poses:
            body.setTransform(fcl.Transform(t[:3, :3], t[:3, 3]))
            for target in targets:
                if fcl.collide(body, target, fcl.CollisionRequest(), fcl.CollisionResult()):
                    return 0.0
                d = fcl.distance(body, target, fcl.DistanceRequest(), fcl.DistanceResult())
                best = min(best, d)
    return float(best)
