"""Shortest collision-free paths through the free space around an object (base frame, metres).

A voxel grid covers the object's bounding box (and any points the caller needs inside it, e.g. the flange
origin) plus a margin, from the floor up. A voxel is *blocked* when its centre lies inside the object, within
the clearance of its surface, or within the clearance of the floor. Free voxels are joined to their 26
neighbours with Euclidean edge weights, and Dijkstra (``scipy.sparse.csgraph``) gives the grid distance from
a source point to every free voxel. A query point (a source or a target, e.g. a contact on the surface) is
joined to the free voxels within a few voxels of it that it can see (a ray cast against the mesh), so points
on the surface, in free space or in narrow places are all handled the same way.

The grid path is then shortened by line-of-sight shortcuts (ray casts against the exact mesh): from the
source, jump to the farthest path vertex that is visible, and repeat. A point in plain sight of the source
therefore gets exactly its straight-line distance, and other paths wrap tightly around the object.

Guarantees: grid edges keep at least ``clearance`` (raised to half a voxel diagonal when smaller, so that no
edge between two free voxel centres can cut the mesh) from the surface; shortcut segments only avoid crossing
the mesh (they may graze it), and stay above the floor because all their end points do.
"""

from __future__ import annotations

import math

import numpy as np
import trimesh
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

# Largest number of voxels of a grid; a finer requested voxel is coarsened to stay under it (memory and time
# of the graph search grow linearly with it: ~0.3 s per 10^5 free voxels on one core).
MAX_CELLS = 400_000
# Ray casts (embree, float32) are trusted to this distance, metres: a hit this close to a segment's end
# does not block it, and rays start this far along the segment so that a point on the surface sees out.
RAY_TOL = 1e-5
# The trajectory stage's skeleton grid (pg_traj.initialize builds its initial fingers in it), here so that the
# grasp stage's contact filter (pg_grasp.sampling.FingerModel) judges a finger with the same grid.
SKELETON_VOXEL = 0.002  # m
SKELETON_CLEARANCE = 0.001  # m kept from the offset collision surface by grid paths

_NEIGHBOURS = np.array(
    [(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1) if (i, j, k) > (0, 0, 0)], dtype=int
)  # 13 half-neighbourhood offsets: each undirected grid edge once


class FreeSpace:
    """Blocked/free voxel grid around ``mesh_base`` (in the base frame, metres).

    ``voxel`` edge (m), ``margin`` (m) added around the bounding box of the object and of ``include``
    (points that must lie inside the grid, e.g. the flange origin), ``clearance`` (m) kept from the object
    and the floor by grid paths. The grid starts at the floor (``floor_z``, base frame z).
    """

    def __init__(
        self,
        mesh_base: trimesh.Trimesh,
        floor_z: float = 0.0,
        voxel: float = 0.002,
        margin: float = 0.01,
        clearance: float = 0.001,
        include: np.ndarray | None = None,
        max_cells: int = MAX_CELLS,
    ) -> None:
        if voxel <= 0 or margin < 0 or clearance < 0:
            raise ValueError(f"voxel must be > 0, margin and clearance ≥ 0 (got {voxel}, {margin}, {clearance})")
        self.mesh = mesh_base
        self.floor_z = float(floor_z)
        pts = np.asarray(mesh_base.vertices, dtype=float)
        if include is not None:
            pts = np.vstack([pts, np.asarray(include, dtype=float).reshape(-1, 3)])
        lo = pts.min(axis=0) - margin
        hi = pts.max(axis=0) + margin
        lo[2] = max(lo[2], self.floor_z)
        hi[2] = max(hi[2], lo[2] + voxel)
        volume = float(np.prod(hi - lo))
        self.voxel = float(max(voxel, (volume / max_cells) ** (1.0 / 3.0)))
        self.shape = tuple(int(s) for s in np.maximum(np.ceil((hi - lo) / self.voxel), 1).astype(int))
        self.origin = lo  # corner of voxel (0, 0, 0)
        half_diag = math.sqrt(3.0) / 2.0 * self.voxel
        # Any point of a 26-neighbour edge is within half a diagonal of one of its ends.
        self.clearance = max(float(clearance), half_diag)
        self.free = self._free_mask(half_diag)
        self.node = np.full(self.shape, -1, dtype=np.int64)
        self.node[self.free] = np.arange(int(self.free.sum()))
        self.centres = self.centre(np.argwhere(self.free))  # (n_free, 3) base frame
        self._edges = self._grid_edges()
        # Query points connect to free voxels up to this far away (a free voxel lies within it of any point
        # of an exposed surface, see _free_mask).
        self.reach = self._block_distance + 2.0 * self.voxel
        r = math.ceil(self.reach / self.voxel)
        offs = np.array(np.meshgrid(*[np.arange(-r, r + 1)] * 3, indexing="ij")).reshape(3, -1).T
        self._stencil = offs[np.linalg.norm(offs, axis=1) * self.voxel <= self.reach]

    # ---- grid geometry -------------------------------------------------------------------------------

    def centre(self, ijk: np.ndarray) -> np.ndarray:
        """Voxel indices (..., 3) → centres (..., 3), base frame."""
        return self.origin + (np.asarray(ijk) + 0.5) * self.voxel

    def index(self, points: np.ndarray) -> np.ndarray:
        """Points (..., 3) → indices of the voxels holding them (may lie outside the grid)."""
        return np.floor((np.asarray(points) - self.origin) / self.voxel).astype(np.int64)

    def _surface_samples(self, spacing: float) -> np.ndarray:
        """Points on every face, no surface point farther than ``spacing`` from one (barycentric lattices)."""
        tri = self.mesh.triangles
        edge = np.max(np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2), axis=1)
        steps = np.maximum(np.ceil(edge / spacing).astype(int), 1)
        out = [self.mesh.vertices]
        for k in np.unique(steps):
            a, b = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
            keep = a + b <= k
            bary = np.stack([a[keep], b[keep], k - a[keep] - b[keep]], axis=1) / k  # (P, 3)
            out.append(np.einsum("pj,fjc->fpc", bary, tri[steps == k]).reshape(-1, 3))
        return np.vstack(out)

    def _free_mask(self, half_diag: float) -> np.ndarray:
        """Free voxels: centre farther than the clearance from the surface, outside the object, above the floor."""
        spacing = self.voxel / 4.0
        surf = np.zeros(self.shape, dtype=bool)
        ijk = self.index(self._surface_samples(spacing))
        inside_grid = np.all((ijk >= 0) & (ijk < self.shape), axis=1)
        surf[tuple(ijk[inside_grid].T)] = True
        # Distance from a voxel centre to the nearest surface-holding voxel's centre; the true distance to the
        # surface is at least this minus half a diagonal minus the sample spacing.
        dist = ndimage.distance_transform_edt(~surf, sampling=self.voxel)
        self._block_distance = self.clearance + half_diag + spacing
        near = dist <= self._block_distance
        # Away from the surface band every 26-connected region is wholly inside or wholly outside the object:
        # classify each by a few of its voxels.
        labels, n = ndimage.label(~near, structure=np.ones((3, 3, 3), dtype=bool))
        inside = np.zeros(n + 1, dtype=bool)
        if n:
            flat = labels.ravel()
            order = np.argsort(flat, kind="stable")
            starts = np.searchsorted(flat[order], np.arange(1, n + 1))
            ends = np.searchsorted(flat[order], np.arange(1, n + 1), side="right")
            reps, owner = [], []
            for lab, (s, e) in enumerate(zip(starts, ends), start=1):
                pick = order[s:e][np.linspace(0, e - s - 1, min(5, e - s)).astype(int)]
                reps.append(pick)
                owner.append(np.full(len(pick), lab))
            reps, owner = np.concatenate(reps), np.concatenate(owner)
            votes = self.mesh.contains(self.centre(np.array(np.unravel_index(reps, self.shape)).T))
            inside[1:] = (
                np.bincount(owner, weights=votes, minlength=n + 1)[1:] * 2 > np.bincount(owner, minlength=n + 1)[1:]
            )
        z = self.origin[2] + (np.arange(self.shape[2]) + 0.5) * self.voxel
        above_floor = (z >= self.floor_z + self.clearance)[None, None, :]
        return ~near & ~inside[labels] & above_floor

    def _grid_edges(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Undirected 26-neighbour edges between free voxels: (from node, to node, length m)."""
        rows, cols, w = [], [], []
        for off in _NEIGHBOURS:
            src = tuple(slice(max(0, -o), s - max(0, o)) for o, s in zip(off, self.shape))
            dst = tuple(slice(max(0, o), s - max(0, -o)) for o, s in zip(off, self.shape))
            a, b = self.node[src], self.node[dst]
            ok = (a >= 0) & (b >= 0)
            rows.append(a[ok])
            cols.append(b[ok])
            w.append(np.full(int(ok.sum()), self.voxel * float(np.linalg.norm(off))))
        return np.concatenate(rows), np.concatenate(cols), np.concatenate(w)

    # ---- visibility ------------------------------------------------------------------------------------

    def visible(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """(K,) True where the segment a→b (K, 3 each, base frame) crosses neither the object's surface nor
        the floor.

        A hit within ``RAY_TOL`` of either end does not count, so a point on the surface sees the outside.
        """
        a = np.asarray(a, dtype=float).reshape(-1, 3)
        b = np.asarray(b, dtype=float).reshape(-1, 3)
        d = b - a
        length = np.linalg.norm(d, axis=1)
        above = (a[:, 2] >= self.floor_z - RAY_TOL) & (b[:, 2] >= self.floor_z - RAY_TOL)
        out = above & (length <= 2 * RAY_TOL)
        todo = np.flatnonzero(above & ~out)
        if len(todo) == 0:
            return out
        u = d[todo] / length[todo, None]
        origins = a[todo] + RAY_TOL * u
        _, ray, loc = self.mesh.ray.intersects_id(origins, u, multiple_hits=False, return_locations=True)
        hit_t = np.full(len(todo), np.inf)
        if len(ray):
            hit_t[ray] = np.einsum("ij,ij->i", loc - origins[ray], u[ray])
        out[todo] = hit_t >= length[todo] - 2 * RAY_TOL
        return out

    def _attach(self, points: np.ndarray, cost: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Join query points to the visible free voxels near them.

        Returns pairs (point index, node, segment length m). With ``cost`` (per node, m) only the pair of
        least cost + length per point is kept, pairs of infinite cost are dropped.
        """
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        cells = self.index(points)[:, None, :] + self._stencil[None, :, :]  # (K, S, 3)
        ok = np.all((cells >= 0) & (cells < self.shape), axis=2)
        node = np.full(ok.shape, -1, dtype=np.int64)
        node[ok] = self.node[tuple(cells[ok].T)]
        pi, si = np.nonzero(node >= 0)
        nd = node[pi, si]
        seg = np.linalg.norm(self.centres[nd] - points[pi], axis=1)
        keep = seg <= self.reach
        if cost is not None:
            keep &= np.isfinite(cost[nd])
        pi, nd, seg = pi[keep], nd[keep], seg[keep]
        if cost is not None:
            # Cast rays in order of total cost and keep each point's first visible pair.
            order = np.lexsort((cost[nd] + seg, pi))
            pi, nd, seg = pi[order], nd[order], seg[order]
            chosen = np.zeros(len(points), dtype=bool)
            best = np.full(len(points), -1, dtype=np.int64)
            rank = np.arange(len(pi)) - np.searchsorted(pi, pi)  # position within each point's list
            batch = 4
            lo = 0
            while True:
                sel = np.flatnonzero((rank >= lo) & (rank < lo + batch) & ~chosen[pi])
                if len(sel) == 0:
                    break
                vis = self.visible(self.centres[nd[sel]], points[pi[sel]])
                sel = sel[vis]
                # First visible per point: sel is sorted by (point, rank).
                first = sel[np.unique(pi[sel], return_index=True)[1]]
                best[pi[first]] = first
                chosen[pi[first]] = True
                lo += batch
                batch *= 2
            hit = best[best >= 0]
            return pi[hit], nd[hit], seg[hit]
        vis = self.visible(self.centres[nd], points[pi])
        return pi[vis], nd[vis], seg[vis]

    # ---- queries ----------------------------------------------------------------------------------------

    def from_source(self, point: np.ndarray) -> SourceField:
        """Shortest grid distances from ``point`` (base frame) to every free voxel.

        The point should lie inside the grid (pass it in ``include``): from outside it only reaches what it
        sees directly.
        """
        point = np.asarray(point, dtype=float).reshape(3)
        _, nd, seg = self._attach(point[None], None)
        seg = np.maximum(seg, 1e-12)  # a sparse graph drops zero-weight edges
        n = len(self.centres)
        rows, cols, w = self._edges
        rows = np.concatenate([rows, np.full(len(nd), n)])
        cols = np.concatenate([cols, nd])
        w = np.concatenate([w, seg])
        graph = coo_matrix((w, (rows, cols)), shape=(n + 1, n + 1)).tocsr()
        dist, pred = dijkstra(graph, directed=False, indices=n, return_predecessors=True)
        return SourceField(self, point, dist[:n], pred[:n], n)


class SourceField:
    """Shortest collision-free paths from one source point (base frame) through a :class:`FreeSpace`."""

    def __init__(self, space: FreeSpace, source: np.ndarray, dist: np.ndarray, pred: np.ndarray, source_node: int):
        self.space = space
        self.source = source
        self.dist = dist  # (n_free,) m, grid distance; inf where not connected
        self.pred = pred  # (n_free,) predecessor node; source_node for voxels joined to the source
        self.source_node = source_node

    def connected(self, points: np.ndarray) -> np.ndarray:
        """(K,) True where a collision-free path joins the source to each point (K, 3)."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        out = self.space.visible(np.repeat(self.source[None], len(points), axis=0), points)
        rest = np.flatnonzero(~out)
        if len(rest):
            pi, _, _ = self.space._attach(points[rest], self.dist)
            out[rest[pi]] = True
        return out

    def paths(self, points: np.ndarray) -> list[np.ndarray | None]:
        """Shortest path (L, 3), base frame, from the source to each point; None where not connected."""
        points = np.asarray(points, dtype=float).reshape(-1, 3)
        k = len(points)
        out: list[np.ndarray | None] = [None] * k
        direct = self.space.visible(np.repeat(self.source[None], k, axis=0), points)
        for i in np.flatnonzero(direct):
            out[i] = np.stack([self.source, points[i]])
        rest = np.flatnonzero(~direct)
        if len(rest) == 0:
            return out
        pi, nd, _ = self.space._attach(points[rest], self.dist)
        chains = self._chains(nd)
        verts = [np.vstack([self.source, self.space.centres[c], points[rest[p]]]) for p, c in zip(pi, chains)]
        for p, v in zip(pi, self._shortcut(verts)):
            out[rest[p]] = v
        return out

    def length_to(self, points: np.ndarray) -> np.ndarray:
        """(K,) length (m) of the shortest collision-free path to each point (K, 3); inf where not connected."""
        return np.array([np.inf if p is None else _polyline_length(p) for p in self.paths(points)])

    def path_to(self, point: np.ndarray) -> np.ndarray:
        """Shortest collision-free polyline (L, 3), base frame, from the source to ``point``.

        Raises ValueError when no collision-free path reaches the point.
        """
        path = self.paths(np.asarray(point, dtype=float).reshape(1, 3))[0]
        if path is None:
            raise ValueError(
                f"no collision-free path from {self.source.round(4).tolist()} to {np.round(point, 4).tolist()}"
            )
        return path

    def _chains(self, nodes: np.ndarray) -> list[np.ndarray]:
        """Grid nodes from the source's first voxel to each of ``nodes`` (predecessor walks, all at once)."""
        walk = [nodes.astype(np.int64)]
        cur = walk[0]
        while np.any(cur != self.source_node):
            nxt = np.where(cur == self.source_node, self.source_node, self.pred[np.minimum(cur, len(self.pred) - 1)])
            walk.append(nxt)
            cur = nxt
        table = np.stack(walk, axis=1)  # (K, depth), padded with source_node
        return [row[row != self.source_node][::-1] for row in table]

    def _shortcut(self, verts: list[np.ndarray]) -> list[np.ndarray]:
        """Greedy line-of-sight shortening: from each kept vertex jump to the farthest visible later vertex.

        Batched over all polylines: each round casts, for every unfinished polyline, rays from its current
        vertex to all later ones.
        """
        anchor = [0] * len(verts)
        kept = [[0] for _ in verts]
        active = [i for i, v in enumerate(verts) if len(v) > 2]
        for i, v in enumerate(verts):
            if len(v) <= 2:
                kept[i] = list(range(len(v)))
        while active:
            counts = np.array([len(verts[i]) - anchor[i] - 1 for i in active])
            starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
            later = np.concatenate([np.arange(anchor[i] + 1, len(verts[i])) for i in active])
            a = np.vstack([np.repeat(verts[i][anchor[i]][None], c, axis=0) for i, c in zip(active, counts)])
            b = np.vstack([verts[i][anchor[i] + 1 :] for i in active])
            vis = self.space.visible(a, b)
            # The next vertex is always reachable (a grid edge or the final join), hence the floor of anchor + 1.
            far = np.maximum.reduceat(np.where(vis, later, -1), starts)
            still = []
            for i, j in zip(active, far):
                j = max(int(j), anchor[i] + 1)
                kept[i].append(j)
                anchor[i] = j
                if j < len(verts[i]) - 1:
                    still.append(i)
            active = still
        return [v[k] for v, k in zip(verts, kept)]


def _polyline_length(p: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())
