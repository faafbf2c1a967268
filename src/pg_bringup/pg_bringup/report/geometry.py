"""Mesh and primitive geometry for the report's pictures and its 3D view: pose application, decimation,
friction cones and discs. Units are whatever the caller's points are in (the report uses mm)."""

from __future__ import annotations

import math

import numpy as np
import trimesh


def apply_pose(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``points`` (…, 3) moved by the 4×4 ``pose`` (rotation, then translation)."""
    return points @ pose[:3, :3].T + pose[:3, 3]


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """A mesh of at most about ``max_faces`` faces by vertex clustering (vertices snapped to a grid and
    merged, collapsed faces dropped): coarse but fast, and it keeps the silhouette, which is what a
    picture needs. The cell grows until the budget is met."""
    if len(mesh.faces) <= max_faces:
        return mesh
    # Edge length of triangles that would tile the surface with max_faces faces.
    cell = math.sqrt(4.0 * mesh.area / (math.sqrt(3.0) * max_faces))
    v, f = mesh.vertices, mesh.faces
    for _ in range(8):
        cells = np.floor((v - v.min(axis=0)) / cell).astype(np.int64)
        span = cells.max(axis=0) + 1
        keys = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]  # one integer per cell: a 1-D unique
        _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
        centres = np.zeros((len(counts), 3))
        np.add.at(centres, inverse, v)
        centres /= counts[:, None]
        nf = inverse[f]
        nf = nf[(nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])]
        s = np.sort(nf, axis=1)
        n = len(counts)
        _, first = np.unique((s[:, 0] * n + s[:, 1]) * n + s[:, 2], return_index=True)  # one face per triple
        faces = nf[np.sort(first)]
        if len(faces) <= max_faces:
            break
        cell *= 1.3
    return trimesh.Trimesh(centres, faces, process=False)


def _basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to unit ``axis`` and to each other."""
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def _fan(centre: np.ndarray, rim: np.ndarray) -> np.ndarray:
    """(k, 3, 3) triangles from ``centre`` to consecutive points of the closed ``rim`` (k+1, 3)."""
    return np.stack([np.broadcast_to(centre, (len(rim) - 1, 3)), rim[:-1], rim[1:]], axis=1)


def _ring(centre: np.ndarray, axis: np.ndarray, radius: float, sides: int) -> np.ndarray:
    u, v = _basis(axis)
    a = np.linspace(0.0, 2.0 * np.pi, sides + 1)
    return centre + radius * (np.outer(np.cos(a), u) + np.outer(np.sin(a), v))


def cone_triangles(apex: np.ndarray, axis: np.ndarray, half_angle: float, height: float, sides: int = 24):
    """(sides, 3, 3) triangles of a cone's mantle: apex at ``apex``, opening along unit ``axis``, half
    opening angle ``half_angle`` (rad), ``height`` along the axis."""
    return _fan(apex, _ring(apex + height * axis, axis, height * math.tan(half_angle), sides))


def disc_triangles(centre: np.ndarray, normal: np.ndarray, radius: float, sides: int = 32) -> np.ndarray:
    """(sides, 3, 3) triangle fan of a disc."""
    return _fan(centre, _ring(centre, normal, radius, sides))


def friction_cones(points: np.ndarray, normals: np.ndarray, mu: float, height: float) -> list[np.ndarray]:
    """One cone mantle (sides, 3, 3) per contact: apex at the contact, opening outward along its unit
    normal with half-angle atan ``mu``, ``height`` long."""
    return [cone_triangles(p, n, math.atan(mu), height) for p, n in zip(points, normals)]
