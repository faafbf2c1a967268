"""From the optimised density to one exact, printable body, in the flange frame ``tool0`` (metres).

Steps: Gaussian smoothing of the density, marching cubes at the level that keeps the optimised volume,
a sphere at each contact, the mount plate, then exact booleans (manifold3d): the bolt and dowel holes,
every posed copy of the object that comes near the body (the swept volume at the trajectory samples), the
half-space behind the flange and the floor at every sample (raised by the swept tolerance). Of the pieces
left, the one that holds the mount is kept.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import manifold3d as mf
import numpy as np
import trimesh
from scipy import ndimage, optimize, spatial
from skimage import measure

from pg_core.mesh import to_manifold
from pg_topopt.mount import MountSpec, add_mount, plate
from pg_topopt.swept import SdfGrid

SMOOTH_SIGMA = 0.8  # voxels: removes the voxel staircase, keeps features of 2 voxels
SPHERE_SEGMENTS = 32


# m: edges shorter than this are collapsed before leaving manifold3d, so that the float32 millimetre
# coordinates of an STL cannot fold a sliver into a zero-area face (the file would no longer be manifold).
EXPORT_TOLERANCE = 1e-6
SIMPLIFY_PASSES = 8


def to_trimesh(m: mf.Manifold) -> trimesh.Trimesh:
    """manifold3d → trimesh, slivers below ``EXPORT_TOLERANCE`` removed."""
    # simplify keeps apart the faces that the mesh records as coming from different input faces, and one pass
    # can leave slivers between them (on the quick e2e pallet design 186 edges under 1 µm, two of which the
    # STL's float32 folded into a non-manifold edge): the vertices and triangles alone, read back as a fresh
    # mesh, simplify further. Repeated until a pass changes nothing.
    mesh = m.simplify(EXPORT_TOLERANCE).to_mesh64()
    verts, tris = np.asarray(mesh.vert_properties)[:, :3], np.asarray(mesh.tri_verts)
    for _ in range(SIMPLIFY_PASSES):
        fresh = mf.Manifold(
            mf.Mesh64(vert_properties=np.array(verts, dtype=np.float64), tri_verts=np.array(tris, dtype=np.uint64))
        )
        again = fresh.simplify(EXPORT_TOLERANCE).to_mesh64()
        if len(again.tri_verts) == len(tris):
            break
        verts, tris = np.asarray(again.vert_properties)[:, :3], np.asarray(again.tri_verts)
    return trimesh.Trimesh(verts, tris, process=False)


def iso_level(rho: np.ndarray, smooth: np.ndarray, lo: float = 0.3, hi: float = 0.7) -> float:
    """Level of ``smooth`` whose super-level set has the volume of ``rho`` (clamped to [lo, hi])."""
    target = float(rho.sum())
    vals = np.sort(smooth.reshape(-1))[::-1]
    k = int(np.clip(round(target), 1, vals.size))
    return float(np.clip(vals[k - 1], lo, hi))


def density_surface(rho: np.ndarray, origin: np.ndarray, voxel: float, sigma: float = SMOOTH_SIGMA) -> trimesh.Trimesh:
    """Closed surface (flange frame, m) of the smoothed density; voxel (i, j, k) has its centre at
    ``origin + voxel * (i, j, k) + voxel / 2``."""
    padded = np.pad(rho, 2)  # zeros all round: every surface closes
    smooth = ndimage.gaussian_filter(padded, sigma, mode="constant")
    level = iso_level(rho, smooth)
    verts, faces, _, _ = measure.marching_cubes(smooth, level, spacing=(voxel, voxel, voxel), allow_degenerate=False)
    verts = verts + origin + voxel * (0.5 - 2)
    mesh = trimesh.Trimesh(verts, faces[:, ::-1], process=True)  # skimage winds inward for rising values
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def contact_spheres(points: np.ndarray, radius: float) -> mf.Manifold:
    """Union of spheres of ``radius`` m at the contact points."""
    parts = [mf.Manifold.sphere(radius, SPHERE_SEGMENTS).translate(tuple(p)) for p in points]
    return mf.Manifold.batch_boolean(parts, mf.OpType.Add)


def skeleton_tubes(skeleton: np.ndarray, radius: float) -> mf.Manifold:
    """Capsules of ``radius`` m along every finger segment (flange frame): whatever the density holds,
    the mount stays joined to each contact."""
    parts = []
    for finger in skeleton:
        for a, b in itertools.pairwise(finger):
            ends = [mf.Manifold.sphere(radius, SPHERE_SEGMENTS).translate(tuple(p)) for p in (a, b)]
            parts.append(mf.Manifold.batch_hull(ends))
    return mf.Manifold.batch_boolean(parts, mf.OpType.Add)


def near_samples(points: np.ndarray, sdf: SdfGrid, T_flange_object: np.ndarray, margin: float) -> np.ndarray:
    """Indices of the samples at which some of ``points`` (flange frame) lie within ``margin`` m of the object."""
    if margin > sdf.pad:
        raise ValueError(f"the distance grid reaches {sdf.pad:.4f} m, not the {margin:.4f} m asked")
    keep = []
    for i, t in enumerate(T_flange_object):
        inv = np.linalg.inv(t)
        if float(sdf(points @ inv[:3, :3].T + inv[:3, 3]).min(initial=np.inf)) < margin:
            keep.append(i)
    return np.array(keep, dtype=int)


def subtract_object(body: mf.Manifold, obj: mf.Manifold, T_flange_object: np.ndarray) -> mf.Manifold:
    """``body`` minus the object at each of the given poses (flange frame)."""
    if len(T_flange_object) == 0:
        return body
    copies = [obj.transform(t[:3, :].astype(float)) for t in T_flange_object]
    return mf.Manifold.batch_boolean([body, *copies], mf.OpType.Subtract)


def above_floor(
    T_base_flange: np.ndarray, floor_z: float, margin: float, lo: np.ndarray, hi: np.ndarray
) -> mf.Manifold:
    """The convex region of the flange-frame box [lo, hi] that is ``margin`` m above the floor at every
    pose ``T_base_flange`` (N, 4, 4): the intersection of the box with N half-spaces, one per pose.
    Empty when no point of the box is above the floor at every pose."""
    # Half-spaces as A x + b <= 0: the floor at pose t is n·x >= floor_z + margin - t_z, n = row 2 of R.
    a = np.vstack([-T_base_flange[:, 2, :3], np.eye(3), -np.eye(3)])
    b = np.concatenate([floor_z + margin - T_base_flange[:, 2, 3], -hi, lo])
    # Chebyshev centre: the interior point qhull needs, and the test for an empty region.
    norms = np.linalg.norm(a, axis=1)
    lp = optimize.linprog(
        [0, 0, 0, -1], A_ub=np.hstack([a, norms[:, None]]), b_ub=-b, bounds=[(None, None)] * 3 + [(0, None)]
    )
    if lp.status != 0 or lp.x[3] <= 1e-9:
        return mf.Manifold()
    corners = spatial.HalfspaceIntersection(np.hstack([a, b[:, None]]), lp.x[:3]).intersections
    return mf.Manifold.hull_points(corners)


def cut_floor(body: mf.Manifold, T_base_flange: np.ndarray, floor_z: float, tolerance: float) -> mf.Manifold:
    """``body`` (flange frame) above the floor at every pose, with a margin of ``tolerance`` m: the
    verification allows no depth below the floor, and designs cut at the floor itself came out 0.14-0.32 mm
    below it (toy_293, toy_645, orange at 3 mm voxels). One boolean with the convex region above every
    pose: trimming by each pose's plane in turn cost 48 ms a plane, 80 s for orange's 1653 poses."""
    box = np.array(body.bounding_box())
    pad = 1e-3 + 1e-3 * float(np.linalg.norm(box[3:] - box[:3]))
    return body ^ above_floor(T_base_flange, floor_z, tolerance, box[:3] - pad, box[3:] + pad)


@dataclass
class RefinedBody:
    """The kept body and what was cut from it."""

    body: mf.Manifold
    pieces: int  # connected pieces after the booleans (1 kept)
    samples_subtracted: int
    level_surface_faces: int


def refine(
    rho: np.ndarray,
    origin: np.ndarray,
    voxel: float,
    contacts: np.ndarray,
    sphere_radius: float,
    skeleton: np.ndarray,
    skeleton_radius: float,
    mount: MountSpec,
    object_mesh: trimesh.Trimesh,
    object_sdf: SdfGrid,
    T_flange_object: np.ndarray,
    T_base_flange: np.ndarray,
    floor_z: float,
    tolerance: float,
) -> RefinedBody:
    """The printable body; see the module docstring. Frames: flange (body, contacts), object (mesh, sdf)."""
    surface = density_surface(rho, origin, voxel)
    body = to_manifold(surface) + contact_spheres(contacts, sphere_radius)
    if skeleton_radius > 0:
        body = body + skeleton_tubes(skeleton, skeleton_radius)
    top = float(body.bounding_box()[5]) + 0.01
    body = add_mount(body, mount, top)
    # Only copies of the object that come within two voxels of the body can cut it.
    probe = to_trimesh(body).vertices
    near = near_samples(probe, object_sdf, T_flange_object, 2 * voxel + sphere_radius)
    body = subtract_object(body, to_manifold(object_mesh), T_flange_object[near])
    body = body.trim_by_plane((0.0, 0.0, 1.0), 0.0)
    body = cut_floor(body, T_base_flange, floor_z, tolerance)
    pieces = body.decompose()
    kept = _mount_piece(pieces, mount) if pieces else body
    return RefinedBody(kept, len(pieces), len(near), len(surface.faces))


def _mount_piece(pieces: list[mf.Manifold], mount: MountSpec) -> mf.Manifold:
    """The piece that holds most of the plate."""
    p = plate(mount)
    overlap = [(piece ^ p).volume() for piece in pieces]
    return pieces[int(np.argmax(overlap))]
