"""Independent verification of a finished design.

Nothing here reuses the optimizers' own bookkeeping (no offset surface, no geodesics, no voxel grids):
the final gripper MESH is moved along a dense sampling of the joint-space trajectory (linear between
keyframes, FK of ``tool0``) and tested against the real object mesh with ray-cast containment and exact
closest points; the chosen grasp is re-checked for stability from its contacts alone; the whole arm is
checked with python-fcl. Each figure comes back with its tolerance and a pass/fail.

Frames: base frame (``base_link``) unless a name says otherwise; the gripper mesh is given in ``tool0``,
metres. Lengths in metres.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import trimesh

from pg_core.params import Params
from pg_core.robot import UR5, default_robot
from pg_core.scene import Scene
from pg_core.transforms import invert, transform_points
from pg_grasp.pipeline import bounding_radius
from pg_grasp.stability import contact_wrenches, gravity_target, stable_mask
from pg_traj.arm_check import arm_clearance

ROUND_OFF = 1e-9  # m: a body resting on the floor (z = 0 up to floating-point noise) touches, it does not cut


@dataclass(frozen=True)
class Check:
    value: float | None
    tolerance: float | None
    unit: str
    passed: bool
    detail: str = ""

    def as_dict(self) -> dict:
        value = None if self.value is None or not math.isfinite(self.value) else float(self.value)
        return {
            "value": value,
            "tolerance": self.tolerance,
            "unit": self.unit,
            "passed": bool(self.passed),
            "detail": self.detail,
        }


def dense_configurations(robot: UR5, keyframes: np.ndarray, step: float) -> np.ndarray:
    """(N, 6) joint values along the keyframe polyline so that no point of a 0.3 m radius around the
    flange moves more than ``step`` metres between neighbours (flange translation + 0.3 m × rotation)."""
    keys = np.asarray(keyframes, dtype=float)
    out = [keys[:1]]
    for a, b in itertools.pairwise(keys):
        probe = robot.fk_batch(a + np.linspace(0, 1, 33)[:, None] * (b - a))
        moved = np.linalg.norm(np.diff(probe[:, :3, 3], axis=0), axis=1)
        turned = np.array([_angle(r0, r1) for r0, r1 in itertools.pairwise(probe[:, :3, :3])])
        n = max(1, math.ceil(float(np.sum(moved + 0.3 * turned)) / step))
        out.append(a + (np.arange(1, n + 1)[:, None] / n) * (b - a))
    return np.vstack(out)


def _angle(r0: np.ndarray, r1: np.ndarray) -> float:
    c = (np.trace(r0.T @ r1) - 1.0) / 2.0
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def penetration(
    gripper_flange: trimesh.Trimesh, object_base: trimesh.Trimesh, poses: np.ndarray, samples: int, seed: int = 0
) -> tuple[float, int]:
    """Deepest interpenetration (m) of gripper and object over the flange ``poses`` (N, 4, 4), and the
    index of the pose where it occurs: gripper surface points inside the object, and object surface points
    inside the gripper, each measured by the exact distance to the other surface."""
    rng = np.random.default_rng(seed)
    g_pts = np.vstack([gripper_flange.vertices, trimesh.sample.sample_surface(gripper_flange, samples, seed=rng)[0]])
    o_pts = np.vstack([object_base.vertices, trimesh.sample.sample_surface(object_base, samples, seed=rng)[0]])
    lo, hi = object_base.bounds
    g_lo, g_hi = gripper_flange.bounds
    worst, where = 0.0, -1
    for i, t in enumerate(poses):
        p = transform_points(t, g_pts)
        near = np.all((p >= lo) & (p <= hi), axis=1)
        depth = 0.0
        if near.any():
            inside = object_base.contains(p[near])
            if inside.any():
                depth = float(trimesh.proximity.closest_point(object_base, p[near][inside])[1].max())
        q = transform_points(invert(t), o_pts)
        near = np.all((q >= g_lo) & (q <= g_hi), axis=1)
        if near.any():
            inside = gripper_flange.contains(q[near])
            if inside.any():
                depth = max(depth, float(trimesh.proximity.closest_point(gripper_flange, q[near][inside])[1].max()))
        if depth > worst:
            worst, where = depth, i
    return worst, where


def verify_design(
    scene: Scene,
    contacts: np.ndarray,
    normals: np.ndarray,
    keyframes: np.ndarray,
    gripper_flange: trimesh.Trimesh | None,
    params: Params,
    robot: UR5 | None = None,
) -> dict[str, Check]:
    """All checks of a design; ``gripper_flange`` None (no body) fails the gripper checks."""
    robot = robot or default_robot()
    v = params.verify
    checks: dict[str, Check] = {}
    checks["stability"] = _stability(scene, contacts, normals, params)
    poses = robot.fk_batch(dense_configurations(robot, keyframes, v.sample_step))
    clearance = arm_clearance(scene, keyframes, robot=robot)
    checks["arm_clearance"] = Check(
        clearance, v.arm_clearance, "m", clearance > v.arm_clearance, "UR5 links vs object and floor"
    )
    if gripper_flange is None:
        missing = Check(None, None, "", False, "no gripper body")
        return {**checks, "gripper_body": missing}
    body = gripper_flange
    checks["gripper_body"] = Check(
        float(len(body.split(only_watertight=False))),
        1.0,
        "bodies",
        bool(body.is_watertight and body.is_volume and len(body.split(only_watertight=False)) == 1),
        "one watertight manifold body",
    )
    depth, at = penetration(body, scene.mesh, poses, v.surface_samples)
    checks["max_penetration"] = Check(
        depth, v.max_penetration, "m", depth <= v.max_penetration, f"{len(poses)} poses; worst at sample {at}"
    )
    lowest = min(float(transform_points(t, body.vertices)[:, 2].min()) for t in poses) - scene.floor_z
    checks["floor_clearance"] = Check(
        lowest,
        -v.floor_tolerance,
        "m",
        lowest >= -v.floor_tolerance - ROUND_OFF,
        "lowest gripper point above the floor",
    )
    at_grasp = transform_points(invert(robot.fk(keyframes[-1])), np.asarray(contacts))
    gaps = trimesh.proximity.closest_point(body, at_grasp)[1]
    inside = body.contains(at_grasp)
    gaps = np.where(inside, 0.0, gaps)
    checks["contact_distance"] = Check(
        float(gaps.max()),
        v.contact_distance,
        "m",
        bool(gaps.max() <= v.contact_distance),
        "gaps " + ", ".join(f"{g * 1000:.2f}" for g in gaps) + " mm",
    )
    return checks


def _stability(scene: Scene, contacts: np.ndarray, normals: np.ndarray, params: Params) -> Check:
    """Partial force closure of the chosen contacts, from scratch (value: the NNLS residual, N per N)."""
    mesh = scene.mesh
    com = np.asarray(mesh.center_mass)
    g, gp = scene.gravity_dir, params.grasp
    scale = gp.torque_scale or bounding_radius(mesh.vertices, com)
    w = contact_wrenches(np.asarray(contacts)[None], np.asarray(normals)[None], com, gp.mu, g, gp.cone_sides, scale)
    target = gravity_target(g)
    stable, k = stable_mask(w, target)
    residual = float(np.linalg.norm(w[0] @ k[0] - target))
    return Check(residual, 0.0, "N/N", bool(stable[0]), f"partial force closure of the chosen contacts at mu={gp.mu}")
