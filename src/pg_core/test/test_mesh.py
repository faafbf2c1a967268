"""Mesh loading, units and every validation error of the foundation issue."""

import numpy as np
import pytest
import trimesh

from pg_core.errors import ErrorCode, PgError
from pg_core.mesh import load_mesh, mesh_hash, validate


def _code(excinfo) -> ErrorCode:
    return excinfo.value.code


@pytest.fixture
def box() -> trimesh.Trimesh:
    return trimesh.creation.box([0.08, 0.06, 0.04])


@pytest.mark.parametrize("ext", ["stl", "obj", "ply", "off", "glb"])
def test_formats_round_trip(tmp_path, box, ext):
    path = tmp_path / f"box.{ext}"
    box.export(path)
    mesh, report = load_mesh(path)
    assert report.units == "m"
    assert mesh.is_watertight
    assert np.isclose(mesh.volume, 0.08 * 0.06 * 0.04, rtol=1e-6)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.stl"
    path.write_bytes(b"")
    with pytest.raises(PgError) as e:
        load_mesh(path)
    assert _code(e) == ErrorCode.EMPTY_MESH


def test_missing_file(tmp_path):
    with pytest.raises(PgError) as e:
        load_mesh(tmp_path / "nope.stl")
    assert _code(e) == ErrorCode.FILE_NOT_FOUND


def test_not_a_mesh(tmp_path):
    path = tmp_path / "garbage.stl"
    path.write_text("this is not an STL file at all\n" * 3)
    with pytest.raises(PgError) as e:
        load_mesh(path)
    assert _code(e) == ErrorCode.NOT_A_MESH


def test_unsupported_extension(tmp_path):
    path = tmp_path / "thing.xyz"
    path.write_text("1 2 3\n")
    with pytest.raises(PgError) as e:
        load_mesh(path)
    assert _code(e) == ErrorCode.NOT_A_MESH
    assert ".xyz" in e.value.message


def test_empty_arrays():
    with pytest.raises(PgError) as e:
        validate(np.zeros((0, 3)), np.zeros((0, 3), dtype=int))
    assert _code(e) == ErrorCode.EMPTY_MESH


def test_nan_vertices(box):
    v = box.vertices.copy()
    v[2, 1] = np.nan
    v[5, 0] = np.inf
    with pytest.raises(PgError) as e:
        validate(v, box.faces)
    assert _code(e) == ErrorCode.NONFINITE_VERTICES
    assert "2 of 8" in e.value.message


def test_bad_face_index(box):
    f = box.faces.copy()
    f[0, 0] = 99
    with pytest.raises(PgError) as e:
        validate(box.vertices, f)
    assert _code(e) == ErrorCode.NOT_A_MESH


def test_degenerate_and_duplicate_faces_are_repaired(box):
    extra = np.array([[0, 0, 1], [1, 2, 2]])  # two zero-area faces
    faces = np.vstack([box.faces, extra, box.faces[:3]])  # and three duplicates
    mesh, report = validate(box.vertices, faces)
    assert report.removed_degenerate == 2
    assert report.removed_duplicate == 3
    assert mesh.is_watertight and len(mesh.faces) == 12


def test_only_degenerate_faces():
    v = np.array([[0, 0, 0], [0.1, 0, 0], [0.2, 0, 0], [0.05, 0.0, 0.0]], dtype=float)
    f = np.array([[0, 1, 2], [0, 1, 3], [1, 2, 3]])
    with pytest.raises(PgError) as e:
        validate(v, f)
    assert _code(e) == ErrorCode.DEGENERATE_MESH


def test_not_watertight_after_repair():
    # A box with a whole side missing cannot be closed by hole filling of a single triangle.
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    keep = sphere.triangles_center[:, 2] < 0.02  # cut the top cap off: a large open boundary
    with pytest.raises(PgError) as e:
        validate(sphere.vertices, sphere.faces[keep])
    assert _code(e) == ErrorCode.NOT_WATERTIGHT


def test_small_hole_is_filled(box):
    mesh, _ = validate(box.vertices, box.faces[1:])
    assert mesh.is_watertight


def test_several_bodies(box):
    other = box.copy().apply_translation([0.2, 0, 0])
    both = trimesh.util.concatenate([box, other])
    with pytest.raises(PgError) as e:
        validate(both.vertices, both.faces)
    assert _code(e) == ErrorCode.MULTIPLE_BODIES
    assert "2 separate bodies" in e.value.message


def test_absurd_size():
    huge = trimesh.creation.box([3000.0, 3000.0, 3000.0])
    with pytest.raises(PgError) as e:
        validate(huge.vertices, huge.faces)
    assert _code(e) == ErrorCode.SIZE_OUT_OF_RANGE
    tiny = trimesh.creation.box([1e-4, 1e-4, 1e-4])
    with pytest.raises(PgError) as e:
        validate(tiny.vertices, tiny.faces)
    assert _code(e) == ErrorCode.SIZE_OUT_OF_RANGE


def test_millimetre_mug_is_caught_not_treated_as_90_m():
    mug_mm = trimesh.creation.cylinder(radius=40.0, height=90.0)  # a mug in millimetres
    with pytest.raises(PgError) as e:
        validate(mug_mm.vertices, mug_mm.faces)
    assert _code(e) == ErrorCode.UNITS_SUSPECT
    assert "--units mm" in e.value.message


def test_millimetres_converted_when_told(tmp_path):
    mug_mm = trimesh.creation.cylinder(radius=40.0, height=90.0)
    path = tmp_path / "mug_mm.stl"
    mug_mm.export(path)
    mesh, report = load_mesh(path, units="mm")
    assert report.units == "mm" and report.scale == 0.001
    assert np.allclose(mesh.extents, [0.08, 0.08, 0.09], atol=1e-6)


def test_unknown_units(box):
    with pytest.raises(PgError) as e:
        validate(box.vertices, box.faces, units="furlong")
    assert _code(e) == ErrorCode.BAD_PARAMETER


def test_inward_normals_fixed(box):
    mesh, _ = validate(box.vertices, box.faces[:, ::-1])
    assert mesh.volume > 0


def test_hash_changes_with_geometry(box):
    other = box.copy().apply_translation([0.001, 0, 0])
    assert mesh_hash(box) == mesh_hash(box.copy())
    assert mesh_hash(box) != mesh_hash(other)


def _sliver(centre, size=0.0003, inverted=True):
    """A 12-face box of ``size`` (m), its faces turned inward as scans and CAD exports leave them."""
    sliver = trimesh.creation.box([size, size, size / 10]).apply_translation(centre)
    if inverted:
        sliver.invert()
    return sliver


def test_debris_shells_inside_the_part_are_dropped_with_a_note():
    part = trimesh.creation.box([0.04, 0.08, 0.045])
    both = trimesh.util.concatenate([part, _sliver([0.005, 0.01, 0.0]), _sliver([-0.01, -0.02, 0.01])])
    mesh, report = validate(both.vertices, both.faces)
    assert len(mesh.faces) == 12 and mesh.volume == pytest.approx(0.04 * 0.08 * 0.045)
    assert report.notes and "dropped 2 debris shell(s)" in report.notes[0] and "2 inside the part" in report.notes[0]


def test_a_cavity_inside_the_part_is_dropped():
    part = trimesh.creation.box([0.05, 0.05, 0.05])
    cavity = trimesh.creation.icosphere(subdivisions=2, radius=0.01)
    cavity.invert()
    mesh, report = validate(*_soup(part, cavity))
    assert mesh.volume == pytest.approx(0.05**3) and "1 inside the part" in report.notes[0]


def test_a_speck_outside_the_part_is_dropped_and_a_real_second_body_is_refused():
    part = trimesh.creation.box([0.04, 0.04, 0.04])
    mesh, report = validate(*_soup(part, _sliver([0.05, 0.0, 0.0], inverted=False)))
    assert len(mesh.faces) == 12 and "1 enclosing under 1 mm3" in report.notes[0]
    other = trimesh.creation.box([0.01, 0.01, 0.01]).apply_translation([0.05, 0, 0])
    with pytest.raises(PgError) as e:
        validate(*_soup(part, other))
    assert _code(e) == ErrorCode.MULTIPLE_BODIES
    assert "1 cm3" in e.value.message and "25 mm from the main one" in e.value.message


def test_overlapping_shells_are_joined_into_one_solid():
    part = trimesh.creation.box([0.04, 0.04, 0.04])
    peg = trimesh.creation.cylinder(radius=0.005, height=0.04).apply_translation([0, 0, 0.03])
    mesh, report = validate(*_soup(part, peg))
    assert mesh.is_watertight and len(mesh.split(only_watertight=False)) == 1
    expected = 0.04**3 + peg.volume * 0.75  # the peg spans z 0.01–0.05 m, the box ends at 0.02 m
    assert mesh.volume == pytest.approx(expected, rel=1e-3) and "joined 1 overlapping" in report.notes[0]


def _soup(*meshes):
    both = trimesh.util.concatenate(list(meshes))
    return both.vertices, both.faces
