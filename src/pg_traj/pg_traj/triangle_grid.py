"""A uniform grid of triangle lists: every crossing of a short segment with the surface.

The objective's ray casts are short pieces of segments near the surface (what the culling grid's distance
bounds leave of them, a few millimetres) and nearly every one crosses it once: a BVH query descends from
the root for each (~40 box tests on a 10000-triangle surface), while a grid whose cells are about half an
edge long holds ~5 triangles per cell and a piece passes ~5 cells. Walking those cells (Amanatides & Woo's
traversal) and testing each triangle once (a per-query stamp) found the same crossings as the BVH query
it replaces (same triangle test, bit-identical objective values), in ~55 % of its time on pieces recorded
from the evaluation set's hardest candidates.

A triangle is listed in every cell that its bounding box (widened by ``LIST_EPS``) meets and whose centre
lies within half a cell diagonal's reach of its plane, so that a cell holding a point of the triangle
always lists it; a crossing point lies in a cell that the traversal visits. Triangle indices are the BVH's
reordered ones (its ``v0``, ``e1``, ``e2``), which the rest of the collision code uses.

Frame: the mesh's (the object frame), metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from pg_traj.bvh import Bvh, tri_hit

CELL_PER_EDGE = 0.55  # cell side / mean triangle edge (0.25-0.7 within a few % on the evaluation set)
MAX_CELLS = 4_000_000  # the cells grow to stay under this many
LIST_EPS = 1e-7  # m: listing margin against rounding in the traversal


@dataclass
class TriangleGrid:
    """Cells of side ``cell`` from ``origin`` (shape ``shape``); cell (i, j, k), flat index (i·ny + j)·nz + k,
    lists triangles ``tris[start[c] : start[c + 1]]``."""

    origin: np.ndarray  # (3,)
    cell: float
    shape: np.ndarray  # (3,) int64
    start: np.ndarray  # (cells + 1,) int32
    tris: np.ndarray  # int32

    @property
    def arrays(self) -> tuple:
        """(origin, cell, nx, ny, nz, start, tris): the grid as :func:`segment_hits_grid` takes it."""
        nx, ny, nz = (int(v) for v in self.shape)
        return self.origin, self.cell, nx, ny, nz, self.start, self.tris


def triangle_grid(bvh: Bvh, cell: float | None = None) -> TriangleGrid:
    """The grid over the BVH's triangles; ``cell`` defaults to ``CELL_PER_EDGE`` × the mean edge length."""
    corners = np.concatenate([bvh.v0, bvh.v0 + bvh.e1, bvh.v0 + bvh.e2])
    if cell is None:
        edges = np.linalg.norm(np.concatenate([bvh.e1, bvh.e2, bvh.e2 - bvh.e1]), axis=1)
        cell = CELL_PER_EDGE * float(edges.mean())
    lo = corners.min(axis=0) - 2 * LIST_EPS
    size = corners.max(axis=0) + 2 * LIST_EPS - lo
    cell = max(float(cell), float(np.prod(size) / MAX_CELLS) ** (1 / 3))
    shape = np.maximum(np.ceil(size / cell).astype(np.int64), 1)
    while np.prod(shape) > MAX_CELLS:  # the rounding up of the cell counts
        cell *= 1.01
        shape = np.maximum(np.ceil(size / cell).astype(np.int64), 1)
    start, tris = _lists(bvh.v0, bvh.e1, bvh.e2, lo, cell, shape)
    return TriangleGrid(lo, cell, shape, start, tris)


@nb.njit(cache=True)
def _lists(v0, e1, e2, lo, cell, shape):
    """CSR lists (start, tris) of the triangles per cell: counted in a first pass, filled in a second."""
    nx, ny, nz = shape[0], shape[1], shape[2]
    n_cells = nx * ny * nz
    counts = np.zeros(n_cells, np.int64)
    start = np.zeros(n_cells + 1, np.int32)
    tris = np.empty(0, np.int32)
    fill = np.empty(0, np.int64)
    mn = np.empty(3, np.int64)
    mx = np.empty(3, np.int64)
    for sweep in range(2):
        if sweep == 1:
            for c in range(n_cells):
                start[c + 1] = start[c] + counts[c]
            tris = np.empty(start[n_cells], np.int32)
            fill = start[:n_cells].astype(np.int64)
        for t in range(v0.shape[0]):
            for k in range(3):
                a = v0[t, k]
                b = a + e1[t, k]
                c = a + e2[t, k]
                mn[k] = max(0, math.floor((min(a, b, c) - LIST_EPS - lo[k]) / cell))
                mx[k] = min(shape[k] - 1, math.floor((max(a, b, c) + LIST_EPS - lo[k]) / cell))
            # The plane test: |n·(centre − v0)| within the box's support along n (plus the margin).
            px = e1[t, 1] * e2[t, 2] - e1[t, 2] * e2[t, 1]
            py = e1[t, 2] * e2[t, 0] - e1[t, 0] * e2[t, 2]
            pz = e1[t, 0] * e2[t, 1] - e1[t, 1] * e2[t, 0]
            reach = (0.5 * cell + LIST_EPS) * (abs(px) + abs(py) + abs(pz))
            for i in range(mn[0], mx[0] + 1):
                for j in range(mn[1], mx[1] + 1):
                    for k in range(mn[2], mx[2] + 1):
                        cx = lo[0] + (i + 0.5) * cell - v0[t, 0]
                        cy = lo[1] + (j + 0.5) * cell - v0[t, 1]
                        cz = lo[2] + (k + 0.5) * cell - v0[t, 2]
                        if abs(px * cx + py * cy + pz * cz) > reach:
                            continue
                        ci = (i * ny + j) * nz + k
                        if sweep == 0:
                            counts[ci] += 1
                        else:
                            tris[fill[ci]] = t
                            fill[ci] += 1
    return start, tris


@nb.njit(cache=True, inline="always")
def grid_scratch(n_triangles):
    """The stamp buffer :func:`segment_hits_grid` takes: one per thread, reused over its queries.
    stamp[t] = the query that last tested triangle t (queries count from 1; int32, half the cache footprint,
    so fewer than 2³¹ queries per buffer)."""
    return np.zeros(n_triangles, np.int32)


@nb.njit(cache=True, inline="always")
def _clip(o, d, lo, hi, t0, t1):
    """[t0, t1] ∩ {t: lo ≤ o + t·d ≤ hi} along one axis (empty: t0 > t1)."""
    if d == 0.0:
        return (t0, t1) if lo <= o <= hi else (1.0, 0.0)
    a = (lo - o) / d
    b = (hi - o) / d
    return max(t0, min(a, b)), min(t1, max(a, b))


@nb.njit(cache=True, inline="always")
def _axis_start(o, d, lo, index, cell):
    """(step ±1 or 0 when parallel, t of the next cell boundary, t between boundaries) along one axis of
    the traversal from cell ``index``."""
    if d == 0.0:
        return 0, 1e300, 1e300
    r = 1.0 / d
    if d > 0.0:
        return 1, (lo + (index + 1) * cell - o) * r, cell * r
    return -1, (lo + index * cell - o) * r, -cell * r


@nb.njit(cache=True)
def segment_hits_grid(
    origin, cell, nx, ny, nz, start, tris, v0, e1, e2, stamp, query, ox, oy, oz, bx, by, bz, out_t, out_tri, out_enter
):
    """All crossings of the segment (ox, oy, oz)→(bx, by, bz) with the surface, sorted along it.

    Writes the parameters t ∈ [0, 1) (point = o + t·(b − o)), the BVH-reordered triangle index and whether
    the segment enters there (goes against the outward normal) into the ``out_*`` buffers and returns the
    count (at most the buffer length; see :func:`sort_hits`). ``origin``, ``cell``, ``nx``, ``ny``, ``nz``,
    ``start``, ``tris``: :attr:`TriangleGrid.arrays`; ``v0``, ``e1``, ``e2``: the BVH's triangle arrays;
    ``stamp``: :func:`grid_scratch` of the triangle count, and ``query`` a number above every earlier
    query's with that buffer (the caller counts them).
    """
    dx, dy, dz = bx - ox, by - oy, bz - oz
    hx, hy, hz = origin[0] + nx * cell, origin[1] + ny * cell, origin[2] + nz * cell
    t1 = 1.0
    px, py, pz = ox, oy, oz
    if (
        min(ox, bx) < origin[0] or min(oy, by) < origin[1] or min(oz, bz) < origin[2]
        or max(ox, bx) > hx or max(oy, by) > hy or max(oz, bz) > hz
    ):  # fmt: skip
        t0 = 0.0
        t0, t1 = _clip(ox, dx, origin[0], hx, t0, t1)
        t0, t1 = _clip(oy, dy, origin[1], hy, t0, t1)
        t0, t1 = _clip(oz, dz, origin[2], hz, t0, t1)
        if t0 > t1:
            return 0
        px, py, pz = ox + t0 * dx, oy + t0 * dy, oz + t0 * dz
    # A start a rounding error off its cell is in the neighbour's list too (LIST_EPS).
    i = min(nx - 1, max(0, math.floor((px - origin[0]) / cell)))
    j = min(ny - 1, max(0, math.floor((py - origin[1]) / cell)))
    k = min(nz - 1, max(0, math.floor((pz - origin[2]) / cell)))
    si, tx, sx = _axis_start(ox, dx, origin[0], i, cell)
    sj, ty, sy = _axis_start(oy, dy, origin[1], j, cell)
    sk, tz, sz = _axis_start(oz, dz, origin[2], k, cell)
    cap = out_t.shape[0]
    n = 0
    c = (i * ny + j) * nz + k
    while True:
        for q in range(start[c], start[c + 1]):
            tri = tris[q]
            if stamp[tri] == query:
                continue
            stamp[tri] = query
            t, det = tri_hit(v0, e1, e2, tri, ox, oy, oz, dx, dy, dz)
            if t >= 0.0 and t < 1.0 and n < cap:
                out_t[n] = t
                out_tri[n] = tri
                out_enter[n] = det > 0.0
                n += 1
        # Into the neighbour across the nearest cell boundary, until past the segment's end or the grid.
        if tx <= ty and tx <= tz:
            if tx > t1:
                break
            i += si
            if i < 0 or i >= nx:
                break
            tx += sx
            c += si * ny * nz
        elif ty <= tz:
            if ty > t1:
                break
            j += sj
            if j < 0 or j >= ny:
                break
            ty += sy
            c += sj * nz
        else:
            if tz > t1:
                break
            k += sk
            if k < 0 or k >= nz:
                break
            tz += sz
            c += sk
    if n < 2:  # nearly always: nothing to sort or merge
        return n
    return sort_hits(out_t, out_tri, out_enter, n, math.sqrt(dx * dx + dy * dy + dz * dz))


@nb.njit(cache=True, inline="always")
def sort_hits(out_t, out_tri, out_enter, n, length):
    """Sorts the first ``n`` hits along the segment (``length`` m) and merges those at the same point with
    the same orientation (one crossing through an edge shared by two triangles); returns the count left."""
    # Insertion sort: a segment crosses the surface a handful of times at most.
    for i in range(1, n):
        t, f, en = out_t[i], out_tri[i], out_enter[i]
        j = i - 1
        while j >= 0 and out_t[j] > t:
            out_t[j + 1], out_tri[j + 1], out_enter[j + 1] = out_t[j], out_tri[j], out_enter[j]
            j -= 1
        out_t[j + 1], out_tri[j + 1], out_enter[j + 1] = t, f, en
    m = 0
    for i in range(n):
        if m > 0 and (out_t[i] - out_t[m - 1]) * length < 1e-9 and out_enter[i] == out_enter[m - 1]:
            continue
        out_t[m], out_tri[m], out_enter[m] = out_t[i], out_tri[i], out_enter[i]
        m += 1
    return m
