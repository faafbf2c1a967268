"""Object meshes: load (STL/OBJ/PLY/OFF/GLB, and STEP through :mod:`pg_core.step`), convert units, validate
and repair.

Everything returned is in metres. Each way a mesh can be unusable raises :class:`~pg_core.errors.PgError`
with its own code, so that a service can answer it and a test can check it.
"""

from __future__ import annotations

import codecs
import hashlib
import os
import stat
from dataclasses import dataclass, field
from pathlib import Path

import manifold3d
import numpy as np
import trimesh

from pg_core.errors import ErrorCode, PgError

UNIT_SCALE = {"m": 1.0, "cm": 0.01, "mm": 0.001, "in": 0.0254}
STEP_FORMATS = ("step", "stp")  # CAD B-rep, tessellated by pg_core.step
FORMATS = ("stl", "obj", "ply", "off", "glb", "gltf", *STEP_FORMATS)
# Sizes (bounding-box diagonal, metres) a graspable object of a UR5 can have.
MIN_EXTENT = 0.005
MAX_EXTENT = 1.0
DEBRIS_VOLUME = 1e-9  # m³ (1 mm³): a shell enclosing less is a sliver, not a part
CONTACT_TOLERANCE = 1e-6  # m: a point this close to a surface counts as on it
# A solid encloses more than this fraction of its diagonal cubed: above what the round-off of float32 vertices
# (binary STL) leaves of a surface folded flat (1e-7), below any part a gripper can hold (a ring of 1 mm wire
# 10 cm across has 1e-4, a 0.5 mm sheet 20 cm square 1e-3).
VOLUME_ROUNDOFF = 1e-6
# Lines cast through the object to find a surface that crosses itself. A fold whose cross-section is 1 % of the
# bounding box's is met by one of them with a chance of 1 - 0.99^1024 (all but 3e-5); a smaller one may pass.
CROSSING_RAYS = 1024
CROSSING_SEED = 0  # the same lines every time, so that a mesh is always judged alike
CROSSING_TOLERANCE = 1e-6  # of the diagonal: hits closer along a line are one
GRAZING_COSINE = 1e-6  # a line this near parallel to a face it meets is not judged
# Most triangles accepted. Validation alone takes 10-15 s at 1.3 million on these machines and every later
# stage (the offset surface, the geodesic table, the SDF of topology) grows with the count, while the stages
# sample the surface at millimetres: a 30 cm sphere meshed at 1 mm edges has 0.7 million. Beyond the limit a
# mesh holds detail nothing uses (a raw scan): it is refused at once (a binary STL from its header, before it
# is read) rather than after minutes of work.
MAX_FACES = 2_000_000
STL_HEADER_BYTES = 84  # 80 free bytes, then the triangle count (uint32, little-endian)
STL_TRIANGLE_BYTES = 50  # normal, 3 vertices (float32 each) and a 2-byte attribute
TEXT_PROBE_BYTES = 65536  # how much of a file is read to tell text from binary
TEXT_FORMATS = ("obj", "off")  # read by trimesh as UTF-8 text only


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
    _check_regular_file(path)
    if path.stat().st_size == 0:
        raise PgError(ErrorCode.EMPTY_MESH, f"mesh file '{path}' is empty (0 bytes)")
    _check_header(path)
    ext = path.suffix.lower().lstrip(".")
    if ext not in FORMATS:
        raise PgError(
            ErrorCode.NOT_A_MESH, f"'{path.name}': unsupported format '.{ext}' (use one of {', '.join(FORMATS)})"
        )
    if ext in STEP_FORMATS:
        from pg_core.step import load_step  # here, not at the top: pg_core.step builds on this module

        return load_step(path, units=units, min_extent=min_extent, max_extent=max_extent)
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
    _check_face_count(len(f), "the mesh")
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
    # When it turns an inside-out mesh, trimesh's invert() keeps the normals it had cached (its setter refuses
    # the negated ones, checked against faces not yet flipped): a fresh mesh takes them from the winding.
    mesh = trimesh.Trimesh(mesh.vertices, mesh.faces, process=False)
    # Not "> 0": a surface folded through itself closes with a signed volume of round-off.
    extent = float(np.linalg.norm(mesh.extents))
    if not mesh.volume > VOLUME_ROUNDOFF * extent**3:
        raise PgError(
            ErrorCode.DEGENERATE_MESH,
            f"the mesh encloses no volume ({mesh.volume:.3g} m3 for an object {extent:.4g} m across): it is flat, "
            "or folded through itself",
        )
    _check_not_self_crossing(mesh)
    return mesh, report


def _check_not_self_crossing(mesh: trimesh.Trimesh) -> None:
    """PgError DEGENERATE_MESH when lines through the closed, outward-facing ``mesh`` enter it twice before
    leaving, or leave before entering: a shell folded through itself, which bounds no solid (its volume is
    the sum of overlapping and inverted parts). Embree (float32, and it skips a hit just behind another)
    screens the lines; a line it flags is cast again in float64 before the mesh is refused."""
    origins, directions = _crossing_lines(mesh)
    screen = trimesh.ray.ray_pyembree.RayMeshIntersector if trimesh.ray.has_embree else None
    flagged = _miswound(mesh, (screen or trimesh.ray.ray_triangle.RayMeshIntersector)(mesh), origins, directions)
    if not flagged.any():
        return
    exact = trimesh.ray.ray_triangle.RayMeshIntersector(mesh)
    confirmed = _miswound(mesh, exact, origins[flagged], directions[flagged])
    if confirmed.any():
        raise PgError(
            ErrorCode.DEGENERATE_MESH,
            f"the surface crosses itself: {int(confirmed.sum())} of {CROSSING_RAYS} lines through the object enter "
            "it twice without leaving, or leave it before entering (a shell folded through itself bounds no "
            "solid): repair the mesh",
        )


def _crossing_lines(mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Lines from a sphere around the bounding box to random points inside it (origins, unit directions)."""
    rng = np.random.default_rng(CROSSING_SEED)
    lo, hi = mesh.bounds
    extent = float(np.linalg.norm(hi - lo))
    around = rng.normal(size=(CROSSING_RAYS, 3))
    origins = (lo + hi) / 2 + extent * around / np.linalg.norm(around, axis=1)[:, None]
    directions = lo + rng.random((CROSSING_RAYS, 3)) * (hi - lo) - origins
    return origins, directions / np.linalg.norm(directions, axis=1)[:, None]


def _miswound(mesh: trimesh.Trimesh, intersector, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Per line: whether the number of surfaces it is inside leaves {0, 1} somewhere along it. Hits closer
    than CROSSING_TOLERANCE count as one (an edge both its faces report; two faces touching), and a line
    that grazes a face is not judged."""
    locations, rays, faces = intersector.intersects_location(origins, directions, multiple_hits=True)
    out = np.zeros(len(origins), dtype=bool)
    if len(rays) == 0:
        return out
    t = np.einsum("ij,ij->i", locations - origins[rays], directions[rays])
    entering = -np.einsum("ij,ij->i", mesh.face_normals[faces], directions[rays])
    order = np.lexsort((t, rays))
    rays, t, entering = rays[order], t[order], entering[order]
    tolerance = CROSSING_TOLERANCE * float(np.linalg.norm(mesh.extents))
    starts = np.concatenate([[True], (np.diff(rays) != 0) | (np.diff(t) > tolerance)])
    step = np.sign(np.bincount(np.cumsum(starts) - 1, weights=np.sign(entering)))  # +1 in, -1 out, 0 both
    line = rays[starts]
    first = np.flatnonzero(np.concatenate([[True], np.diff(line) != 0]))
    total = np.cumsum(step)
    depth = total - np.repeat(np.concatenate([[0.0], total])[first], np.diff(np.append(first, len(step))))
    out[line[first]] = (np.minimum.reduceat(depth, first) < 0) | (np.maximum.reduceat(depth, first) > 1)
    out[rays[np.abs(entering) < GRAZING_COSINE]] = False
    return out


def _check_regular_file(path: Path) -> None:
    """Refuse a path that is no readable regular file, saying what it is instead. A pipe is never opened:
    reading one would wait for a writer forever."""
    try:
        mode = path.stat().st_mode
    except (FileNotFoundError, NotADirectoryError):
        if path.is_symlink():
            raise PgError(
                ErrorCode.FILE_NOT_FOUND,
                f"mesh file '{path}' is a symbolic link to '{os.readlink(path)}', which does not exist",
            ) from None
        raise PgError(ErrorCode.FILE_NOT_FOUND, f"mesh file '{path}' does not exist") from None
    except OSError as exc:
        raise PgError(ErrorCode.FILE_NOT_FOUND, f"mesh file '{path}' cannot be reached: {exc.strerror}") from exc
    if stat.S_ISDIR(mode):
        raise PgError(ErrorCode.NOT_A_MESH, f"'{path}' is a folder, not a mesh file")
    if not stat.S_ISREG(mode):
        raise PgError(ErrorCode.NOT_A_MESH, f"'{path}' is not a regular file (a pipe, socket or device)")
    try:
        path.open("rb").close()
    except OSError as exc:
        raise PgError(ErrorCode.FILE_NOT_FOUND, f"mesh file '{path}' cannot be read: {exc.strerror}") from exc


def _check_header(path: Path) -> None:
    """Refuse what the first bytes already show: a binary STL of more than MAX_FACES triangles, and a file
    of a text format that is no text, which trimesh fails on with an error about a missing text-encoding
    detector that says nothing about the file."""
    ext = path.suffix.lower().lstrip(".")
    if ext == "stl":
        _check_stl_header(path)
    elif ext in TEXT_FORMATS and not _looks_like_text(path):
        raise PgError(
            ErrorCode.NOT_A_MESH, f"'{path.name}' is not an {ext.upper()} file: those are text, it holds binary data"
        )


def _check_stl_header(path: Path) -> None:
    size = path.stat().st_size
    with path.open("rb") as file:
        head = file.read(STL_HEADER_BYTES)
    declared = int.from_bytes(head[80:84], "little") if len(head) == STL_HEADER_BYTES else 0
    expected = STL_HEADER_BYTES + STL_TRIANGLE_BYTES * declared
    if len(head) == STL_HEADER_BYTES and size == expected:
        _check_face_count(declared, f"'{path.name}'")
        return
    if not (head.lstrip().lower().startswith(b"solid") and _looks_like_text(path)):
        raise PgError(
            ErrorCode.NOT_A_MESH,
            f"'{path.name}' ({size} bytes) is not an STL file: not a binary STL (its header declares {declared} "
            f"triangles, {expected} bytes) and not an ASCII STL (text that starts with 'solid')",
        )


def _looks_like_text(path: Path) -> bool:
    """Whether the start of the file is UTF-8 text (a character cut at the end of the probe is fine)."""
    with path.open("rb") as file:
        probe = file.read(TEXT_PROBE_BYTES)
    try:
        codecs.getincrementaldecoder("utf-8")().decode(probe, final=False)
    except UnicodeDecodeError:
        return False
    return b"\0" not in probe


def _check_face_count(count: int, what: str) -> None:
    if count > MAX_FACES:
        raise PgError(
            ErrorCode.SIZE_OUT_OF_RANGE,
            f"{what} has {count} triangles, more than the {MAX_FACES} accepted: decimate it (the stages sample "
            "its surface at millimetres)",
        )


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
    digest = hashlib.sha256()
    digest.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return digest.hexdigest()


def to_manifold(mesh: trimesh.Trimesh) -> manifold3d.Manifold:
    """A closed trimesh as a manifold3d solid (double precision vertices); ValueError when it is not a
    manifold."""
    # Fresh writeable copies: nanobind refuses trimesh's read-only cached arrays.
    vertices = np.array(mesh.vertices, dtype=np.float64, order="C", copy=True)
    faces = np.array(mesh.faces, dtype=np.uint64, order="C", copy=True)
    solid = manifold3d.Manifold(manifold3d.Mesh64(vert_properties=vertices, tri_verts=faces))
    if solid.status() != manifold3d.Error.NoError:
        raise ValueError(f"mesh is not a manifold: {solid.status()}")
    return solid


def up_axis_rotation(up: str) -> np.ndarray:
    """4×4 rotation that turns a file's ``up`` axis (``z`` or ``y``) into +Z."""
    if up == "z":
        return np.eye(4)
    if up == "y":
        return trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
    raise PgError(ErrorCode.BAD_PARAMETER, f"up axis must be 'z' or 'y', got '{up}'")
