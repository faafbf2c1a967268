"""Collision of a polyline with the object: inside distance + wrap-around distance (paper, "Collision Along
a Path").

The *inside distance* is the length of the polyline inside the (offset) object. The *wrap-around distance*
is the sum, over every entry point followed by an exit point, of the geodesic between the two on the
surface; an unpaired crossing (the polyline starts or ends inside) adds no geodesic.

Speed: most segments of an objective evaluation are nowhere near the surface. Each polyline vertex looks up
a signed distance grid of the surface (nearest node): ``|sdf(node)| − |p − node|`` is a lower bound ``r`` of
the distance from p to the surface, and when ``r > 0`` the sign of the node is the sign of p. A segment AB
with ``r_A + r_B > |AB|`` cannot touch the surface (a surface point P on it would give
``r_A + r_B ≤ |AP| + |PB|``), so it is wholly inside or wholly outside and needs no ray cast; failing that,
a few sphere-tracing steps with the same bounds from both ends (``MARCH_STEPS``) often still cover a long
segment that passes near, but not through, the surface, and shrink the part left to trace. The rest, a
few millimetres next to the surface, is traced through the cells of a triangle grid
(:mod:`pg_traj.triangle_grid`), which reports every crossing with its direction (entering or leaving, from
the outward normals), so inside/outside follows the crossings rather than a hit-count parity; the BVH
(:mod:`pg_traj.bvh`) tells a polyline's first point's side when the grid cannot.

Frame: the object frame of the surface (see :mod:`pg_traj.geodesic`), metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np
import trimesh

from pg_core.cache import load_cached, store_cached
from pg_traj.bvh import Bvh, is_inside, mesh_bvh, signed_distance_grid
from pg_traj.geodesic import MAX_VERTICES, MC_VOXEL, OffsetSurface, cache_key, offset_surface
from pg_traj.triangle_grid import TriangleGrid, grid_scratch, segment_hits_grid, triangle_grid

GRID_STEP = 0.002  # m, culling grid spacing
GRID_BAND = 0.03  # m, distances are stored up to this (and the grid reaches this far past the surface)
GRID_MAX_NODES = 2_000_000
MAX_HITS = 64  # crossings of one segment kept (a segment crossing more often is cut off there)
MARCH_STEPS = 8  # grid look-ups from each end of a segment before the rest is ray cast
COVER_EPS = 1e-9  # m
MARCH_MIN = 0.25  # a look-up this close to the surface (in grid steps) gives up the march


class KernelWorld(NamedTuple):
    """A :class:`CollisionWorld` as the numba kernels take it: its arrays by name (object frame, metres).

    The BVH (:class:`pg_traj.bvh.Bvh`) comes first, in the order of :attr:`Bvh.arrays`; then the surface, the
    culling grid and the triangle grid (:attr:`TriangleGrid.arrays`)."""

    bvh_lo: np.ndarray  # (nodes, 3) box corners of the BVH nodes
    bvh_hi: np.ndarray
    bvh_left: np.ndarray  # children of the inner nodes
    bvh_right: np.ndarray
    bvh_first: np.ndarray  # first triangle and count of the leaves (count 0: an inner node)
    bvh_count: np.ndarray
    v0: np.ndarray  # (triangles, 3) reordered triangles: corner, edges, unit outward normal
    e1: np.ndarray
    e2: np.ndarray
    normal: np.ndarray
    tri_vertices: np.ndarray  # (triangles, 3) int64 surface vertex indices of the reordered triangles
    vertices: np.ndarray  # (vertices, 3) of the offset surface
    geodesic_table: np.ndarray  # (vertices, vertices) float32 geodesic distances between surface vertices
    grid: np.ndarray  # (nx, ny, nz) float32 signed distance, clamped to ±GRID_BAND
    grid_origin: np.ndarray  # (3,) position of node (0, 0, 0)
    grid_step: float
    box_lo: np.ndarray  # (3,) bounding box of the surface
    box_hi: np.ndarray
    cells_origin: np.ndarray  # (3,) corner of the triangle grid
    cell_size: float
    cells_nx: int
    cells_ny: int
    cells_nz: int
    cells_start: np.ndarray  # offsets of each cell's triangle list in cells_triangles
    cells_triangles: np.ndarray


# Where each field of a KernelWorld sits: the kernels take the world as a plain tuple and read it at these
# positions. A numba named tuple would carry the names itself, but made each evaluation 4-9 % slower (README,
# "Kernel inputs").
(
    WORLD_BVH_LO, WORLD_BVH_HI, WORLD_BVH_LEFT, WORLD_BVH_RIGHT, WORLD_BVH_FIRST, WORLD_BVH_COUNT, WORLD_V0,
    WORLD_E1, WORLD_E2, WORLD_NORMAL, WORLD_TRI_VERTICES, WORLD_VERTICES, WORLD_GEODESIC_TABLE, WORLD_GRID,
    WORLD_GRID_ORIGIN, WORLD_GRID_STEP, WORLD_BOX_LO, WORLD_BOX_HI, WORLD_CELLS_ORIGIN, WORLD_CELL_SIZE,
    WORLD_CELLS_NX, WORLD_CELLS_NY, WORLD_CELLS_NZ, WORLD_CELLS_START, WORLD_CELLS_TRIANGLES,
) = range(len(KernelWorld._fields))  # fmt: skip


@dataclass
class CollisionWorld:
    """The collision surface with everything the kernels need, in the object frame."""

    surface: OffsetSurface
    bvh: Bvh
    grid: np.ndarray  # (nx, ny, nz) float32 signed distance, clamped to ±GRID_BAND
    grid_origin: np.ndarray  # (3,) position of node (0, 0, 0)
    grid_step: float
    triangles: TriangleGrid  # the triangle lists the segment crossings are found with

    @property
    def kernel_world(self) -> tuple:
        """The :class:`KernelWorld` of the numba kernels (:func:`polyline_collision` and the energy's), as the
        plain tuple they take."""
        tri_vertices = np.ascontiguousarray(self.surface.faces[self.bvh.face], dtype=np.int64)
        world = KernelWorld(
            *self.bvh.arrays,
            tri_vertices,
            np.ascontiguousarray(self.surface.vertices, dtype=np.float64),
            np.ascontiguousarray(self.surface.table),
            self.grid,
            np.asarray(self.grid_origin, dtype=np.float64),
            float(self.grid_step),
            self.surface.vertices.min(axis=0),
            self.surface.vertices.max(axis=0),
            *self.triangles.arrays,
        )
        return tuple(world)


def collision_world(
    mesh_object: trimesh.Trimesh,
    offset: float,
    max_vertices: int = MAX_VERTICES,
    edge_length: float | None = None,
    grid_step: float = GRID_STEP,
    use_cache: bool = True,
    mc_voxel: float = MC_VOXEL,
) -> CollisionWorld:
    """Offset surface, geodesic table, BVH and culling grid of an object (object frame), cached on disk."""
    surface = offset_surface(mesh_object, offset, max_vertices, edge_length, use_cache, mc_voxel)
    bvh = mesh_bvh(surface.mesh)
    lo = surface.vertices.min(axis=0) - GRID_BAND
    size = surface.vertices.max(axis=0) + GRID_BAND - lo
    step = max(grid_step, float(np.prod(size) / GRID_MAX_NODES) ** (1 / 3))
    shape = tuple(int(s) for s in np.ceil(size / step).astype(int) + 1)
    name = "grid-" + cache_key(surface.mesh, round(step, 9), GRID_BAND)
    hit = load_cached(name) if use_cache else None
    if hit is not None and hit["grid"].shape == shape:
        grid = hit["grid"]
    else:
        grid = signed_distance_grid(bvh, lo, step, shape, GRID_BAND)
        if use_cache:
            store_cached(name, grid=grid)
    return CollisionWorld(surface, bvh, grid, lo, step, triangle_grid(bvh))


@nb.njit(cache=True, inline="always")
def point_bound(px, py, pz, grid, origin, step, box_lo, box_hi):
    """(r, inside): a lower bound r of the distance from (px, py, pz) to the surface and, when r > 0,
    whether the point is inside."""
    nx, ny, nz = grid.shape
    i = math.floor((px - origin[0]) / step + 0.5)
    j = math.floor((py - origin[1]) / step + 0.5)
    k = math.floor((pz - origin[2]) / step + 0.5)
    if i < 0 or j < 0 or k < 0 or i >= nx or j >= ny or k >= nz:
        # Beyond the grid: outside the surface's box, whose distance bounds the surface's.
        dx = max(box_lo[0] - px, 0.0, px - box_hi[0])
        dy = max(box_lo[1] - py, 0.0, py - box_hi[1])
        dz = max(box_lo[2] - pz, 0.0, pz - box_hi[2])
        return math.sqrt(dx * dx + dy * dy + dz * dz), False
    s = grid[i, j, k]
    dx = px - (origin[0] + i * step)
    dy = py - (origin[1] + j * step)
    dz = pz - (origin[2] + k * step)
    return abs(s) - math.sqrt(dx * dx + dy * dy + dz * dz), s < 0.0


@nb.njit(cache=True)
def surface_geodesic(vertices, table, tri_vertices, ax, ay, az, fa, bx, by, bz, fb):
    """Approximate geodesic (m) between a point a on reordered triangle ``fa`` and b on ``fb``: the least
    of |a − u| + table[u, v] + |v − b| over the triangles' corners u, v."""
    best = np.inf
    for i in range(3):
        u = tri_vertices[fa, i]
        du = math.sqrt((ax - vertices[u, 0]) ** 2 + (ay - vertices[u, 1]) ** 2 + (az - vertices[u, 2]) ** 2)
        for j in range(3):
            v = tri_vertices[fb, j]
            dv = math.sqrt((bx - vertices[v, 0]) ** 2 + (by - vertices[v, 1]) ** 2 + (bz - vertices[v, 2]) ** 2)
            g = du + table[u, v] + dv
            if g < best:
                best = g
    return best


@nb.njit(cache=True, inline="always")
def _cover(ax, ay, az, bx, by, bz, length, ra, rb, grid, origin, step, box_lo, box_hi):
    """Sphere tracing from both ends of a segment with the grid's distance bounds: returns (lo_t, hi_t)
    such that [0, lo_t] lies on a's side and [hi_t, 1] on b's side with no surface crossing (each end
    marches up to ``MARCH_STEPS`` look-ups and stops nearer than ``MARCH_MIN`` steps to the surface).
    ``lo_t ≥ hi_t`` means the whole segment is covered."""
    # A free ball's rim may touch the surface: keep COVER_EPS short of it so that the piece left to trace
    # strictly contains any crossing.
    lo_t = (ra - COVER_EPS) / length if ra > COVER_EPS else 0.0
    hi_t = 1.0 - (rb - COVER_EPS) / length if rb > COVER_EPS else 1.0
    dx, dy, dz = bx - ax, by - ay, bz - az
    if ra > COVER_EPS:
        for _ in range(MARCH_STEPS):
            if lo_t >= hi_t:
                return lo_t, hi_t
            r, _ = point_bound(ax + lo_t * dx, ay + lo_t * dy, az + lo_t * dz, grid, origin, step, box_lo, box_hi)
            if r <= MARCH_MIN * step:
                break
            lo_t += (r - COVER_EPS) / length
    if rb > COVER_EPS:
        for _ in range(MARCH_STEPS):
            if lo_t >= hi_t:
                return lo_t, hi_t
            r, _ = point_bound(ax + hi_t * dx, ay + hi_t * dy, az + hi_t * dz, grid, origin, step, box_lo, box_hi)
            if r <= MARCH_MIN * step:
                break
            hi_t -= (r - COVER_EPS) / length
    return lo_t, hi_t


@nb.njit(cache=True, inline="always")
def polyline_collision(world, pts, n_pts, scratch):
    """Inside distance and wrap-around distance (m) of the polyline ``pts[:n_pts]`` (object frame).

    ``world`` is :attr:`CollisionWorld.kernel_world`; ``scratch`` is :func:`collision_scratch`'s.
    """
    hit_t, hit_tri, hit_enter, stamp, queries = scratch
    grid, origin, step, box_lo, box_hi = (
        world[WORLD_GRID],
        world[WORLD_GRID_ORIGIN],
        world[WORLD_GRID_STEP],
        world[WORLD_BOX_LO],
        world[WORLD_BOX_HI],
    )
    v0, e1, e2 = world[WORLD_V0], world[WORLD_E1], world[WORLD_E2]
    query = queries[0]
    inside_len = 0.0
    wrap = 0.0
    if n_pts < 2:
        return inside_len, wrap
    ra, ins_a = point_bound(pts[0, 0], pts[0, 1], pts[0, 2], grid, origin, step, box_lo, box_hi)
    if ra <= 0.0:
        ins_a = is_inside(
            world[WORLD_BVH_LO], world[WORLD_BVH_HI], world[WORLD_BVH_LEFT], world[WORLD_BVH_RIGHT],
            world[WORLD_BVH_FIRST], world[WORLD_BVH_COUNT], v0, e1, e2, world[WORLD_NORMAL], pts[0],
        )  # fmt: skip
    in_obj = ins_a
    pending = False
    ex, ey, ez, entry_tri = 0.0, 0.0, 0.0, -1
    for s in range(n_pts - 1):
        # Scalars rather than row views: the loop runs for every segment of every evaluated polyline.
        ax, ay, az = pts[s, 0], pts[s, 1], pts[s, 2]
        bx, by, bz = pts[s + 1, 0], pts[s + 1, 1], pts[s + 1, 2]
        length = math.sqrt((bx - ax) ** 2 + (by - ay) ** 2 + (bz - az) ** 2)
        rb, ins_b = point_bound(bx, by, bz, grid, origin, step, box_lo, box_hi)
        if length == 0.0:
            ra = rb if rb > ra else ra
            continue
        lo_t, hi_t = 0.0, 1.0
        if ra + rb > length:
            lo_t = 1.0  # no crossing possible
        elif ra > 0.0 or rb > 0.0:
            lo_t, hi_t = _cover(ax, ay, az, bx, by, bz, length, ra, rb, grid, origin, step, box_lo, box_hi)
        if lo_t >= hi_t:
            # No crossing: the segment is on the side of its better-known end.
            side = ins_a if ra >= rb else ins_b
            if side:
                inside_len += length
                if not in_obj:
                    pending = False  # inside without a known entry point
            in_obj = side
        else:
            # Only the uncovered middle [lo_t, hi_t] can cross: trace that piece (short pieces visit few
            # cells) and map its hits back to the whole segment's parameter.
            span = hi_t - lo_t
            dx, dy, dz = bx - ax, by - ay, bz - az
            query += 1
            n = segment_hits_grid(
                world[WORLD_CELLS_ORIGIN], world[WORLD_CELL_SIZE], world[WORLD_CELLS_NX], world[WORLD_CELLS_NY],
                world[WORLD_CELLS_NZ], world[WORLD_CELLS_START], world[WORLD_CELLS_TRIANGLES], v0, e1, e2, stamp,
                query,
                ax + lo_t * dx, ay + lo_t * dy, az + lo_t * dz,
                ax + hi_t * dx, ay + hi_t * dy, az + hi_t * dz,
                hit_t, hit_tri, hit_enter,
            )  # fmt: skip
            cursor = 0.0
            for h in range(n):
                t = lo_t + hit_t[h] * span
                if in_obj:
                    inside_len += (t - cursor) * length
                hx = ax + t * (bx - ax)
                hy = ay + t * (by - ay)
                hz = az + t * (bz - az)
                if hit_enter[h]:
                    in_obj = True
                    pending = True
                    ex, ey, ez, entry_tri = hx, hy, hz, hit_tri[h]
                elif in_obj:
                    if pending:
                        wrap += surface_geodesic(
                            world[WORLD_VERTICES], world[WORLD_GEODESIC_TABLE], world[WORLD_TRI_VERTICES],
                            ex, ey, ez, entry_tri, hx, hy, hz, hit_tri[h],
                        )  # fmt: skip
                    pending = False
                    in_obj = False
                cursor = t
            if in_obj:
                inside_len += (1.0 - cursor) * length
        ra, ins_a = rb, ins_b
        if rb <= 0.0:
            ins_a = in_obj  # the crossings decided b's side
    queries[0] = query
    return inside_len, wrap


@nb.njit(cache=True, inline="always")
def collision_scratch(world):
    """The scratch :func:`polyline_collision` takes for ``world`` (:attr:`CollisionWorld.kernel_world`): the
    hit buffers (t, triangle, entering), the triangle grid's stamps and the count of its queries so far; one
    per thread, reused over its polylines."""
    hits = np.empty(MAX_HITS), np.empty(MAX_HITS, np.int64), np.empty(MAX_HITS, np.bool_)
    return hits[0], hits[1], hits[2], grid_scratch(world[WORLD_V0].shape[0]), np.zeros(1, np.int64)


@nb.njit(cache=True)
def _many(world, polylines, lengths):
    k = polylines.shape[0]
    out = np.empty((k, 2))
    scratch = collision_scratch(world)
    for i in range(k):
        out[i, 0], out[i, 1] = polyline_collision(world, polylines[i], lengths[i], scratch)
    return out


def path_collision(world: CollisionWorld, polylines: np.ndarray | list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Inside and wrap-around distances (K,) each, metres, of K polylines (object frame): an (L, 3) array,
    a (K, L, 3) array or a list of (L_i, 3) arrays."""
    if isinstance(polylines, np.ndarray) and polylines.ndim == 2:
        polylines = polylines[None]
    lengths = np.array([len(p) for p in polylines], dtype=np.int64)
    packed = np.zeros((len(lengths), int(lengths.max(initial=0)), 3))
    for i, p in enumerate(polylines):
        packed[i, : len(p)] = p
    out = _many(world.kernel_world, packed, lengths)
    return out[:, 0], out[:, 1]
