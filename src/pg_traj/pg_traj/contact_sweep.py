"""How deep the object passes through the contact points on the way in (the pads' room).

The skeleton's collision terms keep the finger tips on the offset surface, ``offset`` outside the contacts,
and say nothing of the contact points themselves: on a twisting or sliding insert the object may sweep
through the place where a contact's pad will be, though no finger polyline enters the offset surface
(pyramid at paper settings: 1.47 mm through a contact on the hole's ceiling, just before the grasp).
pg_topopt cuts the object out of the gripper at every pose, so such a pad is cut that deep, and the design
then fails its "touches the contacts" check after the whole topology stage; a real pad would hit the object
on the way in. The trajectory stage therefore measures the deepest the object reaches into a contact
point (fixed in the flange frame) along the trajectory and gives the candidate up when it is too deep.

Frames: contacts in the base frame at the grasp (tool0 at ``scene.T_base_flange``), the object's mesh in
its own frame; metres, radians.
"""

from __future__ import annotations

import math
from itertools import pairwise

import numpy as np
import trimesh

from pg_core.robot import UR5, default_robot
from pg_core.scene import Scene
from pg_core.transforms import invert, transform_points, transform_points_batch
from pg_traj.arm_check import sample_trajectory

MAX_STEP = 2.5e-4  # m: the largest motion of a contact point between two sampled poses


def contact_paths(scene: Scene, keyframes: np.ndarray, contacts: np.ndarray, robot: UR5) -> np.ndarray:
    """(N, K, 3) object frame: the K contacts, fixed in the flange frame of the grasp, at N poses along the
    keyframe path, no contact moving more than ``MAX_STEP`` between neighbours (the path is linear in joint
    space: each coarse step is split evenly)."""
    c_flange = transform_points(invert(scene.T_base_flange), np.asarray(contacts, dtype=float).reshape(-1, 3))
    t_ob = invert(scene.T_base_object)

    def at(q: np.ndarray) -> np.ndarray:
        return transform_points_batch(t_ob[None] @ robot.fk_batch(q), c_flange)

    coarse = sample_trajectory(keyframes)
    points = at(coarse)
    moves = np.linalg.norm(np.diff(points, axis=0), axis=2).max(axis=1)
    qs = [coarse[:1]]
    for (a, b), move in zip(pairwise(coarse), moves):
        n = max(1, math.ceil(move / MAX_STEP))
        qs.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    return at(np.vstack(qs))


def contact_depth(
    scene: Scene, keyframes: np.ndarray, contacts: np.ndarray, robot: UR5 | None = None
) -> tuple[float, int]:
    """(depth m, contact index): the deepest any contact lies inside the object along the trajectory (0 when
    none enters it) and which contact that is (-1 when none)."""
    robot = robot or default_robot()
    mesh: trimesh.Trimesh = scene.mesh_object
    paths = contact_paths(scene, keyframes, contacts, robot)
    flat = paths.reshape(-1, 3)
    lo, hi = mesh.bounds
    near = np.flatnonzero(np.all((flat >= lo) & (flat <= hi), axis=1))
    if len(near) == 0:
        return 0.0, -1
    inside = np.asarray(mesh.contains(flat[near]), dtype=bool)
    if not inside.any():
        return 0.0, -1
    idx = near[inside]
    _, dist, _ = mesh.nearest.on_surface(flat[idx])
    k = int(np.argmax(dist))
    return float(dist[k]), int(idx[k] % paths.shape[1])
