"""The object of one design, free in MuJoCo beside the printed gripper on a moving flange: the simulated arm's
digital twin of the part it picks.

The scene is that of the physics check (:func:`pg_sim.physics.design.design_scene`): the object placed as
designed on the floor, the gripper fixed to the flange. Whoever moves the arm hands the twin the flange pose
(4×4, robot base frame, metres) at successive times (s, on any clock that only moves forward); the twin
integrates the object up to each time, the flange interpolated between the poses it was given (positions
linearly, rotations by slerp), and tells where the object is. Nothing is read from disk after
construction.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from pg_core.params import SimParams
from pg_sim.physics.design import Design, design_scene
from pg_sim.physics.protocol import REST_TIME, hold
from pg_sim.physics.scene import SceneSpec, Simulation

MAX_STEP_GAP = 1.0  # s: a longer gap between two poses is integrated as this much (the arm was not driven)


def interpolated_poses(pose_a: np.ndarray, pose_b: np.ndarray, fractions: np.ndarray) -> np.ndarray:
    """The poses (K, 4, 4) ``fractions`` (K,) of the way from ``pose_a`` to ``pose_b`` (4×4 each): positions
    linearly, the rotation about the one axis that turns ``pose_a`` into ``pose_b`` (slerp)."""
    fractions = np.asarray(fractions, dtype=float).reshape(-1)
    turn = Rotation.from_matrix(pose_a[:3, :3].T @ pose_b[:3, :3]).as_rotvec()
    poses = np.tile(np.eye(4), (len(fractions), 1, 1))
    poses[:, :3, :3] = pose_a[:3, :3] @ Rotation.from_rotvec(fractions[:, None] * turn).as_matrix()
    poses[:, :3, 3] = (1.0 - fractions)[:, None] * pose_a[:3, 3] + fractions[:, None] * pose_b[:3, 3]
    return poses


class ObjectTwin:
    """The object of ``design`` at rest where it was designed to stand, the gripper on a flange at
    ``flange_pose`` (4×4, base frame) at time ``start_time`` (s). ``spec`` replaces the design's scene (as in
    :class:`pg_sim.physics.protocol.PickupRun`)."""

    def __init__(
        self,
        design: Design,
        flange_pose: np.ndarray,
        start_time: float,
        params: SimParams | None = None,
        spec: SceneSpec | None = None,
    ) -> None:
        self.params = params or SimParams()
        self.sim = Simulation(spec if spec is not None else design_scene(design, self.params))
        self.com = np.asarray(self.sim.spec.free.com, dtype=float)
        self.sim.place_object(design.object_pose)
        self._flange = np.asarray(flange_pose, dtype=float)
        hold(self.sim, self._flange, REST_TIME)  # the object settles on the floor, as before a pickup trial
        self._time = float(start_time)
        self.rest_com = self.com_position()

    @property
    def time(self) -> float:
        """The time (s, the caller's clock) the object has been integrated to."""
        return self._time

    def follow(self, flange_pose: np.ndarray, time: float) -> None:
        """Integrate the object to ``time`` while the flange moves from its last pose to ``flange_pose``.
        A time that does not lie ahead of the last one only moves the flange there (nothing is integrated)."""
        flange_pose = np.asarray(flange_pose, dtype=float)
        gap = min(float(time) - self._time, MAX_STEP_GAP)
        steps = math.floor(gap / self.sim.timestep + 1e-9) if gap > 0 else 0
        if steps:
            poses = interpolated_poses(self._flange, flange_pose, np.arange(steps + 1) / steps)
            for step in range(steps):
                self.sim.drive(poses[step], poses[step + 1])
                self.sim.step()
            self._time += steps * self.sim.timestep
        self._flange = flange_pose

    def object_pose(self) -> np.ndarray:
        """4×4 pose of the object's frame in the base frame."""
        return self.sim.object_pose()

    def com_position(self) -> np.ndarray:
        """The object's centre of mass (m, base frame)."""
        pose = self.sim.object_pose()
        return pose[:3, :3] @ self.com + pose[:3, 3]

    def rise(self) -> float:
        """How far (m) the centre of mass stands above where it rested."""
        return float(self.com_position()[2] - self.rest_com[2])

    def touching(self) -> bool:
        """Whether the object touches the gripper."""
        return self.sim.carrier_contacts() > 0
