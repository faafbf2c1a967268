"""The scene: the object placed in the UR5 base frame, the floor, gravity and the grasp pose.

Frames: ``base_link`` (Z up; the floor is the plane z = ``floor_z``; gravity −Z), the object frame (the
mesh as loaded, metres), ``tool0`` (the flange; +Z out of the flange face). ``T_a_b`` maps b-coordinates
into a-coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from pg_core.errors import ErrorCode, PgError
from pg_core.params import SceneParams
from pg_core.robot import UR5, default_robot, solve_ik
from pg_core.transforms import transform_points

GRAVITY = np.array([0.0, 0.0, -9.81])  # m/s², base frame


@dataclass
class Scene:
    """Everything the stages need about where things are."""

    mesh_object: trimesh.Trimesh  # object frame, metres
    T_base_object: np.ndarray  # 4×4
    q_grasp: np.ndarray  # (6,) rad: the last keyframe
    T_base_flange: np.ndarray  # 4×4 tool0 at q_grasp
    floor_z: float = 0.0
    units: str = "m"  # the unit the mesh file was given in
    source: str = ""  # file name or "inline"
    repairs: tuple[str, ...] = ()  # what loading changed beyond merging and cleaning (e.g. debris dropped)

    @property
    def mesh(self) -> trimesh.Trimesh:
        """The object in the base frame (a new copy on each call: keep it if used often)."""
        return self.mesh_object.copy().apply_transform(self.T_base_object)

    @property
    def ffo(self) -> np.ndarray:
        """Flange frame origin at the grasp pose, base frame, metres."""
        return self.T_base_flange[:3, 3].copy()

    @property
    def up(self) -> np.ndarray:
        return np.array([0.0, 0.0, 1.0])

    @property
    def gravity_dir(self) -> np.ndarray:
        """Unit vector of gravity (−Z of the base frame)."""
        return np.array([0.0, 0.0, -1.0])


def grasp_configuration(params: SceneParams, down: bool = False) -> np.ndarray:
    """The default grasp keyframe: tool axis forward and horizontal, or (``down``) pointing down."""
    return np.array(params.grasp_joints_down if down else params.grasp_joints, dtype=float)


def default_placement(
    mesh_object: trimesh.Trimesh, T_base_flange: np.ndarray, standoff: float, floor_z: float = 0.0
) -> np.ndarray:
    """Translation that puts the object in front of the flange: lowest point on the floor, bounding box
    centred on the flange axis, nearest face ``standoff`` metres ahead along the tool axis.

    The object keeps its orientation (Z up). For a downward tool axis the box is centred under the
    flange and its top lies ``standoff`` below it (the caller moves the flange to suit, see
    :func:`make_scene`).
    """
    lo, hi = mesh_object.bounds
    centre = (lo + hi) / 2
    axis = T_base_flange[:3, 2]
    ffo = T_base_flange[:3, 3]
    t = np.eye(4)
    k = int(np.argmax(np.abs(axis)))
    if k == 2:  # tool axis vertical: object below (or above) the flange
        t[:2, 3] = ffo[:2] - centre[:2]
    else:
        other = 1 - k
        t[other, 3] = ffo[other] - centre[other]
        sign = np.sign(axis[k])
        near = lo[k] if sign > 0 else hi[k]
        t[k, 3] = ffo[k] + sign * standoff - near
    t[2, 3] = floor_z - lo[2]
    return t


def make_scene(
    mesh_object: trimesh.Trimesh,
    params: SceneParams,
    pose: np.ndarray | None = None,
    down: bool = False,
    robot: UR5 | None = None,
    units: str = "m",
    source: str = "",
    repairs: tuple[str, ...] = (),
) -> Scene:
    """Place the object (``pose`` = T_base_object, or the default placement) and check the scene."""
    robot = robot or default_robot()
    q = grasp_configuration(params, down)
    t_flange = robot.fk(q)
    if pose is None:
        if down:
            height = float(mesh_object.bounds[1, 2] - mesh_object.bounds[0, 2])
            target = t_flange.copy()
            target[2, 3] = params.floor_z + height + params.standoff
            x = np.array([t_flange[0, 0], t_flange[1, 0], 0.0])  # keep the heading, make the axis exactly vertical
            x /= np.linalg.norm(x)
            z = np.array([0.0, 0.0, -1.0])
            target[:3, :3] = np.column_stack([x, np.cross(z, x), z])
            try:
                q = solve_ik(robot, target, q)
            except ValueError as exc:
                raise PgError(
                    ErrorCode.UNREACHABLE_POSE, f"no downward grasp pose {target[2, 3]:.3f} m above the floor: {exc}"
                ) from exc
            t_flange = robot.fk(q)
        pose = default_placement(mesh_object, t_flange, params.standoff, params.floor_z)
    pose = np.asarray(pose, dtype=float)
    lowest = float(transform_points(pose, mesh_object.vertices)[:, 2].min())
    if lowest < params.floor_z - 1e-6:
        raise PgError(
            ErrorCode.BELOW_FLOOR,
            f"the object's lowest point is {params.floor_z - lowest:.4f} m below the floor (z = {params.floor_z} m)",
        )
    if not robot.in_limits(q)[0]:
        raise PgError(ErrorCode.UNREACHABLE_POSE, f"grasp joints {np.round(q, 3).tolist()} are outside the UR5 limits")
    return Scene(mesh_object, pose, q, t_flange, params.floor_z, units, source, tuple(repairs))


def rest_pose(mesh_object: trimesh.Trimesh) -> np.ndarray:
    """4×4 rotation (about the centroid, then lowered to z = 0) of the most probable resting pose."""
    transforms, probs = trimesh.poses.compute_stable_poses(mesh_object, n_samples=1, threshold=0.0)
    return np.asarray(transforms[int(np.argmax(probs))])
