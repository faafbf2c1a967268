"""A grasp given by hand: the contacts of a sampled GC given back reproduce it; points off the surface, too
close together, under the contact floor or not holding the object are refused with what is wrong; the
contacts travel through an ObjectSpec in the mesh's own unit and up axis."""

import dataclasses

import numpy as np
import pytest
import trimesh
from grasp_shapes import t_shape

from pg_core.errors import ErrorCode, PgError
from pg_core.params import Params
from pg_core.scene import make_scene
from pg_core.transforms import invert, transform_points
from pg_grasp.pipeline import generate_candidates
from pg_ros.convert import object_spec, scene_from_spec

SMALL = dataclasses.replace(Params().grasp, n_points=400, n_candidates=3000, path_voxel=0.003, min_stable=0)


@pytest.fixture(scope="module")
def sampled():
    scene = make_scene(t_shape(), Params().scene)
    return scene, generate_candidates(scene, SMALL).candidates[0]


def given_scene(scene, contacts_object):
    return dataclasses.replace(scene, contacts_object=np.asarray(contacts_object, dtype=float))


def in_object_frame(scene, points_base):
    return transform_points(invert(scene.T_base_object), points_base)


def test_the_contacts_of_a_sampled_gc_given_back_give_that_gc(sampled):
    scene, best = sampled
    result = generate_candidates(given_scene(scene, in_object_frame(scene, best.contacts)), SMALL)
    (only,) = result.candidates
    np.testing.assert_allclose(only.contacts, best.contacts, atol=1e-9)
    np.testing.assert_allclose(only.normals, best.normals, atol=1e-9)
    assert only.partial_min_wrench == pytest.approx(best.partial_min_wrench, rel=1e-6, abs=1e-12)
    assert only.finger_length == pytest.approx(best.finger_length, rel=1e-9)
    np.testing.assert_allclose(only.contact_forces, best.contact_forces, atol=1e-6)
    assert result.counts["given"] == 1 and result.counts["returned"] == 1 and result.info["given"] is True


def test_points_near_the_surface_are_moved_onto_it_and_far_ones_refused(sampled):
    scene, best = sampled
    near = best.contacts + 0.0005 * best.normals  # half a millimetre out
    (only,) = generate_candidates(given_scene(scene, in_object_frame(scene, near)), SMALL).candidates
    np.testing.assert_allclose(only.contacts, best.contacts, atol=1e-6)
    far = best.contacts.copy()
    far[1] += 0.003 * best.normals[1]
    with pytest.raises(PgError) as refused:
        generate_candidates(given_scene(scene, in_object_frame(scene, far)), SMALL)
    assert refused.value.code == ErrorCode.BAD_CONTACTS and "contact 2 lies 3.0 mm from" in refused.value.message


def test_two_contacts_in_one_place_are_refused(sampled):
    scene, best = sampled
    twice = best.contacts[[0, 0, 2]]
    with pytest.raises(PgError) as refused:
        generate_candidates(given_scene(scene, in_object_frame(scene, twice)), SMALL)
    assert refused.value.code == ErrorCode.BAD_CONTACTS and "contacts 1 and 2 lie 0.0 mm apart" in refused.value.message


def test_contacts_on_top_do_not_hold_the_object(sampled):
    scene, _ = sampled
    on_top = [[-0.03, 0.0, 0.06], [0.03, 0.005, 0.06], [0.0, -0.01, 0.06]]  # the bar's upper face, object frame
    with pytest.raises(PgError) as refused:
        generate_candidates(given_scene(scene, on_top), SMALL)
    assert refused.value.code == ErrorCode.NO_STABLE_CANDIDATE
    assert "the given contacts do not hold the object" in refused.value.message


def test_a_contact_under_the_contact_floor_names_the_parameter(sampled):
    scene, best = sampled
    low = in_object_frame(scene, best.contacts)
    low[2] = [0.01, 0.0, 0.004]  # on the stem's side, 4 mm above the floor
    with pytest.raises(PgError) as refused:
        generate_candidates(given_scene(scene, low), SMALL)
    assert refused.value.code == ErrorCode.BAD_CONTACTS
    assert "contact 3" in refused.value.message and "grasp.contact_floor_clearance" in refused.value.message


def test_contacts_travel_in_the_object_spec_in_the_meshs_unit_and_up_axis(tmp_path):
    """The T in millimetres with y up: its contacts given in the file's numbers land where the same points of
    the mesh land in the object frame."""
    y_up = t_shape().apply_scale(1000.0).apply_transform(trimesh.transformations.rotation_matrix(-np.pi / 2, [1, 0, 0]))
    path = tmp_path / "t_mm_y_up.stl"
    y_up.export(path)
    in_file = np.asarray(y_up.vertices[:3])
    scene = scene_from_spec(object_spec(mesh_path=str(path), units="mm", up="y", contacts=in_file), Params())
    np.testing.assert_allclose(scene.contacts_object, t_shape().vertices[:3], atol=1e-9)  # metres, z up
    for wrong in (in_file[:2], np.vstack([in_file[:2], [np.nan, 0, 0]])):
        with pytest.raises(PgError) as refused:
            scene_from_spec(object_spec(mesh_path=str(path), units="mm", up="y", contacts=wrong), Params())
        assert refused.value.code == ErrorCode.BAD_CONTACTS
