"""STEP parts (ISO 10303-21, from CAD): read the B-rep and tessellate it with OpenCASCADE, through cascadio.

:func:`pg_core.mesh.load_mesh` hands a ``.step`` or ``.stp`` file here; the triangles then go through the same
:func:`pg_core.mesh.validate` as any mesh, so a STEP part is watertight, one body and in metres like the rest.

Units: a STEP file declares its length unit and OpenCASCADE converts it, so the mesh is in metres whatever
the file's unit, and ``--units`` is not needed. The declaration wins over a ``--units`` that contradicts
it: a CAD file's unit is part of the file, not a guess, and the record's repairs then say it was ignored.

Tolerance: OpenCASCADE meshes each face so that its facets lie within ``LINEAR_DEFLECTION`` (0.1 mm) of the
CAD surface and turn by at most ``ANGULAR_DEFLECTION`` (0.2 rad) from one to the next; both are absolute,
whatever the part's size. Contacts are sampled on the facets and fingers keep a 2 mm collision offset from
them: 0.1 mm is 5 % of that offset and well below the stages' millimetre sampling. The angular bound is the
finer one for radii under ~80 mm: OpenCASCADE then steps 0.1 rad along a circle (63 chords around it), so a
facet lies within 0.13 % of the radius of the surface and its normal, which the friction cones use, within
0.05 rad of the surface's. A 120 mm bore is meshed to 0.05 mm, a 10 mm one to 0.012 mm.

Assemblies: the solids of a file become shells of one mesh, and :func:`pg_core.mesh.one_body` decides as for
any mesh: solids that overlap are joined into one rigid part (a boolean union, noted in the repairs), solids
inside another are dropped, and solids apart from each other are refused with MULTIPLE_BODIES naming the
count. Solids that only touch along a shared face are refused too (MULTIPLE_BODIES: their facets meet at
edges of four faces, which no mesh union resolves): join them in CAD.
"""

from __future__ import annotations

import io
import re
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from pg_core.errors import ErrorCode, PgError
from pg_core.mesh import MAX_EXTENT, MIN_EXTENT, UNIT_SCALE, MeshReport, validate

LINEAR_DEFLECTION = 1e-4  # m: the farthest a facet may lie from the CAD surface
ANGULAR_DEFLECTION = 0.2  # rad: the largest angle between neighbouring facets of one face
# cascadio takes its linear tolerance in OpenCASCADE's working unit, millimetres, whatever the file's unit.
CASCADIO_LENGTH_UNIT = 0.001  # m
STEP_MAGIC = b"ISO-10303-21"
STEP_END = b"END-ISO-10303-21"
STEP_END_WINDOW = 256  # bytes at the end of a file where its closing keyword must be (comments may follow)
TESSELLATE_TIMEOUT = 300.0  # s: a part that takes longer holds far more detail than the stages use
DIAGNOSTIC_CHARS = 400  # of OpenCASCADE's messages, quoted in an error
MISSING_BINDING = 3  # the child's exit status when cascadio cannot be imported
# The child: tessellate the STEP at argv[1] into the GLB argv[2] (no file on failure), tolerances in argv[3:5].
# It loads cascadio's compiled core alone: the package's own __init__ also imports trimesh for a GLB extension
# that is not used here, 2 s of start-up on these machines against 0.2 s for the core.
TESSELLATE = f"""
import importlib.util, pathlib, sys
spec = importlib.util.find_spec("cascadio")
if spec is None:
    print("No module named 'cascadio'")
    sys.exit({MISSING_BINDING})
path = next(pathlib.Path(spec.submodule_search_locations[0]).glob("_core.*"))
spec = importlib.util.spec_from_file_location("cascadio._core", path)
core = importlib.util.module_from_spec(spec)
spec.loader.exec_module(core)
core.step_to_glb(sys.argv[1], sys.argv[2], tol_linear=float(sys.argv[3]), tol_angular=float(sys.argv[4]),
                 tol_relative=False, merge_primitives=True)
"""
ANSI_CODES = re.compile(r"\x1b\[[0-9;]*m")
# Metres per length unit a STEP file may declare: SI prefixes of the metre, and the named (conversion-based)
# units CAD systems write.
SI_PREFIXES = {"": 1.0, "KILO": 1e3, "DECI": 1e-1, "CENTI": 1e-2, "MILLI": 1e-3, "MICRO": 1e-6, "NANO": 1e-9}
SI_SYMBOLS = {"": "m", "KILO": "km", "DECI": "dm", "CENTI": "cm", "MILLI": "mm", "MICRO": "um", "NANO": "nm"}
NAMED_UNITS = {"INCH": ("in", 0.0254), "FOOT": ("ft", 0.3048), "MIL": ("mil", 2.54e-5), "YARD": ("yd", 0.9144)}
# Any B-rep or tessellated shape has faces bounded by loops or triangles; a file with none holds no surface.
FACE_ENTITIES = re.compile(rb"FACE_OUTER_BOUND|FACE_BOUND|TRIANGULATED_FACE|TRIANGULATED_SURFACE_SET|POLY_LOOP")
# A unit entity is a complex instance "#id = ( ... LENGTH_UNIT() ... );"; a representation context names the
# ones its lengths are in: "GLOBAL_UNIT_ASSIGNED_CONTEXT((#a,#b,#c))". A conversion-based unit (an inch) refers
# to an SI one (the millimetre) that no context uses directly.
LENGTH_UNIT_ENTITY = re.compile(r"#(\d+)\s*=\s*\(([^;]*?\bLENGTH_UNIT\s*\(\s*\)[^;]*)\)\s*;", re.S)
CONTEXT_UNITS = re.compile(r"\bGLOBAL_UNIT_ASSIGNED_CONTEXT\s*\(\s*\(([^)]*)\)")
SOLID_ENTITIES = re.compile(rb"=\s*(MANIFOLD_SOLID_BREP|BREP_WITH_VOIDS|FACETED_BREP)\s*\(")
SI_UNIT = re.compile(r"\bSI_UNIT\s*\(\s*(\$|\.(\w+)\.)\s*,\s*\.METRE\.\s*\)")
CONVERSION_UNIT = re.compile(r"\bCONVERSION_BASED_UNIT\s*\(\s*'([^']*)'")


@dataclass
class StepMesh:
    """The triangles OpenCASCADE made of a STEP file (metres) and what the file declares."""

    vertices: np.ndarray  # (n, 3) m
    faces: np.ndarray  # (m, 3) vertex indices
    units: list[tuple[str, float]]  # the distinct length units declared: (symbol, metres per unit)
    solids: int  # B-rep solids the file defines (a part used twice in an assembly counts once)


def load_step(
    path: str | Path,
    units: str = "auto",
    min_extent: float = MIN_EXTENT,
    max_extent: float = MAX_EXTENT,
) -> tuple[trimesh.Trimesh, MeshReport]:
    """Read and tessellate a STEP file; return it validated, in metres, with a report (see the module
    docstring for units, tolerance and assemblies). ``units`` is the user's ``--units`` (or ``auto``): the
    file's declaration wins over it, with a note. Raises PgError as :func:`pg_core.mesh.validate` does, and
    NOT_A_MESH or EMPTY_MESH, naming the file, for one that cannot be read or holds no surface."""
    path = Path(path)
    step = read_step(path)
    symbol, scale, notes = unit_report(step.units, units)
    try:
        mesh, report = validate(step.vertices, step.faces, units="m", min_extent=min_extent, max_extent=max_extent)
    except PgError as exc:
        raise _assembly_error(exc, path.name, step.solids) from exc
    report.units, report.scale = symbol, scale
    report.notes.extend(notes)
    return mesh, report


def _assembly_error(exc: PgError, name: str, solids: int) -> PgError:
    """``exc`` from validating a file of ``solids`` solids, said in the file's terms where several solids
    caused it: apart from each other, or touching along a shared face (whose triangles then meet at edges of
    four faces, which no union of the meshes can resolve)."""
    if solids < 2 or exc.code not in (ErrorCode.MULTIPLE_BODIES, ErrorCode.NOT_WATERTIGHT):
        return exc
    if exc.code == ErrorCode.MULTIPLE_BODIES:
        return PgError(exc.code, f"'{name}' is an assembly of {solids} solids: {exc.message}")
    return PgError(
        ErrorCode.MULTIPLE_BODIES,
        f"'{name}' is an assembly of {solids} solids that touch along shared faces ({exc.message}): give one "
        "object (join them into one solid in CAD, a boolean union)",
    )


def read_step(path: Path) -> StepMesh:
    """The tessellated triangles of ``path`` (metres), its declared units and its count of solids."""
    data = path.read_bytes()
    if not data.lstrip(b"\xef\xbb\xbf \t\r\n").startswith(STEP_MAGIC):
        raise PgError(
            ErrorCode.NOT_A_MESH,
            f"'{path.name}' ({len(data)} bytes) is not a STEP file: it does not begin with 'ISO-10303-21;'",
        )
    glb = _tessellate(path)
    try:
        scene = trimesh.load(io.BytesIO(glb), file_type="glb", force="scene", process=False)
        mesh = scene.to_mesh() if scene.graph.nodes_geometry else None
    except Exception as exc:  # trimesh raises many types for a malformed GLB
        raise PgError(ErrorCode.NOT_A_MESH, f"'{path.name}': the tessellated STEP could not be read: {exc}") from exc
    if mesh is None or len(mesh.faces) == 0:
        raise PgError(ErrorCode.EMPTY_MESH, f"'{path.name}' holds no surface OpenCASCADE could tessellate")
    solids = len(SOLID_ENTITIES.findall(data))
    return StepMesh(np.asarray(mesh.vertices), np.asarray(mesh.faces), declared_units(data), solids)


def _tessellate(path: Path) -> bytes:
    """The file's shapes as GLB (metres), meshed to this module's tolerances by cascadio in a child process.

    A child, because OpenCASCADE can crash on a malformed file that still parses (a segmentation fault,
    which would end a node) or take unbounded time, and because it prints its diagnostics itself: the child
    turns a crash or a hang into a PgError and its diagnostics into the message."""
    name = path.name
    with tempfile.TemporaryDirectory(prefix="pg_step_") as folder:
        out = Path(folder) / "part.glb"
        command = [sys.executable, "-I", "-c", TESSELLATE, str(path), str(out)]
        command += [repr(LINEAR_DEFLECTION / CASCADIO_LENGTH_UNIT), repr(ANGULAR_DEFLECTION)]
        try:
            child = subprocess.run(command, capture_output=True, timeout=TESSELLATE_TIMEOUT, check=False)
        except subprocess.TimeoutExpired as exc:
            raise PgError(
                ErrorCode.NOT_A_MESH,
                f"'{name}' could not be tessellated within {TESSELLATE_TIMEOUT:g} s: give a simpler part",
            ) from exc
        said = _diagnostics(child.stdout + child.stderr)
        if child.returncode == MISSING_BINDING:
            raise PgError(
                ErrorCode.INTERNAL, f"reading STEP needs cascadio, which is not installed: ./pg setup ({said})"
            )
        if child.returncode < 0:
            crash = signal.Signals(-child.returncode).name
            raise PgError(
                ErrorCode.NOT_A_MESH,
                f"'{name}' could not be read as STEP: OpenCASCADE crashed on it ({crash}), so the file is "
                f"malformed{': ' + said if said else ''}",
            )
        glb = out.read_bytes() if child.returncode == 0 and out.is_file() else b""
    if glb:
        return glb
    data = path.read_bytes()
    if STEP_END not in data[-STEP_END_WINDOW:]:
        raise PgError(
            ErrorCode.NOT_A_MESH,
            f"'{name}' could not be read as STEP: it ends before 'END-ISO-10303-21;' (cut short?): {said}",
        )
    if FACE_ENTITIES.search(data) is None:
        raise PgError(
            ErrorCode.EMPTY_MESH, f"'{name}' is a STEP file that holds no shape: it has no faces (no B-rep solid)"
        )
    raise PgError(ErrorCode.NOT_A_MESH, f"'{name}' could not be read as STEP: {said or 'OpenCASCADE gave no shape'}")


def _diagnostics(output: bytes) -> str:
    """What OpenCASCADE and the child printed, on one line: its colour codes, banners and blank lines removed,
    the last ``DIAGNOSTIC_CHARS`` characters kept."""
    text = ANSI_CODES.sub("", output.decode("utf-8", "replace"))
    lines = [line.strip(" *\t") for line in text.splitlines()]
    said = "; ".join(line for line in lines if line)
    return said if len(said) <= DIAGNOSTIC_CHARS else "…" + said[-DIAGNOSTIC_CHARS:]


def declared_units(data: bytes) -> list[tuple[str, float]]:
    """The distinct length units the file's representation contexts declare, as (symbol, metres per unit),
    in order of appearance (every LENGTH_UNIT entity where no context names one). A conversion-based unit
    this table does not know is given by its name with NaN metres."""
    text = data.decode("latin-1")
    entities = {int(m.group(1)): m.group(2) for m in LENGTH_UNIT_ENTITY.finditer(text)}
    used = [int(ref) for m in CONTEXT_UNITS.finditer(text) for ref in re.findall(r"#(\d+)", m.group(1))]
    ids = [i for i in dict.fromkeys(used) if i in entities] or list(entities)
    found: list[tuple[str, float]] = []
    for unit in (_length_unit(entities[i]) for i in ids):
        if unit is not None and unit[0] not in {symbol for symbol, _ in found}:
            found.append(unit)
    return found


def _length_unit(entity: str) -> tuple[str, float] | None:
    named = CONVERSION_UNIT.search(entity)
    if named is not None:
        name = named.group(1).strip().upper()
        return NAMED_UNITS.get(name, (name.lower() or "unnamed", float("nan")))
    si = SI_UNIT.search(entity)
    if si is None:
        return None
    prefix = (si.group(2) or "").upper()
    if prefix not in SI_PREFIXES:
        return (f"{prefix.lower()}metre", float("nan"))
    return SI_SYMBOLS[prefix], SI_PREFIXES[prefix]


def unit_report(declared: list[tuple[str, float]], requested: str) -> tuple[str, float, list[str]]:
    """The unit to record for the file (one of the record's units, else ``m``: the mesh's own), its scale to
    metres, and notes: on a declaration the record cannot name, and on a ``requested`` unit (``--units``)
    that the declaration overrode."""
    if requested not in ("auto", *UNIT_SCALE):
        raise PgError(
            ErrorCode.BAD_PARAMETER, f"unknown units '{requested}' (use one of auto, {', '.join(UNIT_SCALE)})"
        )
    if len(declared) != 1:
        said = "no length unit" if not declared else "several length units (" + ", ".join(s for s, _ in declared) + ")"
        notes = [f"the STEP file declares {said}: OpenCASCADE's conversion to metres was taken as it is"]
        if requested != "auto":
            notes.append(f"--units {requested} was ignored: a STEP file's lengths are converted as the file says")
        return "m", 1.0, notes
    symbol, scale = declared[0]
    notes = []
    if requested not in ("auto", symbol):
        notes.append(f"--units {requested} was ignored: the STEP file declares its lengths in {symbol}")
    if symbol in UNIT_SCALE:
        return symbol, scale, notes
    notes.append(f"the STEP file's lengths are in {symbol}, converted to metres")
    return "m", scale if np.isfinite(scale) else 1.0, notes
