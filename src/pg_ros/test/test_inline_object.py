"""An object given as a file travels to a worker inline: the worker's scene is the one built from the file
(same mesh, placement and given contacts), whatever the file's unit, up axis or resting pose."""

import numpy as np
import pytest
import trimesh

from pg_core.errors import ErrorCode, PgError
from pg_core.params import Params
from pg_ros.convert import inline_object, object_spec, point, scene_from_spec


def l_bracket() -> trimesh.Trimesh:
    """An L of two boxes, in millimetres, lying on its side (so the resting pose turns it)."""
    foot = trimesh.creation.box(bounds=[(0, 0, 0), (60, 30, 10)])
    leg = trimesh.creation.box(bounds=[(0, 0, 10), (10, 30, 50)])
    return trimesh.boolean.union([foot, leg], engine="manifold")


@pytest.mark.parametrize("rest", [False, True])
def test_the_inline_object_gives_the_scene_of_its_file(tmp_path, rest):
    path = tmp_path / "bracket.stl"
    l_bracket().export(path)
    spec = object_spec(str(path), units="mm", up="y", rest=rest)
    spec.contacts = [point(p) for p in ([30.0, 0.0, 5.0], [5.0, 30.0, 30.0], [60.0, 15.0, 5.0])]
    params = Params()
    inline = inline_object(spec, params)
    assert inline.mesh_path == "" and inline.units == "m" and len(inline.mesh.triangles) > 0
    from_file, from_inline = scene_from_spec(spec, params), scene_from_spec(inline, params)
    np.testing.assert_array_equal(from_inline.mesh_object.vertices, from_file.mesh_object.vertices)
    np.testing.assert_array_equal(from_inline.mesh_object.faces, from_file.mesh_object.faces)
    np.testing.assert_allclose(from_inline.T_base_object, from_file.T_base_object, atol=1e-12)
    np.testing.assert_allclose(from_inline.contacts_object, from_file.contacts_object, atol=1e-12)


def test_an_inline_object_stays_as_it_is_and_a_file_outside_the_roots_is_refused(tmp_path):
    path = tmp_path / "bracket.stl"
    l_bracket().export(path)
    inline = inline_object(object_spec(str(path), units="mm"), Params())
    assert inline_object(inline, Params()) is inline
    with pytest.raises(PgError) as refused:
        inline_object(object_spec(str(path), units="mm"), Params(), mesh_roots=[str(tmp_path / "elsewhere")])
    assert refused.value.code == ErrorCode.PATH_NOT_ALLOWED
