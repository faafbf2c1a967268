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
from pg_core.transforms import invert, transform_points

GRAVITY = np.array([0.0, 0.0, -9.81])  # m/s², base frame
# Farthest (m) the object's bounding box may lie from the flange at the grasp pose. The gripper is one printed
# part whose fingers bridge that gap as cantilevers: 0.5 m is already beyond the build volume of common
# printers (0.2-0.35 m a side), and a finger that long in printed plastic bends under the object's weight.
MAX_REACH = 0.5
ROTATION_TOLERANCE = 1e-6  # how far from orthonormal (and the last row from [0 0 0 1]) a pose may be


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
    contacts_object: np.ndarray | None = None  # (3, 3) object frame, m: a grasp given by hand (None: sampled)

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
    contacts: np.ndarray | None = None,
) -> Scene:
    """Place the object (``pose`` = T_base_object, or the default placement) and check the scene: on the floor,
    clear of the arm at the grasp pose and within a gripper's reach of the flange. ``contacts``: a grasp given by
    hand, (3, 3) in the object frame (m), checked by the candidate stage."""
    robot = robot or default_robot()
    if pose is not None:
        pose = checked_pose(pose)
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
    mesh_base = mesh_object.copy().apply_transform(pose)
    check_clear_of_arm(mesh_base, robot, q)
    check_within_reach(mesh_base, t_flange[:3, 3])
    given = None if contacts is None else np.asarray(contacts, dtype=float).copy()
    return Scene(mesh_object, pose, q, t_flange, params.floor_z, units, source, tuple(repairs), given)


def checked_pose(pose: np.ndarray) -> np.ndarray:
    """``pose`` as a float 4×4 when it is a finite rigid transform (a rotation and a translation); PgError
    BAD_POSE otherwise. A scaled or sheared matrix would silently resize the object."""
    t = np.asarray(pose, dtype=float)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise PgError(ErrorCode.BAD_POSE, f"the object's pose must be a finite 4×4 matrix, got {t.tolist()}")
    r = t[:3, :3]
    rigid = np.allclose(r.T @ r, np.eye(3), atol=ROTATION_TOLERANCE) and np.linalg.det(r) > 0
    if not rigid or not np.allclose(t[3], [0.0, 0.0, 0.0, 1.0], atol=ROTATION_TOLERANCE):
        raise PgError(
            ErrorCode.BAD_POSE,
            f"the object's pose is not a rigid transform (rotation and translation only): {np.round(t, 6).tolist()}",
        )
    return t


def check_clear_of_arm(mesh_base: trimesh.Trimesh, robot: UR5, q: np.ndarray) -> None:
    """PgError ARM_COLLISION when the object (base frame, watertight) and a link of the arm at ``q`` hold each
    other's vertices: the object placed in the robot's base or around its wrist. Links whose boxes miss the
    object's are skipped, so this costs nothing for an object in front of the flange; a grazing overlap that
    holds no vertex is left to the trajectory stage's exact check."""
    frames = robot.joint_transforms_batch(q)[0]
    for link in robot.link_meshes:
        t_base_link = np.eye(4) if link.joint < 0 else frames[link.joint]
        in_link, in_object = _shared_vertices(mesh_base, link.mesh, t_base_link)
        if in_link or in_object:
            raise PgError(
                ErrorCode.ARM_COLLISION,
                f"at the grasp pose the object overlaps the UR5's {link.name.removesuffix('_0')} ({in_link} of its "
                f"vertices lie inside the link, {in_object} of the link's inside it): place it in front of the flange",
            )


def _shared_vertices(mesh_base: trimesh.Trimesh, link: trimesh.Trimesh, t_base_link: np.ndarray) -> tuple[int, int]:
    """(object vertices inside the link, link vertices inside the object); (0, 0) when their boxes miss."""
    link_vertices = transform_points(t_base_link, link.vertices)
    lo, hi = link_vertices.min(axis=0), link_vertices.max(axis=0)
    if np.any(lo > mesh_base.bounds[1]) or np.any(hi < mesh_base.bounds[0]):
        return 0, 0
    near = mesh_base.vertices[np.all((mesh_base.vertices >= lo) & (mesh_base.vertices <= hi), axis=1)]
    in_link = int(link.contains(transform_points(invert(t_base_link), near)).sum()) if len(near) else 0
    return in_link, int(mesh_base.contains(link_vertices).sum())


def check_within_reach(mesh_base: trimesh.Trimesh, flange_origin: np.ndarray) -> None:
    """PgError UNREACHABLE_POSE when even the object's bounding box lies more than MAX_REACH from the flange."""
    lo, hi = mesh_base.bounds
    gap = float(np.linalg.norm(flange_origin - np.clip(flange_origin, lo, hi)))
    if gap > MAX_REACH:
        raise PgError(
            ErrorCode.UNREACHABLE_POSE,
            f"the object lies {gap:.3f} m from the flange at the grasp pose, out of a gripper's reach (at most "
            f"{MAX_REACH} m): place it nearer the flange, or give grasp joints (scene.grasp_joints) that reach it",
        )


def rest_pose(mesh_object: trimesh.Trimesh) -> np.ndarray:
    """4×4 rotation (about the centroid, then lowered to z = 0) of the most probable resting pose."""
    transforms, probs = trimesh.poses.compute_stable_poses(mesh_object, n_samples=1, threshold=0.0)
    return np.asarray(transforms[int(np.argmax(probs))])
