"""Convex pieces of meshes, because MuJoCo collides convex geoms only (a mesh geom is its convex hull).

- :func:`voxel_boxes`: a printed gripper as boxes. The body is grown on a voxel grid and is thin (walls of a
  few voxels), so an approximate decomposition such as CoACD needs dozens of hulls and minutes (147 s for a
  39 000-face body on these machines), while boxes of a voxel grid are exact at the grid's resolution and take
  about a second. The grid keeps the cells whose centre lies inside the mesh (ray parity along z), then
  merges them greedily into as few boxes as it can (runs along x, then rows along y, then slabs along z).
- :func:`surface_prisms`: any closed mesh (the object) as a shell of one thin prism per face, exact on the
  surface. An approximate convex decomposition was tried first: CoACD's hulls at its default concavity
  threshold (0.05) stood 2.4-3.7 mm proud of mugs, bowls and toys where the pads seat, and still 0.8 mm at
  0.01 (100 hulls, 14 s for a mug), so the designed insert pushed the object away in simulation.
- :func:`convex_pieces`: the pads, cut by planes until each piece's hull hugs it.
- :func:`component_hulls`: one hull per connected component (where the pads lie, for :func:`voxel_boxes`).

The gripper's boxes are cached on disk (``pg_core.cache.cache_dir()/physics``) under the SHA-256 of the
mesh's vertex and face arrays and the settings, written atomically like the collision world of the
trajectory stage, and so are the pad pieces (seconds each); the prisms take a fraction of a second and are not
cached. Units are those of the mesh given (the callers pass metres).
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import manifold3d
import numpy as np
import trimesh
from scipy import spatial

from pg_core.cache import load_cached, store_cached
from pg_core.mesh import mesh_hash, to_manifold

CACHE_VERSION = 3
PRISM_DEPTH = 0.002  # m: how far each face's prism reaches into the object
PRISM_THICKNESS_SHARE = 0.4  # of the thickness behind a face: a prism never pokes out of a thin wall's far side
PRISM_MIN_DEPTH = 2e-5  # m: a prism is never flat (MuJoCo needs a volume)
PIECE_GAP = 1e-4  # m: how far a pad piece's hull may stand proud of the piece
PIECE_MAX_SPLITS = 6  # cuts: at most 64 pieces per pad


def _cache_name(kind: str, mesh: trimesh.Trimesh, *settings: object) -> str:
    digest = hashlib.sha256(mesh_hash(mesh).encode())
    digest.update(repr((CACHE_VERSION, kind, *settings)).encode())
    return f"physics/{kind}-{digest.hexdigest()[:24]}"


def _inside_points(
    mesh: trimesh.Trimesh, xs: np.ndarray, ys: np.ndarray, heights: list[np.ndarray]
) -> list[np.ndarray]:
    """For each array of ``heights``, a boolean grid (len(xs), len(ys), len(heights[i])): which of the points
    (x, y, z) lie inside the closed ``mesh``. One ray per (x, y) column along +z; the parity of the
    crossings below a point says whether it is inside."""
    grid_x, grid_y = np.meshgrid(xs, ys, indexing="ij")
    # A tiny irrational offset keeps the rays off the mesh's edges and vertices, where a crossing could be
    # counted twice or not at all.
    scale = float(np.max(mesh.extents))
    jitter = scale * np.array([1.3e-7 * np.sqrt(2), 1.1e-7 * np.sqrt(3)])
    origins = np.column_stack(
        [grid_x.ravel() + jitter[0], grid_y.ravel() + jitter[1], np.full(grid_x.size, mesh.bounds[0][2] - 1.0)]
    )
    directions = np.tile([0.0, 0.0, 1.0], (len(origins), 1))
    intersector = trimesh.ray.ray_triangle.RayMeshIntersector(mesh)
    locations, ray_index, _ = intersector.intersects_location(origins, directions, multiple_hits=True)
    grids = [np.zeros((len(xs), len(ys), len(zs)), dtype=bool) for zs in heights]
    order = np.lexsort((locations[:, 2], ray_index))
    ray_index, crossings = ray_index[order], locations[order, 2]
    starts = np.searchsorted(ray_index, np.arange(len(origins)))
    ends = np.searchsorted(ray_index, np.arange(len(origins)), side="right")
    for ray in np.flatnonzero(ends > starts):
        column = crossings[starts[ray] : ends[ray]]
        if len(column) % 2:  # a grazing ray: drop it rather than fill a column wrongly
            continue
        i, j = divmod(int(ray), len(ys))
        for z_in, z_out in column.reshape(-1, 2):
            for grid, zs in zip(grids, heights, strict=True):
                grid[i, j] |= (zs > z_in) & (zs < z_out)
    return grids


def inside_cells(mesh: trimesh.Trimesh, pitch: float) -> tuple[np.ndarray, np.ndarray]:
    """Boolean grid (nx, ny, nz) of the cells of edge ``pitch`` that lie inside the closed ``mesh`` (their
    centre and their eight corners inside), and the centre of cell (0, 0, 0).

    Demanding the corners too makes the boxes an inner approximation: a cell kept only for its centre stands
    up to half a cell proud of the surface, enough to push the object during an insert that the smooth body
    clears by a fraction of a millimetre. The corners are taken a thousandth of a cell inside each cell, so
    that a face lying on a cell boundary keeps the cells behind it.
    """
    lower, upper = mesh.bounds
    counts = np.maximum(np.ceil((upper - lower) / pitch - 1e-9).astype(int), 1)
    # Centre the grid on the mesh so that the cells straddle its bounds evenly.
    origin = (lower + upper) / 2 - (counts - 1) * pitch / 2
    xs, ys, zs = (origin[axis] + pitch * np.arange(counts[axis]) for axis in range(3))
    reach = pitch / 2 * (1 - 1e-3)
    (filled,) = _inside_points(mesh, xs, ys, [zs])
    for sx in (-reach, reach):
        for sy in (-reach, reach):
            below, above = _inside_points(mesh, xs + sx, ys + sy, [zs - reach, zs + reach])
            filled &= below & above
    return filled, origin


def merge_boxes(filled: np.ndarray) -> np.ndarray:
    """Greedy cover of the true cells by disjoint boxes: (B, 6) int rows (i0, j0, k0, i1, j1, k1), inclusive
    lower and exclusive upper cell indices."""
    free = filled.copy()
    nx, ny, nz = free.shape
    boxes = []
    for i, j, k in np.argwhere(filled):
        if not free[i, j, k]:
            continue
        i1 = i + 1
        while i1 < nx and free[i1, j, k]:
            i1 += 1
        j1 = j + 1
        while j1 < ny and free[i:i1, j1, k].all():
            j1 += 1
        k1 = k + 1
        while k1 < nz and free[i:i1, j:j1, k1].all():
            k1 += 1
        free[i:i1, j:j1, k:k1] = False
        boxes.append((i, j, k, i1, j1, k1))
    return np.array(boxes, dtype=np.int64).reshape(-1, 6)


def voxel_boxes(mesh: trimesh.Trimesh, pitch: float, keep_out: list[np.ndarray] | None = None) -> np.ndarray:
    """The closed ``mesh`` as axis-aligned boxes (mesh frame): (B, 6) rows (centre xyz, half-size xyz).

    ``keep_out``: convex point sets (e.g. the pads, in the mesh frame) whose cells, grown by one cell, are
    left empty: there the exact hulls of those parts carry the contact, and a staircase cell of the body
    standing proud of a pad would otherwise take the contact at the body's friction.
    """
    keep_out = keep_out or []
    key = [np.round(np.asarray(points, dtype=float), 9).tobytes() for points in keep_out]
    name = _cache_name("boxes", mesh, round(pitch, 9), hashlib.sha256(b"".join(key)).hexdigest())
    cached = load_cached(name)
    if cached is not None:
        return cached["boxes"]
    filled, origin = inside_cells(mesh, pitch)
    for points in keep_out:
        lower = np.floor((points.min(axis=0) - origin) / pitch + 0.5).astype(int) - 1
        upper = np.floor((points.max(axis=0) - origin) / pitch + 0.5).astype(int) + 2
        lower = np.clip(lower, 0, filled.shape)
        upper = np.clip(upper, 0, filled.shape)
        filled[lower[0] : upper[0], lower[1] : upper[1], lower[2] : upper[2]] = False
    cells = merge_boxes(filled)
    lower_corner = origin - pitch / 2 + pitch * cells[:, :3]
    upper_corner = origin - pitch / 2 + pitch * cells[:, 3:]
    boxes = np.hstack([(lower_corner + upper_corner) / 2, (upper_corner - lower_corner) / 2])
    store_cached(name, boxes=boxes)
    return boxes


def component_hulls(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """The vertices of the convex hull of each connected component of ``mesh``."""
    parts = mesh.split(only_watertight=False) if len(mesh.faces) else []
    return [np.asarray(part.convex_hull.vertices, dtype=float) for part in parts]


def surface_prisms(mesh: trimesh.Trimesh, max_depth: float = PRISM_DEPTH) -> list[np.ndarray]:
    """The closed ``mesh`` as a shell of convex prisms, one per face: the face and a copy of its corners moved
    inward along the face normal, each corner by ``max_depth`` or :data:`PRISM_THICKNESS_SHARE` of the
    mesh's thickness behind it along that normal (a ray measures it), whichever is less, and at least
    :data:`PRISM_MIN_DEPTH`. Each prism is (6, 3) vertices.

    Their outer faces are the mesh's faces, so the shell is exact where anything touches the object, whatever
    its concavities (handles, bowls, holes); the interior is left empty, which nothing reaches unless it
    pushes ``max_depth`` into the object. Measuring the thickness at each corner keeps the prisms inside at
    sharp edges, where a face's prism of uniform depth would stand out of the neighbouring face (a wedge's
    prisms pushed the gripper's body away by a millimetre). Faces of no area are left out."""
    size = float(np.max(mesh.extents))
    keep = mesh.area_faces > (1e-6 * size) ** 2
    normals = mesh.face_normals[keep]
    triangles = mesh.triangles[keep]
    centroids = triangles.mean(axis=1, keepdims=True)
    # Ray origins a hair inside each corner (towards the centroid and below the face), so that a ray does not
    # start on the edges it belongs to.
    corners = (triangles + 1e-4 * (centroids - triangles) - 1e-7 * size * normals[:, None, :]).reshape(-1, 3)
    directions = -np.repeat(normals, 3, axis=0)
    locations, ray_index, _ = mesh.ray.intersects_location(corners, directions, multiple_hits=False)
    thickness = np.full(len(corners), np.inf)
    np.minimum.at(thickness, ray_index, np.linalg.norm(locations - corners[ray_index], axis=1))
    depth = np.clip(PRISM_THICKNESS_SHARE * thickness, PRISM_MIN_DEPTH, max_depth).reshape(-1, 3)
    inner = triangles - normals[:, None, :] * depth[:, :, None]
    return list(np.concatenate([triangles, inner], axis=1))


# Barycentric weights of the points of each hull face that :func:`concavity` measures: the corners, the edge
# midpoints, the centroid and the points halfway from the centroid to each corner.
_FACE_POINTS = np.array(
    [
        [1, 0, 0],
        [0, 1, 0],
        [0, 0, 1],
        [0.5, 0.5, 0],
        [0, 0.5, 0.5],
        [0.5, 0, 0.5],
        [1 / 3, 1 / 3, 1 / 3],
        [2 / 3, 1 / 6, 1 / 6],
        [1 / 6, 2 / 3, 1 / 6],
        [1 / 6, 1 / 6, 2 / 3],
    ]
)


_CONCAVITY_BATCH = 64  # points measured exactly at a time (see concavity)


@dataclass(frozen=True)
class Concavity:
    """How far the convex hull of a closed surface stands proud of it: ``depth`` (its units) is the largest
    distance from a point of the hull's faces to the surface, and ``deepest`` the point of the surface
    nearest that hull point (the floor of the deepest hollow); ``hull_vertices`` are the hull's."""

    depth: float
    deepest: np.ndarray
    hull_vertices: np.ndarray


def concavity(vertices: np.ndarray, faces: np.ndarray) -> Concavity:
    """The :class:`Concavity` of a closed surface, measured at ten points of each face of its hull.

    Exact, without measuring every point: the distance from a point to the nearest of some points of the
    surface (its vertices, edge midpoints and face centroids) bounds its distance to the surface from above,
    so the points are measured in batches in the order of their bounds, until no bound left exceeds the
    largest distance found."""
    surface = trimesh.Trimesh(vertices, faces, process=False)
    hull = spatial.ConvexHull(vertices)
    points = np.einsum("pk,fkd->fpd", _FACE_POINTS, vertices[hull.simplices]).reshape(-1, 3)
    corners = vertices[faces]
    on_surface = np.vstack([vertices, corners.mean(axis=1), (corners + np.roll(corners, 1, axis=1)).reshape(-1, 3) / 2])
    bound = spatial.cKDTree(on_surface).query(points)[0]
    order = np.argsort(-bound, kind="stable")
    depth, deepest, deepest_index = -1.0, points[0], len(points)
    for start in range(0, len(order), _CONCAVITY_BATCH):
        batch = order[start : start + _CONCAVITY_BATCH]
        if bound[batch[0]] < depth:
            break
        nearest, distance, _ = trimesh.proximity.closest_point(surface, points[batch])
        # Of equally deep points the first in the hull's order, as one argmax over all of them would pick.
        for candidate in np.flatnonzero(distance == distance.max()):
            if distance[candidate] > depth or (distance[candidate] == depth and batch[candidate] < deepest_index):
                depth, deepest, deepest_index = float(distance[candidate]), nearest[candidate], int(batch[candidate])
    return Concavity(depth, deepest, vertices[hull.vertices])


def _solid_concavity(solid: manifold3d.Manifold) -> Concavity | None:
    surface = solid.to_mesh64()
    try:
        return concavity(
            np.asarray(surface.vert_properties, dtype=float)[:, :3], np.asarray(surface.tri_verts, dtype=np.int64)
        )
    except spatial.QhullError:  # a flat sliver or nothing: nothing to collide with
        return None


def _best_cut(solid: manifold3d.Manifold, measure: Concavity) -> list[tuple[manifold3d.Manifold, Concavity]]:
    """The two halves of ``solid`` cut through its deepest hollow point across one of its principal axes:
    the axis whose halves have the shallower deeper hollow."""
    points = measure.hull_vertices
    axes = np.linalg.svd(points - points.mean(axis=0), full_matrices=False)[2]
    best: list[tuple[manifold3d.Manifold, Concavity]] = []
    best_depth = math.inf
    for axis in axes:
        halves = []
        for half in solid.split_by_plane(tuple(map(float, axis)), float(axis @ measure.deepest)):
            half_measure = None if half.is_empty() else _solid_concavity(half)
            if half_measure is not None:
                halves.append((half, half_measure))
        depth = max((m.depth for _, m in halves), default=math.inf)
        if len(halves) == 2 and depth < best_depth:
            best, best_depth = halves, depth
    return best


def convex_pieces(
    mesh: trimesh.Trimesh, gap_tolerance: float = PIECE_GAP, max_depth: int = PIECE_MAX_SPLITS
) -> list[np.ndarray]:
    """Convex pieces (vertex arrays) of each connected component of ``mesh`` whose hulls stand at most
    ``gap_tolerance`` (m) proud of the piece (:func:`concavity`): a piece is cut in two through its deepest
    hollow point, across the principal axis that leaves the shallower hollows, until that holds or after
    ``max_depth`` cuts. A component that is not a closed manifold is taken as its hull.

    Made for the pads, whose faces are shaped to the object they touch: a concave pad's hull would fill the
    hollow that seats the object and push it away (0.8 mm into a mug's side). Cached like :func:`voxel_boxes`."""
    name = _cache_name("pieces", mesh, float(gap_tolerance), int(max_depth))
    cached = load_cached(name)
    if cached is not None:
        return np.split(cached["vertices"], np.cumsum(cached["counts"])[:-1]) if len(cached["counts"]) else []
    pieces = _cut_pieces(mesh, gap_tolerance, max_depth)
    counts = np.array([len(piece) for piece in pieces], dtype=np.int64)
    store_cached(name, vertices=np.concatenate(pieces) if pieces else np.empty((0, 3)), counts=counts)
    return pieces


def _cut_pieces(mesh: trimesh.Trimesh, gap_tolerance: float, max_depth: int) -> list[np.ndarray]:
    pieces: list[np.ndarray] = []
    stack: list[tuple[manifold3d.Manifold, Concavity, int]] = []
    for component in mesh.split(only_watertight=False) if len(mesh.faces) else []:
        try:
            solid = to_manifold(component)
        except ValueError:
            pieces.append(np.asarray(component.convex_hull.vertices, dtype=float))
            continue
        measure = _solid_concavity(solid)
        if measure is not None:
            stack.append((solid, measure, 0))
    while stack:
        solid, measure, depth = stack.pop()
        halves = [] if depth >= max_depth or measure.depth <= gap_tolerance else _best_cut(solid, measure)
        if not halves:
            pieces.append(measure.hull_vertices)
        stack.extend((half, half_measure, depth + 1) for half, half_measure in halves)
    return pieces
