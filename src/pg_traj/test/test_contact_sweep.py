"""How deep the object passes through the contact points on the way in."""

import numpy as np
import trimesh

from pg_core.params import Params
from pg_core.robot import default_robot, solve_ik
from pg_core.scene import make_scene
from pg_core.transforms import transform_points
from pg_traj.contact_sweep import MAX_STEP, contact_depth, contact_paths


def _setup():
    scene = make_scene(trimesh.creation.box((0.06, 0.06, 0.12)), Params().scene)
    # A contact on the face nearest the flange, on the tool axis (the object lies ahead along it).
    axis = scene.T_base_flange[:3, 2]
    mesh = scene.mesh
    hit = mesh.ray.intersects_location(scene.ffo[None], axis[None])[0]
    contact = hit[np.argmin(np.linalg.norm(hit - scene.ffo, axis=1))]
    return scene, axis, contact


def _shifted(scene, shift):
    """Keyframes: the grasp pose moved by ``shift`` (base frame, m), then the grasp."""
    target = scene.T_base_flange.copy()
    target[:3, 3] += shift
    return np.stack([solve_ik(default_robot(), target, scene.q_grasp), scene.q_grasp])


def test_a_contact_pushed_into_the_box_before_the_grasp_is_that_deep():
    scene, axis, contact = _setup()
    depth, which = contact_depth(scene, _shifted(scene, 0.005 * axis), contact[None])
    assert which == 0 and abs(depth - 0.005) < 2e-4


def test_a_straight_approach_along_the_normal_keeps_the_contact_outside():
    scene, axis, contact = _setup()
    assert contact_depth(scene, _shifted(scene, -0.03 * axis), contact[None]) == (0.0, -1)


def test_a_slide_along_the_face_passes_through_nothing_the_tips_would_see():
    # Sliding along the face 1 mm inside it: every pose has the contact 1 mm deep, though a tip 2 mm out
    # along the normal stays outside the 2 mm offset surface.
    scene, axis, contact = _setup()
    side = np.cross(axis, [0.0, 0.0, 1.0])
    keys = np.stack([_shifted(scene, 0.02 * side + 0.001 * axis)[0], _shifted(scene, 0.001 * axis)[0], scene.q_grasp])
    depth, _ = contact_depth(scene, keys, contact[None])
    assert abs(depth - 0.001) < 2e-4


def test_contact_paths_step_and_end_at_the_grasp():
    scene, axis, contact = _setup()
    keys = _shifted(scene, -0.03 * axis)
    paths = contact_paths(scene, keys, contact[None], default_robot())
    assert np.linalg.norm(np.diff(paths[:, 0], axis=0), axis=1).max() <= MAX_STEP * 1.01
    obj = transform_points(np.linalg.inv(scene.T_base_object), contact[None])[0]
    np.testing.assert_allclose(paths[-1, 0], obj, atol=1e-9)
