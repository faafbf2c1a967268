"""A bounding-volume hierarchy over a triangle mesh, with the queries the trajectory optimizer needs.

Everything is numba-compiled because the objective evaluates thousands of segments per call: Python-level
ray casting (trimesh/embree) costs a fixed ~50 µs per call plus a re-cast per extra hit, which the profile
showed to dominate. All inputs and outputs are in the mesh's own frame and units (metres here).

Queries (all ``@njit`` functions taking a :class:`Bvh`'s arrays, so other kernels can call them; the
objective's segment crossings use :mod:`pg_traj.triangle_grid`, which shares :func:`tri_hit`):
- :func:`first_hit` — the nearest crossing along a ray; tells inside from outside on a closed mesh.
- :func:`closest_distance` — unsigned distance to the surface (bounded search).
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np
import trimesh

LEAF_SIZE = 4
STACK = 64  # deeper than any tree built from < 2^60 triangles with median splits


@dataclass
class Bvh:
    """Flattened tree. Node ``i`` has box ``lo[i]``–``hi[i]``; an inner node (``count[i] == 0``) has
    children ``left[i]`` and ``right[i]``; a leaf holds triangles ``first[i] : first[i] + count[i]`` of the
    reordered arrays ``v0``, ``e1``, ``e2`` (corner, edges), ``normal`` (unit, outward for an outward-oriented
    mesh) and ``face`` (index of the triangle in the input mesh)."""

    lo: np.ndarray
    hi: np.ndarray
    left: np.ndarray
    right: np.ndarray
    first: np.ndarray
    count: np.ndarray
    v0: np.ndarray
    e1: np.ndarray
    e2: np.ndarray
    normal: np.ndarray
    face: np.ndarray

    @property
    def arrays(self) -> tuple:
        """The arrays in the order every kernel here takes them."""
        return (self.lo, self.hi, self.left, self.right, self.first, self.count, self.v0, self.e1, self.e2, self.normal)


def build_bvh(vertices: np.ndarray, faces: np.ndarray) -> Bvh:
    """Median-split BVH over the triangles ``vertices[faces]`` (any frame; queries use the same one)."""
    tri = np.asarray(vertices, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]
    if len(tri) == 0:
        raise ValueError("cannot build a BVH over an empty mesh")
    lo, hi, left, right, first, count, order = _build(tri)
    tri = tri[order]
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    n = np.cross(e1, e2)
    norm = np.linalg.norm(n, axis=1, keepdims=True)
    n = n / np.where(norm > 0, norm, 1.0)
    return Bvh(lo, hi, left, right, first, count, np.ascontiguousarray(tri[:, 0]), e1, e2, n, order.astype(np.int32))


def mesh_bvh(mesh: trimesh.Trimesh) -> Bvh:
    """BVH of a trimesh in its own frame."""
    return build_bvh(mesh.vertices, mesh.faces)


@nb.njit(cache=True)
def _build(tri):
    nf = tri.shape[0]
    cen = (tri[:, 0] + tri[:, 1] + tri[:, 2]) / 3.0
    tlo = np.empty((nf, 3))
    thi = np.empty((nf, 3))
    for f in range(nf):
        for k in range(3):
            tlo[f, k] = min(tri[f, 0, k], tri[f, 1, k], tri[f, 2, k])
            thi[f, k] = max(tri[f, 0, k], tri[f, 1, k], tri[f, 2, k])
    order = np.arange(nf)
    max_nodes = 2 * nf + 1
    lo = np.empty((max_nodes, 3))
    hi = np.empty((max_nodes, 3))
    left = np.full(max_nodes, -1, np.int32)
    right = np.full(max_nodes, -1, np.int32)
    first = np.zeros(max_nodes, np.int32)
    count = np.zeros(max_nodes, np.int32)
    # Work list of (node, start, end): children are numbered as they are created.
    stack = np.empty((max_nodes, 3), np.int64)
    stack[0, 0], stack[0, 1], stack[0, 2] = 0, 0, nf
    top = 1
    n_nodes = 1
    while top > 0:
        top -= 1
        node, s, e = stack[top, 0], stack[top, 1], stack[top, 2]
        for k in range(3):
            lo[node, k] = np.inf
            hi[node, k] = -np.inf
        clo = np.full(3, np.inf)
        chi = np.full(3, -np.inf)
        for i in range(s, e):
            f = order[i]
            for k in range(3):
                lo[node, k] = min(lo[node, k], tlo[f, k])
                hi[node, k] = max(hi[node, k], thi[f, k])
                clo[k] = min(clo[k], cen[f, k])
                chi[k] = max(chi[k], cen[f, k])
        if e - s <= LEAF_SIZE:
            first[node] = s
            count[node] = e - s
            continue
        axis = int(np.argmax(chi - clo))
        seg = order[s:e]
        idx = np.argsort(cen[seg, axis], kind="mergesort")
        order[s:e] = seg[idx]
        mid = (s + e) // 2
        a, b = n_nodes, n_nodes + 1
        n_nodes += 2
        left[node], right[node] = a, b
        stack[top, 0], stack[top, 1], stack[top, 2] = a, s, mid
        stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2] = b, mid, e
        top += 2
    return lo[:n_nodes], hi[:n_nodes], left[:n_nodes], right[:n_nodes], first[:n_nodes], count[:n_nodes], order


@nb.njit(cache=True, inline="always")
def tri_hit(v0, e1, e2, i, ox, oy, oz, dx, dy, dz):
    """Möller–Trumbore, two-sided. Returns (t, det); t = inf on a miss. det > 0 ⇔ d·normal < 0 (entering)."""
    px = dy * e2[i, 2] - dz * e2[i, 1]
    py = dz * e2[i, 0] - dx * e2[i, 2]
    pz = dx * e2[i, 1] - dy * e2[i, 0]
    det = e1[i, 0] * px + e1[i, 1] * py + e1[i, 2] * pz
    if det == 0.0:
        return np.inf, 0.0
    inv_det = 1.0 / det
    tx = ox - v0[i, 0]
    ty = oy - v0[i, 1]
    tz = oz - v0[i, 2]
    u = (tx * px + ty * py + tz * pz) * inv_det
    if u < 0.0 or u > 1.0:
        return np.inf, 0.0
    qx = ty * e1[i, 2] - tz * e1[i, 1]
    qy = tz * e1[i, 0] - tx * e1[i, 2]
    qz = tx * e1[i, 1] - ty * e1[i, 0]
    v = (dx * qx + dy * qy + dz * qz) * inv_det
    if v < 0.0 or u + v > 1.0:
        return np.inf, 0.0
    t = (e2[i, 0] * qx + e2[i, 1] * qy + e2[i, 2] * qz) * inv_det
    return t, det


@nb.njit(cache=True, inline="always")
def _inv(d):
    """1/d, or a huge finite stand-in for 1/0: slab products then never meet 0·inf, so no NaN to test for."""
    return 1.0 / d if d != 0.0 else 1e300


@nb.njit(cache=True, inline="always")
def _box_hit(lo, hi, node, ox, oy, oz, ix, iy, iz, tmax):
    """Slab test of the ray o + t·d (i = :func:`_inv` of d per axis) against a node's box for t in [0, tmax];
    branch-free (the segment queries of an objective evaluation run it tens of times each)."""
    a = (lo[node, 0] - ox) * ix
    b = (hi[node, 0] - ox) * ix
    t0 = min(a, b)
    t1 = max(a, b)
    a = (lo[node, 1] - oy) * iy
    b = (hi[node, 1] - oy) * iy
    t0 = max(t0, min(a, b))
    t1 = min(t1, max(a, b))
    a = (lo[node, 2] - oz) * iz
    b = (hi[node, 2] - oz) * iz
    t0 = max(t0, min(a, b))
    t1 = min(t1, max(a, b))
    return max(t0, 0.0) <= min(t1, tmax)


@nb.njit(cache=True)
def first_hit(lo, hi, left, right, first, count, v0, e1, e2, normal, o, d):
    """Nearest crossing of the ray o + t·d, t > 0: returns (t, reordered triangle or -1, entering)."""
    ox, oy, oz = o[0], o[1], o[2]
    dx, dy, dz = d[0], d[1], d[2]
    ix, iy, iz = _inv(dx), _inv(dy), _inv(dz)
    best = np.inf
    best_i = -1
    best_enter = False
    stack = np.empty(STACK, np.int64)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if not _box_hit(lo, hi, node, ox, oy, oz, ix, iy, iz, best):
            continue
        c = count[node]
        if c == 0:
            stack[top] = left[node]
            stack[top + 1] = right[node]
            top += 2
            continue
        for i in range(first[node], first[node] + c):
            t, det = tri_hit(v0, e1, e2, i, ox, oy, oz, dx, dy, dz)
            if t > 0.0 and t < best:
                best = t
                best_i = i
                best_enter = det > 0.0
    return best, best_i, best_enter


@nb.njit(cache=True)
def is_inside(lo, hi, left, right, first, count, v0, e1, e2, normal, p):
    """True when ``p`` is inside a closed, outward-oriented mesh: the first surface along a fixed ray is
    crossed outward."""
    # A fixed, irrational-looking direction: rays along it rarely run through mesh edges.
    d = np.empty(3)
    d[0], d[1], d[2] = 0.57730026, 0.57735027, 0.57740027
    _, i, enter = first_hit(lo, hi, left, right, first, count, v0, e1, e2, normal, p, d)
    return i >= 0 and not enter


@nb.njit(cache=True, inline="always")
def _point_triangle_sq(p, a, ab, ac):
    """Squared distance from p to the triangle (a, a + ab, a + ac) (Ericson, Real-Time Collision Detection 5.1.5)."""
    apx, apy, apz = p[0] - a[0], p[1] - a[1], p[2] - a[2]
    d1 = ab[0] * apx + ab[1] * apy + ab[2] * apz
    d2 = ac[0] * apx + ac[1] * apy + ac[2] * apz
    if d1 <= 0.0 and d2 <= 0.0:
        return apx * apx + apy * apy + apz * apz
    bpx, bpy, bpz = apx - ab[0], apy - ab[1], apz - ab[2]
    d3 = ab[0] * bpx + ab[1] * bpy + ab[2] * bpz
    d4 = ac[0] * bpx + ac[1] * bpy + ac[2] * bpz
    if d3 >= 0.0 and d4 <= d3:
        return bpx * bpx + bpy * bpy + bpz * bpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        v = d1 / (d1 - d3)
        x, y, z = apx - v * ab[0], apy - v * ab[1], apz - v * ab[2]
        return x * x + y * y + z * z
    cpx, cpy, cpz = apx - ac[0], apy - ac[1], apz - ac[2]
    d5 = ab[0] * cpx + ab[1] * cpy + ab[2] * cpz
    d6 = ac[0] * cpx + ac[1] * cpy + ac[2] * cpz
    if d6 >= 0.0 and d5 <= d6:
        return cpx * cpx + cpy * cpy + cpz * cpz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        w = d2 / (d2 - d6)
        x, y, z = apx - w * ac[0], apy - w * ac[1], apz - w * ac[2]
        return x * x + y * y + z * z
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        # On edge bc: p − (b + w (c − b)); b − a = ab, c − b = ac − ab
        x = bpx - w * (ac[0] - ab[0])
        y = bpy - w * (ac[1] - ab[1])
        z = bpz - w * (ac[2] - ab[2])
        return x * x + y * y + z * z
    denom = 1.0 / (va + vb + vc)
    v = vb * denom
    w = vc * denom
    x = apx - ab[0] * v - ac[0] * w
    y = apy - ab[1] * v - ac[1] * w
    z = apz - ab[2] * v - ac[2] * w
    return x * x + y * y + z * z


@nb.njit(cache=True, inline="always")
def _box_sq(lo, hi, node, p):
    s = 0.0
    for k in range(3):
        if p[k] < lo[node, k]:
            s += (lo[node, k] - p[k]) ** 2
        elif p[k] > hi[node, k]:
            s += (p[k] - hi[node, k]) ** 2
    return s


@nb.njit(cache=True)
def closest_distance(lo, hi, left, right, first, count, v0, e1, e2, normal, p, bound):
    """Unsigned distance from ``p`` to the surface, or ``bound`` when the surface is farther than that.
    Returns (distance, reordered triangle or -1)."""
    best = bound * bound
    best_i = -1
    stack = np.empty(STACK, np.int64)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if _box_sq(lo, hi, node, p) >= best:
            continue
        c = count[node]
        if c == 0:
            a, b = left[node], right[node]
            # Visit the nearer child first so the bound shrinks early.
            if _box_sq(lo, hi, a, p) < _box_sq(lo, hi, b, p):
                a, b = b, a
            stack[top] = a
            stack[top + 1] = b
            top += 2
            continue
        for i in range(first[node], first[node] + c):
            s = _point_triangle_sq(p, v0[i], e1[i], e2[i])
            if s < best:
                best = s
                best_i = i
    return np.sqrt(best), best_i


@nb.njit(cache=True)
def distances(lo, hi, left, right, first, count, v0, e1, e2, normal, points, bound):
    """:func:`closest_distance` for (N, 3) points; returns (N,) distances capped at ``bound``."""
    out = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        out[i] = closest_distance(lo, hi, left, right, first, count, v0, e1, e2, normal, points[i], bound)[0]
    return out


@nb.njit(cache=True)
def inside_flags(lo, hi, left, right, first, count, v0, e1, e2, normal, points):
    """:func:`is_inside` for (N, 3) points."""
    out = np.empty(points.shape[0], np.bool_)
    for i in range(points.shape[0]):
        out[i] = is_inside(lo, hi, left, right, first, count, v0, e1, e2, normal, points[i])
    return out


def grid_points(origin: np.ndarray, step: float, shape: tuple[int, int, int]) -> np.ndarray:
    """(nx·ny·nz, 3) node positions of a regular grid, C order (x slowest)."""
    axes = [origin[k] + step * np.arange(shape[k]) for k in range(3)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)


def signed_distance_grid(
    bvh: Bvh, origin: np.ndarray, step: float, shape: tuple[int, int, int], band: float
) -> np.ndarray:
    """Signed distance (negative inside) of a closed mesh at the nodes of a regular grid, clamped to ±band.

    Exact point–triangle distances everywhere; the sign comes from a ray test only for nodes nearer than two
    grid steps to the surface. The other nodes form regions that no surface crosses (two 6-neighbours both
    farther than a step from the surface cannot have the surface between them), so each region takes the sign
    of one of its nodes.
    """
    from scipy import ndimage

    pts = grid_points(np.asarray(origin, dtype=float), step, shape)
    dist = distances(*bvh.arrays, pts, band).reshape(shape)
    near = dist < 2.0 * step
    inside = np.zeros(shape, dtype=bool)
    flat_near = np.flatnonzero(near)
    inside.flat[flat_near] = inside_flags(*bvh.arrays, pts[flat_near])
    labels, n = ndimage.label(~near)
    if n:
        _, rep = np.unique(labels.ravel(), return_index=True)  # first node of each label (0 = the band)
        rep = rep[1:] if labels.flat[rep[0]] == 0 else rep
        region_inside = np.zeros(n + 1, dtype=bool)
        region_inside[labels.flat[rep]] = inside_flags(*bvh.arrays, pts[rep])
        far = ~near
        inside[far] = region_inside[labels[far]]
    return np.where(inside, -dist, dist).astype(np.float32)
