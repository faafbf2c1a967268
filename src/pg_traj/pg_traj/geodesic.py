"""The collision surface of an object and approximate geodesic distances on it.

The object is offset outward by ``offset`` (a safety margin, half the printer's resolution in the paper)
and isotropically remeshed so that its edges are nearly equal; the result is the surface every collision
test of the trajectory stage uses. Geodesic distances between surface points are approximated by shortest
paths on the vertex graph of that mesh (its edges plus, for each edge, the diagonal between the two
opposite vertices: with them a graph path can head in twice as many directions, which brings the error on
a sphere from ~10 % down to ~2 %), precomputed for all vertex pairs and stored as float32. A query is
distance to a nearby vertex + table lookup + distance from a nearby vertex, minimised over the three
nearest vertices of each point (nine combinations: with only the nearest vertex the error at short range
is as large as an edge).

Frames: everything here is in the object frame (``Scene.mesh_object``), metres; the surface is rigidly
carried into the base frame by ``Scene.T_base_object`` (offsets and geodesics are invariant under that).

Memory: the table is N² float32. ``MAX_VERTICES`` = 6000 caps it at 144 MB; when the authors' edge length
clamp(0.02 × largest extent, 0.5 mm, 3 mm) would need more vertices, the edge length grows to fit.

The surface and its table are cached on disk (``$PG_CACHE_DIR``, default ``~/.cache/passive-gripper``),
keyed by :func:`pg_core.mesh.mesh_hash` of the object mesh and the parameters.
"""

from __future__ import annotations

import hashlib
import math
import time
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree
from skimage.measure import marching_cubes

from pg_core.cache import load_cached, store_cached
from pg_core.mesh import mesh_hash
from pg_traj.bvh import mesh_bvh, signed_distance_grid

MAX_VERTICES = 6000
MC_VOXEL = 0.001  # m: the authors' marching-cubes grid for the offset
MC_MAX_NODES = 6_000_000  # the grid coarsens for large objects to stay under this many nodes
REMESH_ITERATIONS = 5
CACHE_VERSION = 1


def cache_key(mesh: trimesh.Trimesh, *params: object) -> str:
    """A file-name-safe key of a mesh and parameters."""
    digest = hashlib.sha256(mesh_hash(mesh).encode())
    digest.update(repr((CACHE_VERSION, *params)).encode())
    return digest.hexdigest()[:24]


@dataclass
class OffsetSurface:
    """The remeshed offset surface (object frame) and its all-pairs geodesic table."""

    vertices: np.ndarray  # (N, 3) m
    faces: np.ndarray  # (F, 3)
    table: np.ndarray  # (N, N) float32, m: shortest vertex-graph paths
    offset: float  # m
    edge_length: float  # m, the remeshing target
    build_s: float = 0.0  # seconds spent building (0 when loaded from the cache)

    @property
    def mesh(self) -> trimesh.Trimesh:
        return trimesh.Trimesh(self.vertices, self.faces, process=False)

    def nearest_vertices(self, points: np.ndarray, k: int = 3) -> tuple[np.ndarray, np.ndarray]:
        """Indices of and distances (m) to the ``k`` nearest vertices, (K, k) each, for (K, 3) points."""
        d, i = cKDTree(self.vertices).query(np.asarray(points, dtype=float).reshape(-1, 3), k=k)
        return i.reshape(len(d), k), d.reshape(len(d), k)

    def distance(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Approximate geodesic distances (K,) between surface points a[k] and b[k] ((K, 3) each), metres."""
        ia, da = self.nearest_vertices(a)
        ib, db = self.nearest_vertices(b)
        via = da[:, :, None] + self.table[ia[:, :, None], ib[:, None, :]].astype(np.float64) + db[:, None, :]
        return via.min(axis=(1, 2))


def target_edge_length(mesh: trimesh.Trimesh, max_vertices: int = MAX_VERTICES) -> float:
    """The authors' clamp(0.02 × largest extent, 0.5 mm, 3 mm), lengthened so that about ``max_vertices``
    vertices cover the surface when it would need more (a closed mesh of equilateral triangles with edge e
    has about area / (√3/2 · e²) vertices)."""
    extent = float(np.max(mesh.extents))
    edge = min(max(0.02 * extent, 0.0005), 0.003)
    needed = mesh.area / (math.sqrt(3) / 2 * edge * edge)
    if needed > max_vertices:
        edge = math.sqrt(mesh.area / (math.sqrt(3) / 2 * max_vertices))
    return edge


def offset_mesh(mesh: trimesh.Trimesh, offset: float, voxel: float = MC_VOXEL) -> trimesh.Trimesh:
    """The surface at distance ``offset`` (m) outside a closed mesh: marching cubes of its signed distance
    on a grid of ``voxel`` (coarsened to at most ``MC_MAX_NODES`` nodes). ``offset`` = 0 returns the mesh."""
    if offset <= 0:
        return mesh.copy()
    pad = offset + 3 * voxel
    # Shift the grid off round numbers: a surface through grid nodes gives marching cubes zero-area faces.
    lo = mesh.bounds[0] - pad - 0.3719 * voxel
    size = mesh.extents + 2 * pad
    voxel = max(voxel, float(np.prod(size) / MC_MAX_NODES) ** (1 / 3))
    shape = tuple(int(s) for s in np.ceil(size / voxel).astype(int) + 1)
    sdf = signed_distance_grid(mesh_bvh(mesh), lo, voxel, shape, band=offset + 2 * voxel)
    verts, faces, _, _ = marching_cubes(sdf, level=offset, spacing=(voxel,) * 3)
    out = trimesh.Trimesh(verts + lo, faces, process=True)
    # Faces that merging collapsed onto an edge (repeated corners) go; thin but proper faces stay, as
    # removing them would open holes.
    f = out.faces
    out.update_faces((f[:, 0] != f[:, 1]) & (f[:, 1] != f[:, 2]) & (f[:, 2] != f[:, 0]))
    out.remove_unreferenced_vertices()
    out = outer_shell(out)
    if out.volume < 0:
        out.invert()
    return out


def outer_shell(surface: trimesh.Trimesh) -> trimesh.Trimesh:
    """The piece of a closed offset surface that bounds it from the outside.

    An outward offset of one solid is one solid, but where it closes the mouth of a hole that widens
    inside (a narrow channel into a cavity, the small gaps of a figurine) the cavity stays as a shell of
    its own inside. Nothing from outside can reach it, so for collisions the offset solid is what the
    outer piece encloses; the outer piece encloses every other, hence the most volume.
    """
    pieces = surface.split(only_watertight=False)
    if len(pieces) <= 1:
        return surface
    return max(pieces, key=lambda piece: abs(piece.volume))


def remesh(mesh: trimesh.Trimesh, edge: float, max_vertices: int = MAX_VERTICES) -> tuple[trimesh.Trimesh, float]:
    """Isotropic remeshing (Botsch & Kobbelt, gpytoolbox) to edge length ``edge``; retried with longer edges
    while the result has more than ``max_vertices`` vertices. Returns the mesh and the edge length used."""
    import gpytoolbox  # only here: importing it costs ~1 s and prints deprecation warnings

    for _ in range(4):
        v, f = gpytoolbox.remesh_botsch(
            np.asarray(mesh.vertices, dtype=np.float64),
            np.asarray(mesh.faces, dtype=np.int32),
            REMESH_ITERATIONS,
            edge,
            True,
        )
        out = trimesh.Trimesh(v, f, process=True)
        if len(out.vertices) <= max_vertices:
            break
        edge *= 1.03 * math.sqrt(len(out.vertices) / max_vertices)
    if not out.is_watertight:
        trimesh.repair.fill_holes(out)
    if not out.is_watertight:
        raise ValueError(f"the remeshed offset surface is not closed ({len(out.faces)} faces, edge {edge:.4g} m)")
    trimesh.repair.fix_normals(out)
    return out, edge


def graph_edges(faces: np.ndarray) -> np.ndarray:
    """(E, 2) undirected vertex pairs: the mesh edges and, across each edge, its two opposite vertices."""
    f = np.asarray(faces, dtype=np.int64)
    edges = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    opposite = np.concatenate([f[:, 2], f[:, 0], f[:, 1]])
    key = np.sort(edges, axis=1)
    order = np.lexsort((key[:, 1], key[:, 0]))
    key, opposite = key[order], opposite[order]
    # In a closed manifold mesh every edge appears twice in a row after sorting: pair their opposite vertices.
    same = np.all(key[1:] == key[:-1], axis=1)
    diagonals = np.stack([opposite[:-1][same], opposite[1:][same]], axis=1)
    pairs = np.sort(np.concatenate([key, diagonals]), axis=1)
    pairs = pairs[pairs[:, 0] != pairs[:, 1]]
    return np.unique(pairs, axis=0)


def all_pairs_geodesics(vertices: np.ndarray, faces: np.ndarray, chunk: int = 512) -> np.ndarray:
    """(N, N) float32 shortest-path lengths (m) on the graph of :func:`graph_edges`, by Dijkstra from every
    vertex (in chunks so that only ``chunk`` float64 rows exist at a time)."""
    v = np.asarray(vertices, dtype=float)
    e = graph_edges(faces)
    w = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
    n = len(v)
    graph = coo_matrix((w, (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    out = np.empty((n, n), dtype=np.float32)
    for s in range(0, n, chunk):
        out[s : s + chunk] = dijkstra(graph, directed=False, indices=np.arange(s, min(n, s + chunk)))
    return out


def offset_surface(
    mesh_object: trimesh.Trimesh,
    offset: float,
    max_vertices: int = MAX_VERTICES,
    edge_length: float | None = None,
    use_cache: bool = True,
    mc_voxel: float = MC_VOXEL,
) -> OffsetSurface:
    """The offset, remeshed collision surface of ``mesh_object`` (object frame) with its geodesic table.

    ``edge_length`` (m) overrides :func:`target_edge_length`; ``mc_voxel`` (m) is the marching-cubes grid
    of the offset. Raises ValueError when the result is not a
    closed surface or is disconnected (an unreachable pair would have an infinite geodesic).
    """
    edge = edge_length if edge_length is not None else target_edge_length(mesh_object, max_vertices)
    name = "surface-" + cache_key(
        mesh_object, round(float(offset), 9), int(max_vertices), round(float(edge), 9), round(float(mc_voxel), 9)
    )
    if use_cache and (hit := load_cached(name)) is not None:
        return OffsetSurface(hit["vertices"], hit["faces"], hit["table"], float(offset), float(hit["edge"]))
    start = time.perf_counter()
    shell = offset_mesh(mesh_object, offset, mc_voxel)
    surface, edge = remesh(shell, edge, max_vertices)
    table = all_pairs_geodesics(surface.vertices, surface.faces)
    if not np.all(np.isfinite(table)):
        raise ValueError(
            f"the remeshed offset surface (edge {edge:.4g} m) falls apart into several pieces: geodesics "
            "between them are undefined"
        )
    out = OffsetSurface(
        np.asarray(surface.vertices), np.asarray(surface.faces, dtype=np.int64), table, float(offset), float(edge)
    )
    out.build_s = time.perf_counter() - start
    if use_cache:
        store_cached(name, vertices=out.vertices, faces=out.faces, table=out.table, edge=np.array(edge))
    return out
