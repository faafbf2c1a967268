"""End to end: the optimizer finds collision-free designs, and an independent check agrees."""

import dataclasses
import time
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
from traj_cases import skeleton_hits

from pg_core.errors import ErrorCode
from pg_core.params import Params
from pg_core.scene import make_scene
from pg_traj.energy import Objective
from pg_traj.initialize import initial_design
from pg_traj.optimize import optimize_candidate
from pg_traj.path_collision import collision_world

# Small budgets: these cases take well under a thousand evaluations.
PARAMS = dataclasses.replace(Params().traj, population=300, max_evals=20000, max_time=60.0)


def _solve(case):
    calls = []
    result = optimize_candidate(case.scene, case.candidate, PARAMS, case.world, progress=lambda *a: calls.append(a))
    return result, calls


@pytest.mark.parametrize("name", ["slot_case", "ring_case"])
def test_finds_a_collision_free_design_that_an_independent_check_confirms(name, request):
    case = request.getfixturevalue(name)
    start = initial_design(case.world, case.scene, case.candidate.contacts, case.candidate.normals, PARAMS)
    obj = Objective(case.world, case.scene.T_base_object, start, PARAMS, case.scene.floor_z)
    initial = obj.terms(np.zeros(obj.dimension))
    assert initial["E_g"] + initial["E_t"] > 0.0  # the straight insertion collides: there is work to do

    result, calls = _solve(case)
    assert result.success, result.error
    assert result.error == "" and result.error_code == 0
    assert result.terms["E_g"] == 0.0 and result.terms["E_t"] == 0.0 and result.terms["E_r"] == 0.0
    assert result.keyframes.shape == (PARAMS.n_keyframes, 6)
    assert result.skeleton.shape == (3, PARAMS.finger_joints, 3)
    np.testing.assert_array_equal(result.keyframes[-1], case.scene.q_grasp)
    assert result.arm_clearance > 0.0
    assert 0.0 <= result.contact_depth <= PARAMS.contact_sweep  # room for the pads on the way in
    assert calls and calls[-1][0] == result.evaluations
    assert result.history and result.history[-1][1] == pytest.approx(result.cost)
    # Independent: trimesh's ray caster on the real object, along a dense sampling of the trajectory.
    assert skeleton_hits(case.scene.mesh, result.keyframes, result.skeleton) == 0
    # The same check does see the start's collision with the offset surface (the optimizer's model).
    offset_base = case.world.surface.mesh.apply_transform(case.scene.T_base_object)
    assert skeleton_hits(offset_base, start.keyframes, start.skeleton, end_slack=0.0) > 0


def test_runs_repeat_with_the_same_seed(ring_case):
    a, _ = _solve(ring_case)
    b, _ = _solve(ring_case)
    assert a.evaluations == b.evaluations
    np.testing.assert_array_equal(a.keyframes, b.keyframes)


def test_cancel_returns_the_best_so_far_quickly(slot_case):
    # should_stop is polled from the first evaluation on; the start design (x = 0) collides, so the run
    # cannot have finished before the cancel.
    polls = []
    t0 = time.monotonic()
    result = optimize_candidate(
        slot_case.scene, slot_case.candidate, PARAMS, slot_case.world, should_stop=lambda: polls.append(1) or True
    )
    assert time.monotonic() - t0 < 3.0
    assert polls and result.canceled and not result.success and result.error == "canceled"
    # Canceled in the tip pre-search's first evaluation: the start design (one evaluation) is the best.
    assert result.tip_evaluations == 1 and result.evaluations == 2
    assert np.isfinite(result.cost) and result.cost > 0
    assert result.keyframes.shape == (PARAMS.n_keyframes, 6)


def test_unreachable_contact_fails_with_a_reason(slot_case):
    c = slot_case.candidate
    bottom = c.contacts.copy()
    bottom[:, 2] = 0.0  # on the floor: no finger can get there
    bad = type(c)(contacts=bottom, normals=np.tile([0.0, 0.0, -1.0], (3, 1)), rank=5)
    result = optimize_candidate(slot_case.scene, bad, PARAMS, slot_case.world)
    assert not result.success and result.error and result.rank == 5 and result.error_code != 0


def test_tip_search_screens_out_a_candidate_whose_tips_cannot_get_in():
    """Contacts low on the far side of a wall (30 cm wide, 24 cm tall, seen from the flange): the tips'
    way in crosses it, and the keyframe bounds leave no way round. The candidate ends at the pre-search
    with NO_TRAJECTORY and its reason, before any evaluation of the full search; with the pre-search off,
    the budget goes to the full search. (A 14 cm block is no test: the wrist swings the tips over it.)"""
    mesh = trimesh.creation.box((0.30, 0.02, 0.24))
    scene = make_scene(mesh, Params().scene)
    y = scene.mesh.bounds[1, 1]
    x0 = scene.ffo[0]
    contacts = np.array([[x0 - 0.015, y, 0.04], [x0 + 0.015, y, 0.04], [x0, y, 0.02]])
    cand = SimpleNamespace(contacts=contacts, normals=np.tile([0.0, 1.0, 0.0], (3, 1)), rank=2)
    world = collision_world(mesh, PARAMS.offset, max_vertices=1500, mc_voxel=0.002, use_cache=False)
    params = dataclasses.replace(PARAMS, tip_search_evals=50, tip_search_population=40, max_evals=200)
    screened = optimize_candidate(scene, cand, params, world)
    assert not screened.success and screened.error_code == ErrorCode.NO_TRAJECTORY
    assert "finger tips alone" in screened.error and screened.rank == 2
    assert screened.tip_evaluations == screened.evaluations >= 50
    full = optimize_candidate(scene, cand, dataclasses.replace(params, tip_search_evals=0), world)
    assert not full.success and full.tip_evaluations == 0 and full.evaluations >= 200
    assert "no collision-free design" in full.error and "traj.max_evals is spent" in full.error
