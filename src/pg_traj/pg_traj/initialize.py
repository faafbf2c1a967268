"""The starting design of the co-optimization (paper, "Initialization"; method-details "Co-optimization").

Skeleton: for each contact, the shortest collision-free curve from the flange origin (FFO) to the finger tip
(:class:`pg_core.freespace.FreeSpace` around the collision surface, floor raised by the skeleton's floor
clearance), then simplified to m joints: its inner vertices are pushed away from the surface (by 1 cm or
half the free room, the authors' rule) and vertices are dropped, preferring those whose removal leaves a
collision-free finger and bends it least, until m remain (midpoints are added when fewer).

Finger tip: the contact lies on the object, hence inside the offset collision surface; the tip is the
contact moved out along its normal onto that surface (the authors end the finger at the nearest point of
the offset surface), so that the finger meets the surface from outside.

Trajectory: keyframe n−1 is the grasp, keyframe 0 the approach — the grasp pose moved back by the mean of
the (FFO − contact) vectors and lifted to the FFO floor clearance if needed — and the keyframes between lie
on the straight line (inverse kinematics of evenly spaced flange positions, same orientation).

Frames: contacts and normals in the base frame; the skeleton comes out in the flange frame (tool0 at the
grasp pose); keyframes in radians.
"""

from __future__ import annotations

import numpy as np
import trimesh

from pg_core.errors import ErrorCode, PgError
from pg_core.freespace import SKELETON_CLEARANCE, SKELETON_VOXEL, FreeSpace
from pg_core.params import TrajParams
from pg_core.robot import UR5, default_robot, solve_ik
from pg_core.scene import Scene
from pg_core.transforms import invert, transform_points
from pg_traj.bvh import first_hit, is_inside
from pg_traj.energy import Design
from pg_traj.path_collision import CollisionWorld, path_collision

TIP_EPS = 1e-5  # m the tip stands off the collision surface
PUSH_MAX = 0.01  # m, largest push of an inner finger vertex away from the surface
FREESPACE_MARGIN = 0.02  # m


def world_to_object(world: CollisionWorld, scene: Scene) -> np.ndarray:
    """4×4 mapping base-frame points into the frame of ``world`` (the object frame)."""
    return invert(scene.T_base_object)


def finger_tips(world: CollisionWorld, scene: Scene, contacts: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """(3, 3) base frame: each contact moved along its outward normal just outside the collision surface."""
    t_ob = world_to_object(world, scene)
    arrays = world.bvh.arrays
    out = np.empty((len(contacts), 3))
    for i, (c, n) in enumerate(zip(np.asarray(contacts, float), np.asarray(normals, float))):
        n = n / np.linalg.norm(n)
        c_o = transform_points(t_ob, c)
        n_o = t_ob[:3, :3] @ n
        # Walk out from inside the margin to the first crossing of the collision surface.
        start = c_o - n_o * 1e-6
        t, tri, _ = first_hit(*arrays, start, n_o)
        if tri < 0 or t > 4 * world.surface.offset + 4 * world.surface.edge_length:
            t = world.surface.offset
        tip_o = start + n_o * (t + TIP_EPS)
        if is_inside(*arrays, tip_o):  # an odd place (a crack): step on until outside
            for _ in range(100):
                tip_o = tip_o + n_o * 0.1 * max(world.surface.offset, 1e-4)
                if not is_inside(*arrays, tip_o):
                    break
        out[i] = transform_points(scene.T_base_object, tip_o)
    return out


def _segment_free(world: CollisionWorld, t_ob: np.ndarray, a: np.ndarray, b: np.ndarray, floor: float) -> bool:
    """True when the base-frame segment a→b neither enters the collision surface nor dips below ``floor``."""
    if min(a[2], b[2]) < floor:
        return False
    inside, wrap = path_collision(world, transform_points(t_ob, np.stack([a, b])))
    return bool(inside[0] == 0.0 and wrap[0] == 0.0)


def _push_out(world: CollisionWorld, mesh_base: trimesh.Trimesh, t_ob: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Move each point (base frame) away from its nearest surface point by min(PUSH_MAX, half the room)."""
    if len(points) == 0:
        return points
    nearest, dist, _ = mesh_base.nearest.on_surface(points)
    out = points.copy()
    arrays = world.bvh.arrays
    for i, (p, q, d) in enumerate(zip(points, nearest, dist)):
        if d < 1e-9:
            continue
        u = (p - q) / d
        u_o = t_ob[:3, :3] @ u
        t, tri, _ = first_hit(*arrays, transform_points(t_ob, p), u_o)
        room = PUSH_MAX if tri < 0 else min(PUSH_MAX, t / 2)
        out[i] = p + u * room
    return out


def _line_distance(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> float:
    ab = b - a
    denom = float(ab @ ab)
    if denom == 0.0:
        return float(np.linalg.norm(p - a))
    return float(np.linalg.norm((p - a) - (p - a) @ ab / denom * ab))


def simplify_finger(world: CollisionWorld, t_ob: np.ndarray, path: np.ndarray, m: int, floor: float) -> np.ndarray:
    """A base-frame polyline from FFO to tip reduced (or refined) to exactly ``m`` vertices."""
    pts = [p for p in path]
    while len(pts) > m:
        best, best_cost, fallback, fallback_cost = -1, np.inf, -1, np.inf
        for j in range(1, len(pts) - 1):
            cost = _line_distance(pts[j - 1], pts[j + 1], pts[j])
            if cost < fallback_cost:
                fallback, fallback_cost = j, cost
            if cost < best_cost and _segment_free(world, t_ob, pts[j - 1], pts[j + 1], floor):
                best, best_cost = j, cost
        pts.pop(best if best >= 0 else fallback)
    while len(pts) < m:
        lengths = [np.linalg.norm(pts[j] - pts[j - 1]) for j in range(1, len(pts))]
        j = int(np.argmax(lengths)) + 1
        pts.insert(j, (pts[j] + pts[j - 1]) / 2)
    return np.array(pts)


def initial_skeleton(
    world: CollisionWorld, scene: Scene, tips: np.ndarray, params: TrajParams, space: FreeSpace | None = None
) -> np.ndarray:
    """(3, m, 3) skeleton in the flange frame at the grasp pose, joint 0 at the FFO, joint m−1 at the tip.

    Raises PgError(NO_TRAJECTORY) when no collision-free curve joins the FFO to a tip.
    """
    t_ob = world_to_object(world, scene)
    mesh_base = world.surface.mesh.apply_transform(scene.T_base_object)
    ffo = scene.ffo
    floor = scene.floor_z + params.skeleton_floor_clearance
    if space is None:
        space = FreeSpace(
            mesh_base, floor, SKELETON_VOXEL, FREESPACE_MARGIN, SKELETON_CLEARANCE, include=np.vstack([ffo, tips])
        )
    field = space.from_source(ffo)
    fingers = []
    for i, tip in enumerate(tips):
        try:
            path = field.path_to(tip)
        except ValueError as exc:
            raise PgError(
                ErrorCode.NO_TRAJECTORY, f"finger {i}: no collision-free curve from the flange to the contact"
            ) from exc
        inner = _push_out(world, mesh_base, t_ob, path[1:-1])
        path = np.vstack([ffo, inner, tip])
        fingers.append(simplify_finger(world, t_ob, path, params.finger_joints, floor))
    t_fb = invert(scene.T_base_flange)
    return np.stack([transform_points(t_fb, f) for f in fingers])


def initial_keyframes(scene: Scene, contacts: np.ndarray, params: TrajParams, robot: UR5 | None = None) -> np.ndarray:
    """(n, 6) keyframes: approach first, grasp (``scene.q_grasp``) last, a straight flange line between.

    Raises PgError(UNREACHABLE_POSE) when inverse kinematics fails for a keyframe.
    """
    robot = robot or default_robot()
    n = params.n_keyframes
    grasp = scene.T_base_flange
    back = np.mean(scene.ffo[None] - np.asarray(contacts, float), axis=0)
    approach = grasp.copy()
    approach[:3, 3] += back
    approach[2, 3] = max(approach[2, 3], scene.floor_z + params.floor_clearance)
    keys = np.empty((n, 6))
    keys[-1] = scene.q_grasp
    q = scene.q_grasp.copy()
    for i in range(n - 2, -1, -1):
        target = grasp.copy()
        target[:3, 3] = approach[:3, 3] + (grasp[:3, 3] - approach[:3, 3]) * i / (n - 1)
        try:
            q = solve_ik(robot, target, q)
        except ValueError as exc:
            raise PgError(ErrorCode.UNREACHABLE_POSE, f"keyframe {i}: {exc}") from exc
        keys[i] = q
    return keys


def initial_design(
    world: CollisionWorld, scene: Scene, contacts: np.ndarray, normals: np.ndarray, params: TrajParams
) -> Design:
    """The starting skeleton (finger tips at the offset surface) and keyframes for one grasp candidate."""
    tips = finger_tips(world, scene, contacts, normals)
    skeleton = initial_skeleton(world, scene, tips, params)
    return Design(skeleton, initial_keyframes(scene, contacts, params))
