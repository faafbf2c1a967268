"""A corpus of bad inputs, each with the error code it must be answered with and a phrase its message holds.

Every case is generated here (no stored binary files): mesh files written into a corpus folder, inline
meshes, poses, parameter overrides and whole requests. Some inputs are rightly repaired rather than refused
(inverted normals, a missing triangle, overlapping shells, debris inside the part, a non-unit quaternion):
their expected code is ``OK``.

    python tests/bad_inputs.py OUTDIR            # write the corpus files under OUTDIR
    python tests/bad_inputs.py OUTDIR --judge    # and print what the library answers to every case

Layout of the corpus folder: ``meshes/`` holds the files a node may read (its ``mesh_roots``), ``outside/``
what lies beyond them. A case's ``file`` is relative to ``meshes/`` (``../outside/...`` leads out of it).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

sys.path.insert(0, str(Path(__file__).resolve().parent))  # run as a script, tests/ is not on the path
from shapes import slotted_block

from pg_core.errors import ErrorCode, PgError
from pg_core.mesh import MAX_FACES

ALLOWED = "meshes"
OUTSIDE = "outside"
GOOD = "block.stl"  # the graspable object every pose and parameter case uses
# Low budgets so a good request is answered in about a second (the defaults take ~10×).
QUICK = {"grasp.n_points": 300, "grasp.n_candidates": 600, "grasp.point_batches": 3}
HUGE_FACES = 5_000_000
Arrays = tuple[np.ndarray, np.ndarray]


@dataclass(frozen=True)
class Case:
    """One input and the answer it must get.

    ``given``: how it is given: ``file`` (``mesh_path``), ``inline`` (a ``shape_msgs/Mesh``), ``pose``,
    ``parameter`` (an override), ``request`` (the request as a whole). ``needle``: a phrase of the message
    (case-sensitive). ``stage``: ``scene`` when building the scene decides, ``grasp`` when the candidate
    stage does. ``wire``: whether a GenerateGraspCandidates request can carry it (a message holds no negative
    or fractional index, no 4×4 pose matrix, and rclpy takes minutes to deserialize millions of triangles).
    ``max_seconds``: it must be refused this fast.
    """

    name: str
    given: str
    expected: ErrorCode
    needle: str = ""
    file: str = ""
    inline: Callable[[], Arrays] | None = None
    units: str = ""
    up: str = ""
    pose: tuple[float, ...] | None = None  # [x y z qx qy qz qw], base_link, as a message carries it
    matrix: Callable[[], np.ndarray] | None = None  # a 4×4 T_base_object given to make_scene itself
    overrides: Mapping[str, Any] = field(default_factory=dict)
    contacts: tuple[tuple[float, ...], ...] | None = None  # a grasp given by hand, the mesh's frame and unit
    stage: str = "scene"
    wire: bool = True
    max_seconds: float | None = None
    note: str = ""


# ---------------------------------------------------------------- shapes (metres)
@lru_cache(maxsize=1)
def _block() -> trimesh.Trimesh:
    return slotted_block()


def block() -> trimesh.Trimesh:
    """The good object: an 8 × 8 × 6 cm block with a slot whose ceiling fingers can lift it by."""
    return _block().copy()


def arrays(mesh: trimesh.Trimesh) -> Arrays:
    return np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64)


def scaled_block(extent: float) -> trimesh.Trimesh:
    """The block scaled so that its bounding-box diagonal is ``extent``."""
    mesh = block()
    return mesh.apply_scale(extent / float(np.linalg.norm(mesh.extents)))


def with_vertex(value: float) -> Arrays:
    v, f = arrays(block())
    v[0, 0] = value
    return v, f


def degenerate() -> Arrays:
    """Triangles of three collinear points, or with a repeated corner: no area anywhere."""
    v = np.array([[0, 0, 0], [0.05, 0, 0], [0.1, 0, 0], [0.02, 0.03, 0.01]], dtype=float)
    return v, np.array([[0, 1, 2]] * 6 + [[0, 0, 3], [3, 3, 1]])


def one_triangle_repeated() -> Arrays:
    v = np.array([[0, 0, 0], [0.06, 0, 0], [0, 0.06, 0.02]], dtype=float)
    return v, np.array([[0, 1, 2]] * 50)


def open_tube() -> Arrays:
    """A cylinder without its caps: two round holes no repair closes."""
    cylinder = trimesh.creation.cylinder(radius=0.03, height=0.06, sections=32)
    side = np.abs(cylinder.face_normals[:, 2]) < 0.5
    return np.asarray(cylinder.vertices), np.asarray(cylinder.faces[side])


def two_bodies() -> Arrays:
    other = trimesh.creation.box([0.04, 0.04, 0.04])
    other.apply_translation([0.25, 0.0, 0.02])
    return arrays(trimesh.util.concatenate([block(), other]))


def overlapping_shells() -> Arrays:
    """The block and a cube sunk into its top: two shells crossing each other, as an assembly exported
    without its union leaves them."""
    cube = trimesh.creation.box([0.04, 0.04, 0.04])
    cube.apply_translation([0.0, 0.0, 0.07])
    return arrays(trimesh.util.concatenate([block(), cube]))


def debris_inside() -> Arrays:
    """The block with a 1 mm cube left inside its wall (a sliver a scan or a CAD export leaves)."""
    sliver = trimesh.creation.box([0.001, 0.001, 0.001])
    sliver.apply_translation([0.03, 0.0, 0.01])
    return arrays(trimesh.util.concatenate([block(), sliver]))


def folded_box() -> Arrays:
    """A box with one top corner pulled through its bottom: a closed surface folded through itself that
    encloses no volume (its signed volume is round-off)."""
    box = trimesh.creation.box([0.08, 0.06, 0.04])
    v = np.asarray(box.vertices).copy()
    v[int(np.argmax(v[:, 2])), 2] = -0.1
    return v, np.asarray(box.faces)


def dented_sphere() -> Arrays:
    """A sphere whose top cap is pushed down through its bottom: one shell crossing itself, with volume."""
    sphere = trimesh.creation.icosphere(subdivisions=3, radius=0.04)
    v = np.asarray(sphere.vertices).copy()
    v[v[:, 2] > 0.03, 2] -= 0.075
    return v, np.asarray(sphere.faces)


def huge_inline() -> Arrays:
    """Five million faces without the memory: a broadcast view of one triangle."""
    v = np.array([[0, 0, 0], [0.05, 0, 0], [0, 0.05, 0]], dtype=float)
    return v, np.broadcast_to(np.array([0, 1, 2], dtype=np.int64), (HUGE_FACES, 3))


def good_pose(translation: tuple[float, float, float] | None = None, quat=(0.0, 0.0, 0.0, 1.0)) -> tuple:
    """A pose message's 7 numbers; the translation defaults to the default placement of the block."""
    if translation is None:
        translation = tuple(default_placement()[:3, 3])
    return (*map(float, translation), *map(float, quat))


@lru_cache(maxsize=1)
def default_placement() -> np.ndarray:
    from pg_core.params import Params
    from pg_core.scene import make_scene

    return make_scene(block(), Params().scene).T_base_object


def scaled_pose(factor: float) -> Callable[[], np.ndarray]:
    def make() -> np.ndarray:
        t = default_placement().copy()
        t[:3, :3] *= factor
        return t

    return make


def nan_matrix() -> np.ndarray:
    t = default_placement().copy()
    t[1, 3] = np.nan
    return t


# ---------------------------------------------------------------- files
def ascii_stl(vertices: np.ndarray, faces: np.ndarray) -> str:
    """An ASCII STL of the triangles; vertices print as Python floats, so NaN and inf stay in the text."""
    lines = ["solid corpus"]
    for face in faces:
        lines += ["  facet normal 0 0 0", "    outer loop"]
        lines += [
            f"      vertex {float(vertices[i][0])!r} {float(vertices[i][1])!r} {float(vertices[i][2])!r}" for i in face
        ]
        lines += ["    endloop", "  endfacet"]
    return "\n".join([*lines, "endsolid corpus", ""])


def binary_stl(vertices: np.ndarray, faces: np.ndarray) -> bytes:
    return trimesh.exchange.stl.export_stl(trimesh.Trimesh(vertices, faces, process=False))


def sparse_stl(path: Path, triangles: int) -> None:
    """A binary STL whose header declares ``triangles`` and whose size matches, without writing them: a
    sparse file of zeros (250 MB to a reader, a few kB on disk)."""
    with path.open("wb") as out:
        out.write(b"corpus: too many triangles".ljust(80, b" ") + triangles.to_bytes(4, "little"))
        out.truncate(84 + 50 * triangles)


def _write(path: Path, content: str | bytes) -> None:
    if isinstance(content, str):
        path.write_text(content)
    else:
        path.write_bytes(content)


def file_contents() -> dict[str, Callable[[], str | bytes]]:
    """Name → content of every regular file of the allowed folder."""
    b = block()
    good_stl = binary_stl(b.vertices, b.faces)
    obj = "v 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nv 0 0 0.05\n"
    return {
        GOOD: lambda: good_stl,
        "empty.stl": lambda: b"",
        "random_bytes.stl": lambda: np.random.default_rng(7).bytes(4096),
        "plain_text.stl": lambda: "this is not an STL file at all\n" * 3,
        "truncated.stl": lambda: good_stl[:-30],
        "nan.stl": lambda: ascii_stl(*with_vertex(float("nan"))),
        "inf.stl": lambda: ascii_stl(*with_vertex(float("inf"))),
        "degenerate.stl": lambda: ascii_stl(*degenerate()),
        "duplicates_only.stl": lambda: binary_stl(*one_triangle_repeated()),
        "open_tube.stl": lambda: binary_stl(*open_tube()),
        "two_bodies.stl": lambda: binary_stl(*two_bodies()),
        "overlapping_shells.stl": lambda: binary_stl(*overlapping_shells()),
        "debris_inside.stl": lambda: binary_stl(*debris_inside()),
        "folded.stl": lambda: binary_stl(*folded_box()),
        "inverted_normals.stl": lambda: binary_stl(b.vertices, b.faces[:, ::-1]),
        "missing_triangle.stl": lambda: binary_stl(b.vertices, b.faces[1:]),
        "every_face_twice.stl": lambda: binary_stl(b.vertices, np.vstack([b.faces, b.faces])),
        "tiny_0.5mm.stl": lambda: binary_stl(*arrays(scaled_block(0.0005))),
        "big_3m.stl": lambda: binary_stl(*arrays(scaled_block(3.0))),
        "block_in_mm.stl": lambda: binary_stl(b.vertices * 1000.0, b.faces),
        "notes.txt": lambda: "a block, 8 by 8 by 6 cm\n",
        "stl_named.obj": lambda: good_stl,
        "index_out_of_range.obj": lambda: obj + "f 1 3 2\nf 1 2 99\nf 1 4 3\nf 2 3 4\n",
        "vertices_only.obj": lambda: obj,
    }


def write_corpus(folder: str | Path) -> Path:
    """Write every file case under ``folder``; return the allowed folder (``folder/meshes``)."""
    folder = Path(folder)
    allowed, outside = folder / ALLOWED, folder / OUTSIDE
    allowed.mkdir(parents=True, exist_ok=True)
    outside.mkdir(exist_ok=True)
    for name, content in file_contents().items():
        _write(allowed / name, content())
    sparse_stl(allowed / "five_million.stl", HUGE_FACES)
    (outside / GOOD).write_bytes((allowed / GOOD).read_bytes())
    (allowed / "folder.stl").mkdir(exist_ok=True)
    _replace_special(allowed / "fifo.stl", lambda path: os.mkfifo(path))
    _replace_special(allowed / "broken_link.stl", lambda path: path.symlink_to(allowed / "gone.stl"))
    _replace_special(allowed / "escaping_link.stl", lambda path: path.symlink_to(outside / GOOD))
    _replace_special(allowed / "unreadable.stl", lambda path: _unreadable_copy(allowed / GOOD, path))
    return allowed


def _unreadable_copy(source: Path, path: Path) -> None:
    path.write_bytes(source.read_bytes())
    path.chmod(0)


def _replace_special(path: Path, make: Callable[[Path], None]) -> None:
    if path.is_symlink() or path.exists():
        path.unlink()
    make(path)


def unreadable_skip_reason(path: Path) -> str:
    """Why the unreadable-file case cannot be judged here ('' when it can): root reads a chmod 000 file."""
    if os.access(path, os.R_OK):
        return "running as root: a chmod 000 file stays readable (the pipe and broken-link cases cover the rest)"
    return ""


# ---------------------------------------------------------------- the cases
def cases() -> list[Case]:
    return [*mesh_file_cases(), *path_cases(), *inline_cases(), *pose_cases(), *parameter_cases(), *request_cases()]


def mesh_file_cases() -> list[Case]:
    E = ErrorCode
    return [
        Case("empty file", "file", E.EMPTY_MESH, "is empty (0 bytes)", file="empty.stl"),
        Case("random bytes named .stl", "file", E.NOT_A_MESH, "is not an STL file", file="random_bytes.stl"),
        Case("plain text named .stl", "file", E.NOT_A_MESH, "is not an STL file", file="plain_text.stl"),
        Case("binary STL cut short", "file", E.NOT_A_MESH, "is not an STL file", file="truncated.stl"),
        Case("ASCII STL with NaN", "file", E.NONFINITE_VERTICES, "NaN or infinite", file="nan.stl"),
        Case("ASCII STL with inf", "file", E.NONFINITE_VERTICES, "NaN or infinite", file="inf.stl"),
        Case("all faces degenerate", "file", E.DEGENERATE_MESH, "degenerate", file="degenerate.stl"),
        Case("one face repeated (duplicates only)", "file", E.DEGENERATE_MESH, "duplicate", file="duplicates_only.stl"),
        Case("open surface (not watertight)", "file", E.NOT_WATERTIGHT, "open edges", file="open_tube.stl"),
        Case("two separate bodies", "file", E.MULTIPLE_BODIES, "separate bodies", file="two_bodies.stl"),
        Case(
            "self-intersecting: overlapping shells",
            "file",
            E.OK,
            file="overlapping_shells.stl",
            note="repaired: joined by a boolean union",
        ),
        Case(
            "self-intersecting: folded, no volume",
            "file",
            E.DEGENERATE_MESH,
            "encloses no volume",
            file="folded.stl",
        ),
        Case(
            "self-intersecting: one shell through itself",
            "inline",
            E.DEGENERATE_MESH,
            "the surface crosses itself",
            inline=dented_sphere,
        ),
        Case("debris shell inside the part", "file", E.OK, file="debris_inside.stl", note="repaired: debris dropped"),
        Case("inverted normals", "file", E.OK, file="inverted_normals.stl", note="repaired: normals turned outward"),
        Case("one triangle missing", "file", E.OK, file="missing_triangle.stl", note="repaired: the hole filled"),
        Case("every face twice", "file", E.OK, file="every_face_twice.stl", note="repaired: duplicates removed"),
        Case(
            "5 million faces (binary STL)",
            "file",
            E.SIZE_OUT_OF_RANGE,
            f"more than the {MAX_FACES} accepted",
            file="five_million.stl",
            max_seconds=0.5,
            note="refused from the header before reading",
        ),
        Case("0.5 mm object", "file", E.SIZE_OUT_OF_RANGE, "0.0005 m across", file="tiny_0.5mm.stl"),
        Case("3 m object", "file", E.SIZE_OUT_OF_RANGE, "3 m across", file="big_3m.stl"),
        Case("block in mm, units auto", "file", E.UNITS_SUSPECT, "--units mm", file="block_in_mm.stl"),
        Case("block in mm declared m", "file", E.SIZE_OUT_OF_RANGE, "read as m", file="block_in_mm.stl", units="m"),
        Case("block in mm declared mm", "file", E.OK, file="block_in_mm.stl", units="mm", note="scaled to metres"),
        Case("unsupported format .txt", "file", E.NOT_A_MESH, "unsupported format '.txt'", file="notes.txt"),
        Case("binary STL named .obj", "file", E.NOT_A_MESH, "holds binary data", file="stl_named.obj"),
        Case("OBJ face index out of range", "file", E.NOT_A_MESH, "out of bounds", file="index_out_of_range.obj"),
        Case("OBJ with vertices only", "file", E.NOT_A_MESH, "holds no triangles", file="vertices_only.obj"),
    ]


def path_cases() -> list[Case]:
    E = ErrorCode
    return [
        Case("file that does not exist", "file", E.FILE_NOT_FOUND, "does not exist", file="missing.stl"),
        Case("a folder as the mesh", "file", E.NOT_A_MESH, "is a folder", file="folder.stl"),
        Case("a named pipe (never opened)", "file", E.NOT_A_MESH, "not a regular file", file="fifo.stl"),
        Case("broken symbolic link", "file", E.FILE_NOT_FOUND, "which does not exist", file="broken_link.stl"),
        Case("unreadable file (chmod 000)", "file", E.FILE_NOT_FOUND, "cannot be read", file="unreadable.stl"),
        Case("file outside mesh_roots", "request", E.PATH_NOT_ALLOWED, "mesh_roots", file=f"../{OUTSIDE}/{GOOD}"),
        Case("symlink escaping mesh_roots", "request", E.PATH_NOT_ALLOWED, "mesh_roots", file="escaping_link.stl"),
        Case("a system file", "request", E.PATH_NOT_ALLOWED, "outside the allowed folders", file="/etc/passwd"),
    ]


def inline_cases() -> list[Case]:
    E = ErrorCode
    v, f = arrays(block())

    def index(value: Any, dtype: type = np.int64) -> Callable[[], Arrays]:
        def make() -> Arrays:
            faces = f.astype(dtype)
            faces[0, 0] = value
            return v, faces

        return make

    return [
        Case("inline: empty", "inline", E.EMPTY_MESH, "is empty", inline=lambda: (np.zeros((0, 3)), np.zeros((0, 3)))),
        Case(
            "inline: NaN vertex", "inline", E.NONFINITE_VERTICES, "NaN or infinite", inline=lambda: with_vertex(np.nan)
        ),
        Case(
            "inline: inf vertex", "inline", E.NONFINITE_VERTICES, "NaN or infinite", inline=lambda: with_vertex(np.inf)
        ),
        Case("inline: face index out of range", "inline", E.NOT_A_MESH, "face indices must lie", inline=index(99999)),
        Case("inline: negative index", "inline", E.NOT_A_MESH, "face indices must lie", inline=index(-1), wire=False),
        Case(
            "inline: non-integer index",
            "inline",
            E.NOT_A_MESH,
            "must be integers",
            inline=index(0.5, float),
            wire=False,
        ),
        Case(
            "inline: vertices not N×3",
            "inline",
            E.NOT_A_MESH,
            "N×3",
            inline=lambda: (v[:, :2], f),
            wire=False,
        ),
        Case(
            "inline: 5 million faces",
            "inline",
            E.SIZE_OUT_OF_RANGE,
            f"more than the {MAX_FACES} accepted",
            inline=huge_inline,
            wire=False,
            max_seconds=0.5,
        ),
        Case("inline: 3 m object", "inline", E.SIZE_OUT_OF_RANGE, "3 m across", inline=lambda: arrays(scaled_block(3))),
        Case(
            "inline: unknown units",
            "inline",
            E.BAD_PARAMETER,
            "unknown units 'furlong'",
            inline=lambda: (v, f),
            units="furlong",
        ),
        Case("inline: unknown up axis", "inline", E.BAD_PARAMETER, "up axis must be", inline=lambda: (v, f), up="x"),
    ]


def pose_cases() -> list[Case]:
    E = ErrorCode
    nan = float("nan")
    return [
        Case("pose: NaN position", "pose", E.BAD_POSE, "finite numbers", file=GOOD, pose=(nan, 0.6, 0, 0, 0, 0, 1)),
        Case(
            "pose: inf in quaternion",
            "pose",
            E.BAD_POSE,
            "finite numbers",
            file=GOOD,
            pose=good_pose(quat=(0, 0, float("inf"), 1)),
        ),
        Case("pose: zero quaternion", "pose", E.BAD_POSE, "zero length", file=GOOD, pose=good_pose(quat=(0, 0, 0, 0))),
        Case(
            "pose: non-unit quaternion",
            "pose",
            E.OK,
            file=GOOD,
            pose=good_pose(quat=(0, 0, 0, 2)),
            note="normalised (a zero one is refused)",
        ),
        Case(
            "pose: under the floor",
            "pose",
            E.BELOW_FLOOR,
            "below the floor",
            file=GOOD,
            pose=good_pose((0.1, 0.6, -0.02)),
        ),
        Case(
            "pose: out of reach",
            "pose",
            E.UNREACHABLE_POSE,
            "out of a gripper's reach",
            file=GOOD,
            pose=good_pose((3, 3, 0)),
        ),
        Case(
            "pose: 2 m up in the air",
            "pose",
            E.UNREACHABLE_POSE,
            "out of a gripper's reach",
            file=GOOD,
            pose=good_pose((0.1, 0.6, 2)),
        ),
        Case(
            "pose: inside the robot base",
            "pose",
            E.ARM_COLLISION,
            "overlaps the UR5's base_link",
            file=GOOD,
            pose=good_pose((0, 0, 0)),
        ),
        Case("pose matrix with NaN", "pose", E.BAD_POSE, "finite 4×4", file=GOOD, matrix=nan_matrix, wire=False),
        Case(
            "pose matrix scaled ×2",
            "pose",
            E.BAD_POSE,
            "not a rigid transform",
            file=GOOD,
            matrix=scaled_pose(2.0),
            wire=False,
        ),
        Case(
            "pose matrix mirrored",
            "pose",
            E.BAD_POSE,
            "not a rigid transform",
            file=GOOD,
            matrix=scaled_pose(-1.0),
            wire=False,
        ),
    ]


def parameter_cases() -> list[Case]:
    E = ErrorCode

    def given(overrides: dict[str, Any], expected: ErrorCode, needle: str, name: str, stage: str = "scene") -> Case:
        return Case(name, "parameter", expected, needle, file=GOOD, overrides=overrides, stage=stage)

    return [
        given({"grasp.frobnicate": 1.0}, E.BAD_PARAMETER, "unknown parameter 'grasp.frobnicate'", "unknown name"),
        given({"gripper.mu": 0.5}, E.BAD_PARAMETER, "unknown parameter section 'gripper'", "unknown section"),
        given({"mu": 0.5}, E.BAD_PARAMETER, "has no section", "name without a section"),
        given({"grasp.n_points": "many"}, E.BAD_PARAMETER, "'grasp.n_points' must be an integer", "wrong type (text)"),
        given({"grasp.mu": True}, E.BAD_PARAMETER, "'grasp.mu' must be a number", "wrong type (bool)"),
        given({"scene.grasp_joints": [0.0, 1.0]}, E.BAD_PARAMETER, "list of 6 numbers", "wrong list length"),
        given({"grasp.mu": -0.5}, E.BAD_PARAMETER, "'grasp.mu' = -0.5 is outside", "out of range"),
        given({"grasp.mu": float("nan")}, E.BAD_PARAMETER, "must be finite", "NaN value"),
        given({"scene.min_extent": 0.5}, E.SIZE_OUT_OF_RANGE, "0.5–1 m across", "smallest size above the object's"),
        given({"scene.standoff": 0.9}, E.UNREACHABLE_POSE, "out of a gripper's reach", "standoff beyond reach"),
        given(
            {"grasp.contact_floor_clearance": 0.5},
            E.NO_STABLE_CANDIDATE,
            "0.5 m above the floor",
            "contact floor above the object",
            stage="grasp",
        ),
    ]


def request_cases() -> list[Case]:
    E = ErrorCode
    return [
        Case(
            "both a file and an inline mesh",
            "request",
            E.NOT_A_MESH,
            "either inline (mesh) or as a file",
            file=GOOD,
            inline=lambda: arrays(block()),
        ),
        Case("neither a file nor a mesh", "request", E.EMPTY_MESH, "the mesh is empty"),
        Case(
            "contacts: two points",
            "request",
            E.BAD_CONTACTS,
            "exactly three contacts, got 2",
            file=GOOD,
            contacts=((0.0, 0.0, 0.04), (0.01, 0.0, 0.04)),
        ),
        Case(
            "contacts: a NaN point",
            "request",
            E.BAD_CONTACTS,
            "must be finite",
            file=GOOD,
            contacts=((0.0, 0.0, 0.04), (0.01, 0.0, 0.04), (float("nan"), 0.0, 0.04)),
        ),
        Case(
            "contacts: a point 5 mm off the surface",
            "request",
            E.BAD_CONTACTS,
            "contact 1 lies 5.0 mm from the object's surface",
            file=GOOD,
            contacts=((0.0, 0.0, 0.065), (0.01, 0.0, 0.06), (-0.01, 0.0, 0.06)),
            stage="grasp",
        ),
        Case(
            "contacts: all three on the top face",
            "request",
            E.NO_STABLE_CANDIDATE,
            "the given contacts do not hold the object",
            file=GOOD,
            contacts=((-0.03, 0.0, 0.06), (0.03, 0.01, 0.06), (0.0, -0.02, 0.06)),
            stage="grasp",
        ),
    ]


def by_name() -> dict[str, Case]:
    return {case.name: case for case in cases()}


# ---------------------------------------------------------------- giving a case
def mesh_path(case: Case, allowed: Path) -> str:
    return str(allowed / case.file) if case.file else ""


def mesh_message(vertices: np.ndarray, faces: np.ndarray):
    """``shape_msgs/Mesh`` of raw arrays, NaN and all (a trimesh would be cleaned first)."""
    from geometry_msgs.msg import Point
    from shape_msgs.msg import Mesh, MeshTriangle

    return Mesh(
        vertices=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in vertices],
        triangles=[MeshTriangle(vertex_indices=[int(i) for i in face]) for face in faces],
    )


def object_spec_for(case: Case, allowed: Path):
    """The ``ObjectSpec`` that carries ``case`` (only for ``case.wire``)."""
    from geometry_msgs.msg import Point, Pose

    from pg_msgs.msg import ObjectSpec

    spec = ObjectSpec(mesh_path=mesh_path(case, allowed), units=case.units, up=case.up)
    if case.contacts is not None:
        spec.contacts = [Point(x=x, y=y, z=z) for x, y, z in case.contacts]
    if case.inline is not None:
        spec.mesh = mesh_message(*case.inline())
    if case.pose is not None:
        x, y, z, qx, qy, qz, qw = case.pose
        spec.has_pose = True
        spec.pose_in_base = Pose()
        spec.pose_in_base.position.x, spec.pose_in_base.position.y, spec.pose_in_base.position.z = x, y, z
        o = spec.pose_in_base.orientation
        o.x, o.y, o.z, o.w = qx, qy, qz, qw
    return spec


def request_for(case: Case, allowed: Path):
    """The GenerateGraspCandidates request of ``case``, with the QUICK budgets under its own overrides."""
    from pg_msgs.srv import GenerateGraspCandidates
    from pg_ros.convert import parameters_msg

    return GenerateGraspCandidates.Request(
        object=object_spec_for(case, allowed), parameters=parameters_msg({**QUICK, **case.overrides})
    )


# ---------------------------------------------------------------- judging in the library
@dataclass
class Verdict:
    code: ErrorCode
    message: str
    seconds: float
    notes: tuple[str, ...] = ()


def judge(case: Case, allowed: Path) -> Verdict:
    """What the library answers to ``case``: what a message can carry goes through
    ``pg_ros.convert.scene_from_spec`` (load_mesh/validate, make_scene: what the nodes run, without DDS),
    the rest to ``validate`` or ``make_scene`` themselves; ``grasp`` cases then run the candidate stage."""
    from pg_core.params import ParamError

    start = time.perf_counter()
    try:
        scene = _scene(case, allowed)
    except PgError as exc:
        return Verdict(exc.code, exc.message, time.perf_counter() - start)
    except ParamError as exc:
        return Verdict(ErrorCode.BAD_PARAMETER, str(exc), time.perf_counter() - start)
    return Verdict(ErrorCode.OK, "", time.perf_counter() - start, tuple(scene.repairs) if scene else ())


def _scene(case: Case, allowed: Path):
    from pg_core.mesh import load_mesh, validate
    from pg_core.params import Params
    from pg_core.scene import make_scene
    from pg_ros.convert import parameters_from_msg, parameters_msg, scene_from_spec

    params = parameters_from_msg(parameters_msg({**QUICK, **case.overrides}), Params())
    if case.matrix is not None:
        mesh, _ = load_mesh(mesh_path(case, allowed))
        return make_scene(mesh, params.scene, pose=case.matrix())
    if not case.wire:
        validate(*case.inline(), units=case.units or "auto")
        return None
    scene = scene_from_spec(object_spec_for(case, allowed), params, [str(allowed)])
    if case.stage == "grasp":
        _candidates(scene, params)
    return scene


def _candidates(scene, params) -> None:
    from pg_grasp.pipeline import generate_candidates
    from pg_grasp.sampling import FingerModel

    generate_candidates(scene, params.grasp, FingerModel.from_params(params.traj, params.topopt))


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description="Write the bad-input corpus (and judge it in the library).")
    parser.add_argument("outdir", type=Path)
    parser.add_argument("--judge", action="store_true", help="print each case, its expected and its library answer")
    args = parser.parse_args(argv)
    allowed = write_corpus(args.outdir)
    print(f"wrote the corpus files to {allowed} (and {args.outdir / OUTSIDE}); {len(cases())} cases")
    if args.judge:
        for case in cases():
            verdict = judge(case, allowed)
            mark = "ok " if verdict.code == case.expected and case.needle in verdict.message else "BAD"
            print(
                f"{mark} {case.name:45s} expected {case.expected.name:22s} got {verdict.code.name:22s} "
                f"{verdict.seconds:6.3f} s  {verdict.message[:90]}"
            )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
