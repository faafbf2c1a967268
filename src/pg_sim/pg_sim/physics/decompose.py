"""Convex pieces of meshes, because MuJoCo collides convex geoms only (a mesh geom is its convex hull).

- :func:`voxel_boxes`: a printed gripper as boxes. The body is grown on a voxel grid and is thin (walls of a
  few voxels), so an approximate decomposition such as CoACD needs dozens of hulls and minutes (147 s for a
  39 000-face body on these machines), while boxes of a voxel grid are exact at the grid's resolution and take
  about a second. The grid keeps the cells whose centre lies inside the mesh (ray parity along z), then
  merges them greedily into as few boxes as it can (runs along x, then rows along y, then slabs along z).
- :func:`convex_parts`: any closed mesh (the object) as convex hulls: one hull when the mesh is nearly convex,
  else CoACD's decomposition.
- :func:`component_hulls`: one hull per connected component (the pads, which are convex by construction).

Every decomposition is cached on disk (``pg_core.cache.cache_dir()/physics``) under the SHA-256 of the
mesh's vertex and face arrays and the decomposition's settings, written atomically like the collision world
of the trajectory stage, so a second run on the same object or gripper pays nothing. Units are those of the
mesh given (the callers pass metres).
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import trimesh

from pg_core.cache import cache_dir
from pg_core.mesh import mesh_hash

CACHE_VERSION = 3
CONVEX_VOLUME_RATIO = 0.97  # a mesh holding this much of its hull's volume is treated as convex
COACD_THRESHOLD = 0.05  # CoACD's concavity threshold (its default): hulls deviate by about 5 % of the size
COACD_MAX_HULLS = 32
COACD_MAX_FACES = 4000  # larger meshes are decimated before CoACD, whose time grows with the face count


def _cache_path(kind: str, mesh: trimesh.Trimesh, *settings: object) -> Path:
    digest = hashlib.sha256(mesh_hash(mesh).encode())
    digest.update(repr((CACHE_VERSION, kind, *settings)).encode())
    return cache_dir() / "physics" / f"{kind}-{digest.hexdigest()[:24]}.npz"


def _load(path: Path) -> dict[str, np.ndarray] | None:
    if not path.is_file():
        return None
    try:
        with np.load(path) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError):  # a truncated or foreign file: rebuild it
        return None


def _store(path: Path, **arrays: np.ndarray) -> None:
    """Write atomically: a crash never leaves a half-written entry that a later run would trust."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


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
    path = _cache_path("boxes", mesh, round(pitch, 9), hashlib.sha256(b"".join(key)).hexdigest())
    cached = _load(path)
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
    _store(path, boxes=boxes)
    return boxes


def component_hulls(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """The vertices of the convex hull of each connected component of ``mesh``."""
    parts = mesh.split(only_watertight=False) if len(mesh.faces) else []
    return [np.asarray(part.convex_hull.vertices, dtype=float) for part in parts]


def convex_parts(mesh: trimesh.Trimesh) -> list[np.ndarray]:
    """Convex pieces of the closed ``mesh`` as vertex arrays: its hull when the mesh fills at least
    :data:`CONVEX_VOLUME_RATIO` of it, else CoACD's hulls (threshold :data:`COACD_THRESHOLD`, at most
    :data:`COACD_MAX_HULLS`), cached by the mesh's hash."""
    hull = mesh.convex_hull
    if mesh.is_volume and mesh.volume >= CONVEX_VOLUME_RATIO * hull.volume:
        return [np.asarray(hull.vertices, dtype=float)]
    path = _cache_path("coacd", mesh, COACD_THRESHOLD, COACD_MAX_HULLS, COACD_MAX_FACES)
    cached = _load(path)
    if cached is not None:
        return [cached["vertices"][cached["owner"] == index] for index in range(int(cached["count"]))]
    import coacd

    source = mesh
    if len(mesh.faces) > COACD_MAX_FACES:
        try:
            source = mesh.simplify_quadric_decimation(face_count=COACD_MAX_FACES)
        except (ImportError, ValueError):  # no decimation backend: decompose the full mesh (slower)
            source = mesh
    coacd.set_log_level("error")
    result = coacd.run_coacd(
        coacd.Mesh(np.asarray(source.vertices, dtype=float), np.asarray(source.faces, dtype=np.int64)),
        threshold=COACD_THRESHOLD,
        max_convex_hull=COACD_MAX_HULLS,
        seed=0,
    )
    hulls = [np.asarray(vertices, dtype=float) for vertices, _ in result]
    _store(
        path,
        vertices=np.vstack(hulls),
        owner=np.concatenate([np.full(len(h), index) for index, h in enumerate(hulls)]),
        count=np.array(len(hulls)),
    )
    return hulls
