"""STEP parts: declared units honoured, tessellation within its tolerance, volume, watertightness, assemblies
and unreadable files, on STEP files the tests write themselves (tests/step_files.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh
from step_files import block_with_hole, box, pallet_profile, step_text, write_step

from pg_core import step
from pg_core.errors import ErrorCode, PgError
from pg_core.mesh import load_mesh, mesh_hash
from pg_core.step import ANGULAR_DEFLECTION, LINEAR_DEFLECTION, declared_units, unit_report

ROOT = Path(__file__).resolve().parents[3]
BLOCK = (0.08, 0.06, 0.04)  # m
BORE = 0.01  # m, radius of the block's hole
# A bore this wide is where the linear tolerance, not the angular one, sets the facets (above ~80 mm).
WIDE_BLOCK, WIDE_BORE = (0.3, 0.3, 0.05), 0.12


def _raises(path, code: ErrorCode, **kwargs) -> PgError:
    with pytest.raises(PgError) as excinfo:
        load_mesh(path, **kwargs)
    assert excinfo.value.code == code, excinfo.value
    return excinfo.value


def _bore_sag(mesh: trimesh.Trimesh, radius: float) -> tuple[float, int]:
    """Largest gap (m) between the bore's facets and its cylinder, at the chords' midpoints, and the number of
    chords around it."""
    v = mesh.vertices
    on_bore = np.abs(np.linalg.norm(v[:, :2], axis=1) - radius) < 1e-7
    wall = mesh.faces[on_bore[mesh.faces].all(axis=1)]
    edges = wall[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2)
    ends = v[edges]
    around = np.abs(ends[:, 0, 2] - ends[:, 1, 2]) < 1e-9  # chords of a ring, not the seams along the bore
    middle = ends[around].mean(axis=1)
    sag = radius - np.linalg.norm(middle[:, :2], axis=1)
    return float(sag.max()), int(np.sum(on_bore & (np.abs(v[:, 2]) < 1e-9)))


@pytest.mark.parametrize("unit", ["mm", "m", "in"])
def test_the_declared_unit_is_honoured(tmp_path, unit):
    part = block_with_hole(BLOCK, BORE)
    mesh, report = load_mesh(write_step(tmp_path / f"block_{unit}.step", [part], unit))
    # Outer faces are planes, meshed exactly: the extents hold to float32 round-off of the tessellation.
    assert np.allclose(mesh.extents, BLOCK, atol=1e-6)
    assert report.units == unit and report.notes == []
    assert report.scale == pytest.approx({"mm": 0.001, "m": 1.0, "in": 0.0254}[unit])


@pytest.mark.parametrize("unit", ["mm", "m"])
def test_volume_and_watertight(tmp_path, unit):
    part = block_with_hole(BLOCK, BORE)
    mesh, _ = load_mesh(write_step(tmp_path / "block.step", [part], unit))
    assert mesh.is_watertight and mesh.is_volume
    assert len(mesh.split(only_watertight=False)) == 1
    assert mesh.volume == pytest.approx(part.volume(), rel=0.01)
    # The bore's polygon is inscribed in the circle, so the part can only gain volume, and little of it.
    assert 0.0 <= mesh.volume - part.volume() < 0.001 * part.volume()


@pytest.mark.parametrize("unit", ["mm", "m"])
def test_facets_lie_within_the_linear_tolerance_in_metres_whatever_the_file_unit(tmp_path, unit):
    mesh, _ = load_mesh(write_step(tmp_path / "wide.step", [block_with_hole(WIDE_BLOCK, WIDE_BORE)], unit))
    sag, chords = _bore_sag(mesh, WIDE_BORE)
    assert sag <= LINEAR_DEFLECTION
    # The angular tolerance alone would give 2π / (ANGULAR_DEFLECTION / 2) chords (OpenCASCADE steps half of
    # it along a circle) and a sag of 0.15 mm here: more chords show the linear tolerance took effect.
    assert chords > 2 * np.pi / (ANGULAR_DEFLECTION / 2) + 1


def test_a_small_bore_is_set_by_the_angular_tolerance(tmp_path):
    mesh, _ = load_mesh(write_step(tmp_path / "block.step", [block_with_hole(BLOCK, BORE)], "mm"))
    sag, chords = _bore_sag(mesh, BORE)
    # What the module docstring states: OpenCASCADE steps half the angular bound along a circle.
    assert chords >= 2 * np.pi / (ANGULAR_DEFLECTION / 2)
    assert sag <= BORE * (1 - np.cos(ANGULAR_DEFLECTION / 2)) < LINEAR_DEFLECTION


def test_the_step_part_matches_an_independently_meshed_stl_of_it(tmp_path):
    """The same block built by exact booleans (a 720-sided bore) and loaded as STL: the STEP part's surface
    lies within the tessellation tolerance of it, both ways, and encloses the same volume."""
    step_mesh, _ = load_mesh(write_step(tmp_path / "block.step", [block_with_hole(BLOCK, BORE)], "mm"))
    solid = trimesh.creation.box(BLOCK).difference(
        trimesh.creation.cylinder(radius=BORE, height=2 * BLOCK[2], sections=720), engine="manifold"
    )
    solid.apply_translation([0.0, 0.0, BLOCK[2] / 2])
    solid.export(tmp_path / "block.stl")
    stl_mesh, _ = load_mesh(tmp_path / "block.stl", units="m")
    distances = []
    for a, b in ((step_mesh, stl_mesh), (stl_mesh, step_mesh)):
        points, _ = trimesh.sample.sample_surface(a, 1500, seed=1)  # about 1 ms a point to measure
        distances.append(trimesh.proximity.closest_point(b, np.vstack([points, a.vertices]))[1].max())
    assert max(distances) <= LINEAR_DEFLECTION
    assert step_mesh.volume == pytest.approx(stl_mesh.volume, rel=1e-3)


def test_the_pallet_as_step_is_the_pallet_of_the_bench(tmp_path):
    """The prism that tests/test_step_design.py designs encloses the same solid as bench/objects/pallet.stl."""
    step_mesh, report = load_mesh(write_step(tmp_path / "pallet.step", [pallet_profile()], "mm"))
    stl_mesh, _ = load_mesh(ROOT / "bench/objects/pallet.stl", units="m")
    assert report.units == "mm"
    assert np.allclose(step_mesh.bounds, stl_mesh.bounds, atol=1e-6)
    assert step_mesh.volume == pytest.approx(stl_mesh.volume, rel=1e-6)
    points, _ = trimesh.sample.sample_surface(step_mesh, 1500, seed=2)
    assert trimesh.proximity.closest_point(stl_mesh, points)[1].max() < 1e-6


def test_units_that_contradict_the_file_are_ignored_with_a_note(tmp_path):
    path = write_step(tmp_path / "block.step", [block_with_hole(BLOCK, BORE)], "mm")
    mesh, report = load_mesh(path, units="m")
    assert np.allclose(mesh.extents, BLOCK, atol=1e-6)
    assert report.units == "mm"
    assert report.notes == ["--units m was ignored: the STEP file declares its lengths in mm"]
    assert load_mesh(path, units="mm")[1].notes == []
    assert _raises(path, ErrorCode.BAD_PARAMETER, units="furlong").message.startswith("unknown units 'furlong'")


@pytest.mark.parametrize("name", ["part.stp", "PART.STEP"])
def test_stp_and_upper_case_extensions(tmp_path, name):
    mesh, _ = load_mesh(write_step(tmp_path / name, [block_with_hole(BLOCK, BORE)], "mm"))
    assert np.allclose(mesh.extents, BLOCK, atol=1e-6)


def test_the_same_file_gives_the_same_mesh(tmp_path):
    """Tessellation runs in parallel; the result must still be the same, as mesh_hash keys caches on it."""
    path = write_step(tmp_path / "block.step", [block_with_hole(BLOCK, BORE)], "mm")
    assert mesh_hash(load_mesh(path)[0]) == mesh_hash(load_mesh(path)[0])


def test_an_assembly_of_separate_solids_is_refused_naming_the_count(tmp_path):
    solids = [box((-0.05, -0.02, 0.0), (-0.01, 0.02, 0.04)), box((0.01, -0.02, 0.0), (0.05, 0.02, 0.04))]
    error = _raises(write_step(tmp_path / "pair.step", solids, "mm"), ErrorCode.MULTIPLE_BODIES)
    assert "'pair.step' is an assembly of 2 solids" in error.message
    assert "2 separate bodies" in error.message and "20 mm from the main one" in error.message


def test_an_assembly_of_solids_that_touch_is_refused(tmp_path):
    solids = [box((-0.04, -0.02, 0.0), (0.0, 0.02, 0.04)), box((0.0, -0.02, 0.0), (0.04, 0.02, 0.04))]
    error = _raises(write_step(tmp_path / "stack.step", solids, "mm"), ErrorCode.MULTIPLE_BODIES)
    assert "'stack.step' is an assembly of 2 solids that touch along shared faces" in error.message


def test_overlapping_solids_are_joined_into_one_rigid_part(tmp_path):
    first, second = box((-0.04, -0.02, 0.0), (0.01, 0.02, 0.04)), box((-0.01, -0.02, 0.0), (0.04, 0.02, 0.04))
    mesh, report = load_mesh(write_step(tmp_path / "joined.step", [first, second], "mm"))
    assert mesh.is_watertight and len(mesh.split(only_watertight=False)) == 1
    assert mesh.volume == pytest.approx(first.volume() + second.volume() - 0.02 * 0.04 * 0.04, rel=1e-6)
    assert report.notes == ["joined 1 overlapping shell(s) into the part (a boolean union)"]


def test_a_text_file_that_is_not_step(tmp_path):
    path = tmp_path / "notes.step"
    path.write_text("a drawing, not a part\n")
    error = _raises(path, ErrorCode.NOT_A_MESH)
    assert "'notes.step'" in error.message and "not a STEP file" in error.message


def test_a_truncated_step_file(tmp_path):
    text = step_text([block_with_hole(BLOCK, BORE)], "mm")
    path = tmp_path / "cut.step"
    path.write_text(text[: len(text) // 2])
    error = _raises(path, ErrorCode.NOT_A_MESH)
    assert "'cut.step' could not be read as STEP" in error.message


def test_a_step_file_with_no_shape(tmp_path):
    path = tmp_path / "nothing.step"
    path.write_text("ISO-10303-21;\nHEADER;\nENDSEC;\nDATA;\nENDSEC;\nEND-ISO-10303-21;\n")
    error = _raises(path, ErrorCode.EMPTY_MESH)
    assert "'nothing.step'" in error.message and "holds no shape" in error.message


def test_an_empty_step_file(tmp_path):
    path = tmp_path / "empty.stp"
    path.write_bytes(b"")
    assert "empty.stp" in _raises(path, ErrorCode.EMPTY_MESH).message


def test_a_step_shell_that_is_not_closed_is_refused(tmp_path):
    """The bore's face missing from the B-rep leaves two round holes in the surface: refused as for any mesh."""
    text = step_text([block_with_hole(BLOCK, BORE)], "mm")
    bore = next(line.split(" = ")[0] for line in text.splitlines() if "ADVANCED_FACE" in line and ".F.)" in line)
    shell = next(line for line in text.splitlines() if "CLOSED_SHELL" in line)
    text = text.replace(shell, shell.replace(f"{bore},", "").replace("CLOSED_SHELL", "OPEN_SHELL"))
    brep = next(line for line in text.splitlines() if "MANIFOLD_SOLID_BREP" in line)
    surface = brep.replace("MANIFOLD_SOLID_BREP('',", "SHELL_BASED_SURFACE_MODEL('',(").replace(");", "));")
    path = tmp_path / "open.step"
    path.write_text(text.replace(brep, surface))
    assert "not watertight" in _raises(path, ErrorCode.NOT_WATERTIGHT).message


def test_a_malformed_entity_is_refused_naming_the_file(tmp_path):
    """A surface model given a shell where STEP wants a list of them: OpenCASCADE 8 crashes on it, which the
    child process it runs in turns into an error."""
    text = step_text([block_with_hole(BLOCK, BORE)], "mm").replace("MANIFOLD_SOLID_BREP", "SHELL_BASED_SURFACE_MODEL")
    path = tmp_path / "malformed.step"
    path.write_text(text)
    assert "'malformed.step' could not be read as STEP" in _raises(path, ErrorCode.NOT_A_MESH).message


def test_a_crash_of_opencascade_is_an_error(tmp_path, monkeypatch):
    monkeypatch.setattr(step, "TESSELLATE", "import os, signal; os.kill(os.getpid(), signal.SIGSEGV)")
    error = _raises(write_step(tmp_path / "part.step", [box((0, 0, 0), (0.02, 0.02, 0.02))]), ErrorCode.NOT_A_MESH)
    assert "OpenCASCADE crashed on it (SIGSEGV)" in error.message


def test_a_tessellation_past_its_time_is_an_error(tmp_path, monkeypatch):
    monkeypatch.setattr(step, "TESSELLATE", "import time; time.sleep(60)")
    monkeypatch.setattr(step, "TESSELLATE_TIMEOUT", 1.0)
    error = _raises(write_step(tmp_path / "slow.step", [box((0, 0, 0), (0.02, 0.02, 0.02))]), ErrorCode.NOT_A_MESH)
    assert "'slow.step' could not be tessellated within 1 s" in error.message


def test_a_missing_binding_is_an_internal_error(tmp_path, monkeypatch):
    monkeypatch.setattr(
        step, "TESSELLATE", step.TESSELLATE.replace('find_spec("cascadio")', 'find_spec("cascadio_absent")')
    )
    error = _raises(write_step(tmp_path / "part.step", [box((0, 0, 0), (0.02, 0.02, 0.02))]), ErrorCode.INTERNAL)
    assert "needs cascadio, which is not installed" in error.message


# An OpenCASCADE-written context (its line breaks as written) and a unit-less SI length of a conversion unit.
OCC_CONTEXT = b"""#113 = ( GEOMETRIC_REPRESENTATION_CONTEXT(3)
GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#117)) GLOBAL_UNIT_ASSIGNED_CONTEXT
((#114,#115,#116)) REPRESENTATION_CONTEXT('Context #1',
  '3D Context with UNIT and UNCERTAINTY') );
#114 = ( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );
#115 = ( NAMED_UNIT(*) PLANE_ANGLE_UNIT() SI_UNIT($,.RADIAN.) );
"""
FOOT_CONTEXT = b"""#9 = ( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT($,.METRE.) );
#10 = ( CONVERSION_BASED_UNIT('FOOT',#11) LENGTH_UNIT() NAMED_UNIT(#12) );
#13 = ( GEOMETRIC_REPRESENTATION_CONTEXT(3) GLOBAL_UNIT_ASSIGNED_CONTEXT((#10,#14,#15)) REPRESENTATION_CONTEXT('','') );
"""


def test_declared_units_are_read_from_the_representation_context():
    assert declared_units(OCC_CONTEXT) == [("mm", 0.001)]
    assert declared_units(FOOT_CONTEXT) == [("ft", 0.3048)]
    assert declared_units(step_text([box((0, 0, 0), (0.01, 0.01, 0.01))], "in").encode()) == [("in", 0.0254)]
    assert declared_units(b"#1 = CARTESIAN_POINT('',(0.,0.,0.));") == []


def test_a_unit_the_record_cannot_name_is_recorded_as_metres_with_a_note():
    assert unit_report([("ft", 0.3048)], "auto") == (
        "m",
        0.3048,
        ["the STEP file's lengths are in ft, converted to metres"],
    )
    symbol, scale, notes = unit_report([], "mm")
    assert (symbol, scale) == ("m", 1.0)
    assert notes[0].startswith("the STEP file declares no length unit") and notes[1].startswith("--units mm")
