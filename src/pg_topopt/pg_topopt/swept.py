"""The space the object and the floor sweep through the gripper over the insert trajectory.

Everything is voxelised in the flange frame ``tool0`` (metres). Over the trajectory the gripper is fixed in
that frame and the object moves: at time t its pose is ``T_flange_object(t) = inv(T_base_flange(t)) @
T_base_object``. The trajectory is the linear interpolation of the keyframes in joint space (first
keyframe: approach, last: grasp); it is sampled so that no point of the object moves more than a given
step between samples.

The object is tested through a signed-distance grid built once in its own frame (occupancy by ray
parity along z columns, distances by Euclidean distance transform, trilinear lookup), so each sample costs
one affine map and one interpolation of the voxel centres near the object.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy import ndimage

from pg_core.robot import UR5, default_robot
from pg_core.transforms import invert, transform_points_batch

FAR = 1.0  # m: the distance reported off the signed-distance grid


@dataclass
class Trajectory:
    """Sampled insert trajectory: joints (N, 6) rad and the flange poses T_base_flange (N, 4, 4)."""

    joints: np.ndarray
    T_base_flange: np.ndarray
    max_step: float  # m, largest motion of an object point between consecutive samples

    def T_flange_object(self, T_base_object: np.ndarray) -> np.ndarray:
        """(N, 4, 4) object poses in the flange frame."""
        inv = np.linalg.inv(self.T_base_flange)
        return inv @ T_base_object


def interpolate_keyframes(keyframes: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Joint samples: ``counts[s]`` equal steps on segment s, both ends included once → (1 + Σ counts, 6)."""
    out = [keyframes[:1]]
    for s, n in enumerate(counts):
        t = np.arange(1, int(n) + 1)[:, None] / int(n)
        out.append(keyframes[s] + t * (keyframes[s + 1] - keyframes[s]))
    return np.concatenate(out)


def _point_motion(q: np.ndarray, robot: UR5, points_base: np.ndarray) -> np.ndarray:
    """(N−1,) largest displacement (m) of ``points_base`` seen from the flange between consecutive samples."""
    inv = np.linalg.inv(robot.fk_batch(q))
    p = transform_points_batch(inv, points_base)
    return np.linalg.norm(np.diff(p, axis=0), axis=2).max(axis=1)


def sample_trajectory(
    keyframes: np.ndarray, points_base: np.ndarray, max_step: float, robot: UR5 | None = None
) -> Trajectory:
    """Samples of the keyframe path such that no point of ``points_base`` (the object's convex-hull
    vertices: the largest motion of a rigid body is at one of them) moves more than ``max_step`` metres
    in the flange frame between consecutive samples."""
    robot = robot or default_robot()
    keyframes = np.asarray(keyframes, dtype=float)
    n_seg = len(keyframes) - 1
    probe = 64
    counts = np.empty(n_seg, dtype=int)
    for s in range(n_seg):
        motion = _point_motion(interpolate_keyframes(keyframes[s : s + 2], [probe]), robot, points_base)
        counts[s] = max(1, int(np.ceil(motion.max(initial=0.0) * probe / max_step * 1.05)))
    for _ in range(6):  # the estimate assumes smooth motion; refine where a step is still too long
        q = interpolate_keyframes(keyframes, counts)
        motion = _point_motion(q, robot, points_base)
        ends = np.cumsum(counts)
        worst = np.array([motion[e - n : e].max(initial=0.0) for e, n in zip(ends, counts)])
        if np.all(worst <= max_step):
            break
        counts = np.where(worst > max_step, counts * 2, counts)
    q = interpolate_keyframes(keyframes, counts)
    motion = _point_motion(q, robot, points_base)
    return Trajectory(q, robot.fk_batch(q), float(motion.max(initial=0.0)))


@dataclass
class SdfGrid:
    """Signed distance (m, negative inside) sampled at ``origin + spacing * (i, j, k)`` in the object frame."""

    origin: np.ndarray
    spacing: float
    values: np.ndarray

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) box covered by the samples."""
        return np.array([self.origin, self.origin + self.spacing * (np.array(self.values.shape) - 1)])

    pad: float = 0.0  # m of margin the grid has around the object: points off the grid are farther

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """Trilinear interpolation at (N, 3) object-frame points; off the grid reads as 1 m (far outside)."""
        coords = ((points - self.origin) / self.spacing).T
        return ndimage.map_coordinates(self.values, coords, order=1, mode="constant", cval=FAR)


def occupancy(mesh: trimesh.Trimesh, origin: np.ndarray, spacing: float, shape: tuple[int, int, int]) -> np.ndarray:
    """Inside/outside of a watertight mesh at grid points, by ray parity along +z (one ray per column)."""
    nx, ny, nz = shape
    # A tiny irrational offset keeps the rays off mesh edges and vertices of axis-aligned models.
    x = origin[0] + spacing * np.arange(nx) + spacing * 1.37e-4
    y = origin[1] + spacing * np.arange(ny) + spacing * 2.71e-4
    gx, gy = np.meshgrid(x, y, indexing="ij")
    z0 = mesh.bounds[0, 2] - 1.0
    origins = np.stack([gx.ravel(), gy.ravel(), np.full(gx.size, z0)], axis=1)
    dirs = np.tile([0.0, 0.0, 1.0], (len(origins), 1))
    locs, ray_idx, _ = mesh.ray.intersects_location(origins, dirs, multiple_hits=True)
    occ = np.zeros(shape, dtype=bool)
    if len(ray_idx) == 0:
        return occ
    order = np.lexsort((locs[:, 2], ray_idx))
    ray_idx, hz = ray_idx[order], locs[order, 2]
    zs = origin[2] + spacing * np.arange(nz)
    # Per ray: a grid point is inside when an odd number of hits lie below it.
    starts = np.searchsorted(ray_idx, np.arange(len(origins)))
    stops = np.searchsorted(ray_idx, np.arange(len(origins)), side="right")
    for r in np.flatnonzero(stops > starts):
        below = np.searchsorted(hz[starts[r] : stops[r]], zs)
        occ.flat[r * nz : (r + 1) * nz] = (below % 2) == 1
    return occ


def object_sdf(mesh: trimesh.Trimesh, spacing: float, pad: float = 0.0) -> SdfGrid:
    """Signed-distance grid of ``mesh`` (object frame) reaching ``pad`` metres (at least 3 samples)
    beyond its box: distances are right up to ``pad``, and points off the grid are farther than that."""
    pad = max(pad, 3 * spacing)
    lo = mesh.bounds[0] - pad - spacing
    shape = tuple(int(s) for s in np.ceil((mesh.bounds[1] + pad + spacing - lo) / spacing).astype(int) + 1)
    occ = occupancy(mesh, lo, spacing, shape)
    # Distances between sample centres; half a spacing puts the zero level midway between in and out.
    out = ndimage.distance_transform_edt(~occ) * spacing - spacing / 2
    inside = ndimage.distance_transform_edt(occ) * spacing - spacing / 2
    values = np.where(occ, -inside, out)
    return SdfGrid(lo, spacing, values, pad)


@dataclass
class VoxelGrid:
    """Voxels of edge ``voxel`` (m); voxel (i, j, k) spans ``origin + voxel * [(i, j, k), (i+1, j+1, k+1)]``."""

    origin: np.ndarray
    voxel: float
    shape: tuple[int, int, int]

    def centres(self, lo: np.ndarray | None = None, hi: np.ndarray | None = None) -> np.ndarray:
        """(..., 3) centres of the voxels with index in [lo, hi) (default: all)."""
        lo = np.zeros(3, dtype=int) if lo is None else lo
        hi = np.array(self.shape) if hi is None else hi
        axes = [self.origin[a] + self.voxel * (np.arange(lo[a], hi[a]) + 0.5) for a in range(3)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def index_box(self, box: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Index range [lo, hi) of the voxels whose centres may lie in the (2, 3) box."""
        lo = np.floor((box[0] - self.origin) / self.voxel - 0.5).astype(int)
        hi = np.ceil((box[1] - self.origin) / self.voxel + 0.5).astype(int)
        return np.clip(lo, 0, self.shape), np.clip(hi, 0, self.shape)


def _box_corners(box: np.ndarray) -> np.ndarray:
    return np.array([[box[i, 0], box[j, 1], box[k, 2]] for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def object_swept(grid: VoxelGrid, sdf: SdfGrid, T_flange_object: np.ndarray, clearance: float = 0.0) -> np.ndarray:
    """Voxels whose centre comes within ``clearance`` (m) of the object's inside at some sample."""
    swept = np.zeros(grid.shape, dtype=bool)
    corners = _box_corners(sdf.bounds)
    for t in T_flange_object:
        box_f = corners @ t[:3, :3].T + t[:3, 3]
        lo, hi = grid.index_box(np.array([box_f.min(0) - clearance, box_f.max(0) + clearance]))
        if np.any(hi <= lo):
            continue
        sub = swept[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]]
        todo = ~sub
        pts = grid.centres(lo, hi)[todo]
        inv = invert(t)
        hit = sdf(pts @ inv[:3, :3].T + inv[:3, 3]) < clearance
        sub[todo] = hit
    return swept


def floor_swept(grid: VoxelGrid, T_base_flange: np.ndarray, floor_z: float) -> np.ndarray:
    """Voxels whose centre is below the floor (base z < floor_z) at some sample."""
    c = grid.centres()
    swept = np.zeros(grid.shape, dtype=bool)
    for t in T_base_flange:
        swept |= c @ t[2, :3] + t[2, 3] < floor_z
    return swept


def behind_flange(grid: VoxelGrid) -> np.ndarray:
    """Voxels whose centre lies behind the flange plane (z < 0 in tool0)."""
    return grid.centres()[..., 2] < 0.0
