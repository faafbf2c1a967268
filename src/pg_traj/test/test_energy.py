"""The objective E_g + E_t + λ1·E_r + λ2·L on designs whose answer is known."""

import dataclasses
from itertools import pairwise

import numpy as np
import pytest
import trimesh

from pg_core.params import Params
from pg_core.robot import default_robot, solve_ik
from pg_core.scene import make_scene
from pg_core.transforms import invert, transform_points
from pg_traj.energy import Design, Objective, fk, kinematic_chain, linearize
from pg_traj.initialize import finger_tips, initial_keyframes
from pg_traj.path_collision import collision_world

PARAMS = Params().traj


@pytest.fixture(scope="module")
def front_case():
    """A 6 cm cube in front of the flange, three contacts on its face towards the flange (normal −y)."""
    mesh = trimesh.creation.box((0.06, 0.06, 0.06))
    scene = make_scene(mesh, Params().scene)
    y = scene.mesh.bounds[0, 1]
    contacts = np.array([[scene.ffo[0] - 0.015, y, 0.04], [scene.ffo[0] + 0.015, y, 0.04], [scene.ffo[0], y, 0.02]])
    normals = np.tile([0.0, -1.0, 0.0], (3, 1))
    world = collision_world(mesh, PARAMS.offset, max_vertices=1500, mc_voxel=0.002, use_cache=False)
    tips = finger_tips(world, scene, contacts, normals)
    # Straight fingers from the FFO to the tips, joints evenly along them (flange frame).
    tips_f = transform_points(invert(scene.T_base_flange), tips)
    m = PARAMS.finger_joints
    skeleton = np.stack([np.linspace(np.zeros(3), t, m) for t in tips_f])
    keys = initial_keyframes(scene, contacts, PARAMS)
    return scene, world, Design(skeleton, keys), contacts


def test_numba_fk_matches_fk_batch():
    robot = default_robot()
    chain = kinematic_chain(robot)
    q = np.random.default_rng(0).uniform(-3, 3, (20, 6))
    ref = robot.fk_batch(q)
    out = np.empty((4, 4))
    for qi, r in zip(q, ref):
        fk(qi, *chain, out)
        np.testing.assert_allclose(out, r, atol=1e-12)


def test_objective_zero_for_a_collision_free_design(front_case):
    scene, world, design, _ = front_case
    obj = Objective(world, scene.T_base_object, design, PARAMS, scene.floor_z)
    terms = obj.terms(np.zeros(obj.dimension))
    assert terms["E_g"] == 0.0 and terms["E_t"] == 0.0 and terms["E_r"] == 0.0 and terms["L"] == 0.0
    assert obj(np.zeros(obj.dimension)) == 0.0
    assert obj.dimension == 3 * (PARAMS.finger_joints - 2) * 3 + (PARAMS.n_keyframes - 2) * 6


def test_objective_positive_when_a_finger_passes_through(front_case):
    scene, world, design, _ = front_case
    skeleton = design.skeleton.copy()
    centre_f = transform_points(invert(scene.T_base_flange), scene.mesh.bounds.mean(axis=0))
    skeleton[0, 2] = centre_f  # the third joint of finger 0 in the middle of the cube
    obj = Objective(world, scene.T_base_object, Design(skeleton, design.keyframes), PARAMS, scene.floor_z)
    terms = obj.terms(np.zeros(obj.dimension))
    assert terms["E_g"] > 0.02 and terms["E_t"] > 0.0
    assert terms["cost"] >= terms["E_g"] + terms["E_t"]
    # Moving that joint back out by x (finger joints come first in x) lowers the cost.
    x = np.zeros(obj.dimension)
    x[3:6] = -0.01 * (centre_f - design.skeleton[0, 2]) / np.linalg.norm(centre_f - design.skeleton[0, 2])
    assert obj(x) < terms["cost"]


def test_grasp_in_the_floor_raises_e_r(front_case):
    scene, world, design, _ = front_case
    robot = default_robot()
    low = []
    for q in design.keyframes:
        t = robot.fk(q)
        t[2, 3] -= 0.05
        low.append(solve_ik(robot, t, q))
    low = np.array(low)
    obj = Objective(world, scene.T_base_object, Design(design.skeleton, low), PARAMS, scene.floor_z)
    terms = obj.terms(np.zeros(obj.dimension))
    ffo_z = robot.fk(low[-1])[2, 3]
    assert terms["E_r"] >= PARAMS.floor_clearance - ffo_z - 1e-9
    assert terms["cost"] >= PARAMS.lambda1 * terms["E_r"]
    base = Objective(world, scene.T_base_object, design, PARAMS, scene.floor_z).terms(np.zeros(obj.dimension))
    assert base["E_r"] == 0.0


def test_linear_pieces_stay_within_d_lin(front_case):
    _, _, design, _ = front_case
    robot = default_robot()
    chain = kinematic_chain(robot)
    keys = design.keyframes.copy()
    keys[1:-1, 3:] += np.deg2rad([30.0, -20.0, 80.0])  # wrist swings: strongly curved paths
    joints = design.skeleton.reshape(-1, 3)
    qs, _ = linearize(keys, joints, PARAMS.d_lin, *chain)
    assert len(qs) > len(keys)
    worst = 0.0
    for a, b in pairwise(qs):
        u = np.linspace(0, 1, 21)[:, None]
        frames = robot.fk_batch(a + u * (b - a))
        p = np.einsum("tij,pj->tpi", frames[:, :3, :3], joints) + frames[:, None, :3, 3]
        chord = p[:1] + u[:, :, None] * (p[-1:] - p[:1])
        worst = max(worst, float(np.linalg.norm(p - chord, axis=2).max()))
    # The ¼-½-¾ test is a sampled check: allow a little over d_lin between the samples.
    assert worst <= 1.2 * PARAMS.d_lin


@pytest.mark.parametrize("case_name", ["front", "slot"])
def test_culling_keeps_every_term(front_case, case_name):
    """Skipping the samples that the swept-patch bound shows to miss the object changes no term: the
    culled and the full evaluation agree on random designs all over the search box (many of them colliding)."""
    if case_name == "front":
        scene, world, design, _ = front_case
    else:
        from traj_cases import slot_case

        from pg_traj.initialize import initial_design

        case = slot_case()
        scene, world = case.scene, case.world
        design = initial_design(world, scene, case.candidate.contacts, case.candidate.normals, PARAMS)
    culled = Objective(world, scene.T_base_object, design, PARAMS, scene.floor_z)
    full = Objective(world, scene.T_base_object, design, PARAMS, scene.floor_z, cull=False)
    rng = np.random.default_rng(3)
    # The box itself, and twice its size (fingers pushed further into the object).
    xs = np.vstack([rng.uniform(culled.lower, culled.upper, (60, culled.dimension)),
                    rng.uniform(2 * culled.lower, 2 * culled.upper, (60, culled.dimension))])  # fmt: skip
    colliding = 0
    for x in xs:
        a, b = culled.terms(x), full.terms(x)
        for k in ("E_g", "E_t", "E_r", "L"):
            assert a[k] == pytest.approx(b[k], abs=1e-12), (k, x)
            assert (a[k] == 0.0) == (b[k] == 0.0), (k, x)
        colliding += b["E_g"] > 0.0 or b["E_t"] > 0.0
    assert colliding >= 10  # the comparison covers colliding designs, not only free ones


def test_cutoff_stops_at_a_lower_bound_of_the_cost(front_case):
    """Below the cost the cutoff changes nothing; at or above it the evaluation may stop early, but only
    with a cost of at least the cutoff and terms that do not exceed the full ones."""
    scene, world, design, _ = front_case
    obj = Objective(world, scene.T_base_object, design, PARAMS, scene.floor_z)
    rng = np.random.default_rng(5)
    xs = rng.uniform(2 * obj.lower, 2 * obj.upper, (60, obj.dimension))
    cut = 0
    for x in xs:
        full = obj.terms(x)
        assert full["complete"]
        if full["cost"] == 0.0:
            continue
        same = obj.terms(x, cutoff=full["cost"] * 1.000001)
        assert same["complete"] and same["cost"] == full["cost"]
        for fraction in (0.05, 0.5, 1.0):
            early = obj.terms(x, cutoff=fraction * full["cost"])
            assert early["cost"] >= fraction * full["cost"]
            assert early["cost"] <= full["cost"] + 1e-12
            for k in ("E_g", "E_t", "E_r", "L"):
                assert early[k] <= full[k] + 1e-12
            cut += not early["complete"]
    assert cut >= 30  # the early stop does happen


def test_threads_give_the_same_terms(front_case):
    """Two threads sharing an evaluation (``traj.threads``) give every complete evaluation bit for bit, and
    stop early exactly where one thread does (complete ⇔ cost < cutoff)."""
    scene, world, design, _ = front_case
    one = Objective(world, scene.T_base_object, design, PARAMS, scene.floor_z)
    two = Objective(world, scene.T_base_object, design, dataclasses.replace(PARAMS, threads=2), scene.floor_z)
    rng = np.random.default_rng(7)
    xs = rng.uniform(2 * one.lower, 2 * one.upper, (60, one.dimension))
    stopped = 0
    for x in xs:
        a, b = one.terms(x), two.terms(x)
        assert a == b
        cutoff = 0.5 * a["cost"]
        a, b = one.terms(x, cutoff), two.terms(x, cutoff)
        assert a["complete"] == b["complete"]
        if b["complete"]:
            assert a == b
        else:
            assert b["cost"] >= cutoff
            stopped += 1
    assert stopped >= 20
