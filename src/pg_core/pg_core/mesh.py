"""Object meshes: load (STL/OBJ/PLY/OFF/GLB), convert units, validate and repair.

Everything returned is in metres. Each way a mesh can be unusable raises :class:`~pg_core.errors.PgError`
with its own code, so that a service can answer it and a test can check it.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from pg_core.errors import ErrorCode, PgError

UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
FORMATS = ("stl", "obj", "ply", "off", "glb", "gltf")
# Sizes (bounding-box diagonal, metres) a graspable object of a UR5 can have.
MIN_EXTENT = 0.005
MAX_EXTENT = 1.0
DEBRIS_VOLUME = 1e-9  # m³ (1 mm³): a shell enclosing less is a sliver, not a part
CONTACT_TOLERANCE = 1e-6  # m: a point this close to a surface counts as on it


@dataclass
class MeshReport:
    """What :func:`validate` changed or found: counts of removed faces, the unit scale applied."""

    units: str = "m"
    scale: float = 1.0
    removed_degenerate: int = 0
    removed_duplicate: int = 0
    merged_vertices: int = 0
    notes: list[str] = field(default_factory=list)


def load_mesh(
    path: str | Path,
    units: str = "auto",
    min_extent: float = MIN_EXTENT,
    max_extent: float = MAX_EXTENT,
) -> tuple[trimesh.Trimesh, MeshReport]:
    """Read a mesh file and return it validated, in metres, with a report of the repairs."""
    path = Path(path)
    if not path.is_file():
        raise PgError(ErrorCode.FILE_NOT_FOUND, f"mesh file '{path}' does not exist")
    if path.stat().st_size == 0:
        raise PgError(ErrorCode.EMPTY_MESH, f"mesh file '{path}' is empty (0 bytes)")
    ext = path.suffix.lower().lstrip(".")
    if ext not in FORMATS:
        raise PgError(
            ErrorCode.NOT_A_MESH, f"'{path.name}': unsupported format '.{ext}' (use one of {', '.join(FORMATS)})"
        )
    try:
        loaded = trimesh.load(str(path), file_type=ext, force="mesh", process=False)
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise PgError(ErrorCode.NOT_A_MESH, f"'{path.name}' could not be read as {ext.upper()}: {exc}") from exc
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise PgError(ErrorCode.NOT_A_MESH, f"'{path.name}' ({path.stat().st_size} bytes) holds no triangles")
    return validate(loaded.vertices, loaded.faces, units=units, min_extent=min_extent, max_extent=max_extent)


def validate(
    vertices: np.ndarray,
    faces: np.ndarray,
    units: str = "auto",
    min_extent: float = MIN_EXTENT,
    max_extent: float = MAX_EXTENT,
) -> tuple[trimesh.Trimesh, MeshReport]:
    """Check and repair a triangle soup; return a watertight single-body mesh in metres.

    ``units`` is the unit of ``vertices`` (``m``, ``cm``, ``mm``, ``in``) or ``auto``: metres, unless the
    size only makes sense in millimetres, which is then refused with a hint rather than guessed.
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces)
    if v.size == 0 or f.size == 0:
        raise PgError(ErrorCode.EMPTY_MESH, f"the mesh is empty ({len(v)} vertices, {len(f)} faces)")
    if v.ndim != 2 or v.shape[1] != 3 or f.ndim != 2 or f.shape[1] != 3:
        raise PgError(ErrorCode.NOT_A_MESH, f"vertices must be N×3 and faces M×3, got {v.shape} and {f.shape}")
    if not np.issubdtype(f.dtype, np.integer):
        if not np.all(np.isfinite(f)) or np.any(f != np.round(f)):
            raise PgError(ErrorCode.NOT_A_MESH, "face indices must be integers")
        f = f.astype(np.int64)
    if f.min() < 0 or f.max() >= len(v):
        raise PgError(ErrorCode.NOT_A_MESH, f"face indices must lie in [0, {len(v) - 1}], got [{f.min()}, {f.max()}]")
    bad = ~np.isfinite(v).all(axis=1)
    if bad.any():
        raise PgError(ErrorCode.NONFINITE_VERTICES, f"{int(bad.sum())} of {len(v)} vertices are NaN or infinite")

    report = MeshReport()
    report.units, report.scale = _unit_scale(v, units, min_extent, max_extent)
    mesh = trimesh.Trimesh(v * report.scale, f, process=False)
    n_vertices = len(mesh.vertices)
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    report.merged_vertices = n_vertices - len(mesh.vertices)

    n_faces = len(mesh.faces)
    mesh.update_faces(mesh.nondegenerate_faces(height=1e-10))
    report.removed_degenerate = n_faces - len(mesh.faces)
    n_faces = len(mesh.faces)
    mesh.update_faces(mesh.unique_faces())
    report.removed_duplicate = n_faces - len(mesh.faces)
    mesh.remove_unreferenced_vertices()
    if len(mesh.faces) < 4:
        raise PgError(
            ErrorCode.DEGENERATE_MESH,
            f"only {len(mesh.faces)} faces are left after removing {report.removed_degenerate} degenerate and "
            f"{report.removed_duplicate} duplicate faces: no solid remains",
        )
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    if not mesh.is_watertight:
        open_edges = len(trimesh.grouping.group_rows(mesh.edges_sorted, require_count=1))
        raise PgError(
            ErrorCode.NOT_WATERTIGHT,
            f"the mesh is not watertight after repair ({open_edges} open edges): close its holes",
        )
    bodies = mesh.split(only_watertight=False)
    if len(bodies) > 1:
        mesh, notes = one_body(bodies)
        report.notes.extend(notes)
    trimesh.repair.fix_normals(mesh)
    if mesh.volume <= 0:
        raise PgError(ErrorCode.DEGENERATE_MESH, "the mesh encloses no volume")
    return mesh, report


def one_body(bodies: list[trimesh.Trimesh]) -> tuple[trimesh.Trimesh, list[str]]:
    """The one rigid part that closed ``bodies`` (shells of one mesh, metres) stand for, and notes on what
    was dropped or joined.

    The body enclosing the most volume is the part. Another shell is debris, dropped, when it lies inside
    the part (a sliver or cavity a scan or CAD export left there: no finger can reach it) or encloses less
    than ``DEBRIS_VOLUME``; it is joined to the part when the two overlap (an assembly exported without its
    union). A shell of real volume apart from the part raises MULTIPLE_BODIES with its size and gap.
    """
    for body in bodies:
        trimesh.repair.fix_normals(body)
    bodies = sorted(bodies, key=lambda body: -abs(body.volume))
    part, others = bodies[0], bodies[1:]
    inside, tiny, overlapping, separate = [], [], [], []
    for body in others:
        depth = trimesh.proximity.signed_distance(part, body.vertices)  # > 0 inside the part
        if depth.min() > -CONTACT_TOLERANCE:
            inside.append(body)
        elif abs(body.volume) < DEBRIS_VOLUME:
            tiny.append(body)
        elif depth.max() > -CONTACT_TOLERANCE:
            overlapping.append(body)
        else:
            separate.append((body, float(-depth.max())))
    if separate:
        body, gap = min(separate, key=lambda item: item[1])
        raise PgError(
            ErrorCode.MULTIPLE_BODIES,
            f"the mesh has {1 + len(separate)} separate bodies (besides {len(inside) + len(tiny)} debris shells): "
            f"one of {1e6 * abs(body.volume):.3g} cm3, {1e3 * float(body.extents.max()):.3g} mm across, lies "
            f"{1e3 * gap:.3g} mm from the main one: give one object (join them into one solid)",
        )
    notes = []
    if inside or tiny:
        dropped = inside + tiny
        notes.append(
            f"dropped {len(dropped)} debris shell(s) of {1e9 * sum(abs(body.volume) for body in dropped):.3g} mm3 "
            f"in all ({len(inside)} inside the part, {len(tiny)} enclosing under {1e9 * DEBRIS_VOLUME:g} mm3)"
        )
    if overlapping:
        part = trimesh.boolean.union([part, *overlapping], engine="manifold")
        notes.append(f"joined {len(overlapping)} overlapping shell(s) into the part (a boolean union)")
        if len(part.split(only_watertight=False)) != 1:
            raise PgError(ErrorCode.MULTIPLE_BODIES, "overlapping shells did not join into one solid")
    return part, notes


def _unit_scale(v: np.ndarray, units: str, min_extent: float, max_extent: float) -> tuple[str, float]:
    extent = float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))
    if units != "auto":
        if units not in UNIT_SCALE:
            raise PgError(
                ErrorCode.BAD_PARAMETER, f"unknown units '{units}' (use one of auto, {', '.join(UNIT_SCALE)})"
            )
        size = extent * UNIT_SCALE[units]
        _check_extent(size, min_extent, max_extent, units)
        return units, UNIT_SCALE[units]
    if extent > max_extent and min_extent <= extent * UNIT_SCALE["mm"] <= max_extent:
        raise PgError(
            ErrorCode.UNITS_SUSPECT,
            f"the mesh is {extent:.4g} units across: as metres that is too large for a UR5 to grasp, as "
            f"millimetres it is {extent:.4g} mm; pass --units mm (or the mesh's real unit)",
        )
    _check_extent(extent, min_extent, max_extent, "m")
    return "m", 1.0


def _check_extent(size_m: float, min_extent: float, max_extent: float, units: str) -> None:
    if not (min_extent <= size_m <= max_extent):
        raise PgError(
            ErrorCode.SIZE_OUT_OF_RANGE,
            f"the object is {size_m:.4g} m across (read as {units}); a UR5 can grasp objects "
            f"{min_extent:g}–{max_extent:g} m across",
        )


def mesh_hash(mesh: trimesh.Trimesh) -> str:
    """SHA-256 of the vertex and face arrays: a cache key for per-object precomputation."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return h.hexdigest()


def up_axis_rotation(up: str) -> np.ndarray:
    """4×4 rotation that turns a file's ``up`` axis (``z`` or ``y``) into +Z."""
    if up == "z":
        return np.eye(4)
    if up == "y":
        return trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
    raise PgError(ErrorCode.BAD_PARAMETER, f"up axis must be 'z' or 'y', got '{up}'")
