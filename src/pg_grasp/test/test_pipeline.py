"""The whole stage on small objects placed by the default scene (flange in front, object on the floor)."""

import dataclasses

import numpy as np
import pytest
from grasp_shapes import cube, t_shape

from pg_core.errors import ErrorCode, PgError
from pg_core.params import Params
from pg_core.scene import make_scene
from pg_grasp.pipeline import generate_candidates

# Fewer points than the paper's 1000 and a coarser path grid, to keep each run about a second.
SMALL = dataclasses.replace(Params().grasp, n_points=400, n_candidates=3000, path_voxel=0.003, min_stable=0)


@pytest.fixture(scope="module")
def t_scene():
    return make_scene(t_shape(), Params().scene)


@pytest.fixture(scope="module")
def t_result(t_scene):
    return generate_candidates(t_scene, SMALL)


def test_ranked_candidates_with_consistent_counts(t_scene, t_result):
    c = t_result.counts
    assert c["points"] >= c["points_above_floor"] >= c["points_off_bolts"] >= c["points_with_tip"]
    assert c["points_with_tip"] >= c["points_connected"] > 3
    # Batches of 400 until 400 pass the filter (or point_batches are drawn): the last batch made it.
    assert c["points"] % 400 == 0 and c["points_connected"] >= 400 > c["points_connected"] * (1 - 400 / c["points"])
    assert c["sampled"] == 3000 >= c["stable"] >= c["reachable"] >= c["robust"]
    assert c["reachable"] > 0 and c["returned"] == len(t_result.candidates) == min(c["reachable"], SMALL.max_returned)
    cands = t_result.candidates
    assert [x.rank for x in cands] == list(range(len(cands)))
    fronts = np.array([x.front for x in cands])
    assert np.all(np.diff(fronts) >= 0) and fronts[0] == 0
    for f in np.unique(fronts):
        lengths = [x.finger_length for x in cands if x.front == f]
        assert np.all(np.diff(lengths) >= 0)
    assert set(t_result.timing_s) >= {"freespace", "sampling", "stability", "reachability", "ranking", "total"}
    assert t_result.timing_s["total"] >= sum(v for k, v in t_result.timing_s.items() if k != "total") - 1e-9


def test_points_are_drawn_in_batches_until_enough_pass(t_scene):
    one = generate_candidates(t_scene, dataclasses.replace(SMALL, point_batches=1)).counts
    assert one["points"] == 400 > one["points_connected"]
    capped = generate_candidates(t_scene, dataclasses.replace(SMALL, point_batches=2, n_points=2000))
    assert capped.counts["points"] == 4000 > capped.counts["points_connected"]  # the cap holds: 2 batches at most


def test_candidates_are_on_the_surface_above_the_floor_and_in_equilibrium(t_scene, t_result):
    mesh = t_scene.mesh
    com = mesh.center_mass
    ffo = t_scene.ffo
    for cand in t_result.candidates:
        assert cand.stable and cand.partial_min_wrench >= 0.0
        assert cand.contacts.shape == cand.normals.shape == cand.contact_forces.shape == (3, 3)
        assert np.all(cand.contacts[:, 2] >= t_scene.floor_z + SMALL.contact_floor_clearance)
        _, dist, _ = mesh.nearest.on_surface(cand.contacts)
        assert dist.max() < 1e-9
        np.testing.assert_allclose(np.linalg.norm(cand.normals, axis=1), 1.0)
        # The contact forces hold a unit weight: no net force or torque about the centre of mass.
        f = cand.contact_forces
        np.testing.assert_allclose(f.sum(axis=0), [0.0, 0.0, 1.0], atol=1e-5)
        np.testing.assert_allclose(np.cross(cand.contacts - com, f).sum(axis=0), 0.0, atol=1e-6)
        # Each force pushes into the object, inside its friction cone.
        assert np.all(np.einsum("ij,ij->i", f, -cand.normals) >= -1e-9)
        # The path runs to the finger tips, at most 4 offsets out along the normals (pg_grasp.sampling.TIP_WALK).
        reach = np.linalg.norm(cand.contacts - ffo, axis=1).max() - 4 * Params().traj.offset
        assert cand.finger_length >= reach - 1e-12
    robust = [x for x in t_result.candidates if x.partial_min_wrench > 1e-9]
    assert robust and t_result.candidates[0].partial_min_wrench > 0


def test_a_seed_reproduces_the_candidates(t_scene, t_result):
    again = generate_candidates(t_scene, SMALL)
    assert again.counts == t_result.counts
    for a, b in zip(again.candidates, t_result.candidates):
        np.testing.assert_array_equal(a.contacts, b.contacts)
        assert a.partial_min_wrench == b.partial_min_wrench and a.finger_length == b.finger_length
    other = generate_candidates(t_scene, dataclasses.replace(SMALL, seed=1))
    assert not np.array_equal(other.candidates[0].contacts, t_result.candidates[0].contacts)


def test_progress_reports_every_step_and_cancel_stops(t_scene):
    seen = []
    generate_candidates(t_scene, SMALL, progress=lambda s, f: seen.append((s, f)))
    steps = list(dict.fromkeys(s for s, _ in seen))
    assert steps == ["freespace", "sampling", "stability", "reachability", "ranking"]
    assert all(0.0 <= f <= 1.0 for _, f in seen)
    seen_now = []

    def stop_in_stability():
        return any(s == "stability" for s, _ in seen_now)

    with pytest.raises(PgError) as err:
        generate_candidates(
            t_scene, SMALL, progress=lambda s, f: seen_now.append((s, f)), should_stop=stop_in_stability
        )
    assert err.value.code == ErrorCode.CANCELED
    assert "stability" in {s for s, _ in seen_now} and "ranking" not in {s for s, _ in seen_now}


def test_a_box_on_the_floor_has_no_stable_gc():
    # Its bottom rests on the floor; sides and top carry no friction, so nothing can lift it: no triple is drawn.
    scene = make_scene(cube(0.05), Params().scene)
    with pytest.raises(PgError) as err:
        generate_candidates(scene, dataclasses.replace(SMALL, n_candidates=500))
    assert err.value.code == ErrorCode.NO_STABLE_CANDIDATE
    assert "facing down" in err.value.message and "points_supporting 0" in err.value.message


def test_no_reachable_gc_when_contacts_must_leave_along_their_normals(t_scene):
    # theta_max = 0: every contact must move exactly along its normal at unit speed, impossible for three.
    with pytest.raises(PgError) as err:
        generate_candidates(t_scene, dataclasses.replace(SMALL, theta_max_deg=0.0))
    assert err.value.code == ErrorCode.NO_REACHABLE_CANDIDATE
    assert "reachable 0" in err.value.message


@pytest.mark.parametrize("change", [{"mu": -0.5}, {"cone_sides": 2}, {"n_points": 0}, {"theta_max_deg": float("nan")}])
def test_bad_parameters_are_refused(t_scene, change):
    with pytest.raises(PgError) as err:
        generate_candidates(t_scene, dataclasses.replace(SMALL, **change))
    assert err.value.code == ErrorCode.BAD_PARAMETER
    assert next(iter(change)) in err.value.message


def test_max_returned_caps_the_list(t_scene):
    res = generate_candidates(t_scene, dataclasses.replace(SMALL, max_returned=3))
    assert len(res.candidates) == 3 and res.counts["reachable"] >= 3


def test_collecting_draws_more_batches_until_enough_gcs_are_stable(t_scene, t_result):
    few = dataclasses.replace(SMALL, n_candidates=500)
    once = generate_candidates(t_scene, few)
    assert once.counts["sampled"] == 500
    more = generate_candidates(
        t_scene, dataclasses.replace(few, min_stable=3 * once.counts["stable"] + 1, max_draws=20000)
    )
    assert more.counts["sampled"] > 500 and more.counts["sampled"] % 500 == 0
    assert more.counts["stable"] > 3 * once.counts["stable"] or more.counts["sampled"] == 20000
    # The first batch is the same draw as without collecting.
    first = {tuple(c.contacts.ravel()) for c in once.candidates}
    assert first <= {
        tuple(c.contacts.ravel())
        for c in generate_candidates(
            t_scene, dataclasses.replace(few, max_returned=10**5, min_stable=10**6, max_draws=1500)
        ).candidates
    }
    with pytest.raises(PgError) as err:
        generate_candidates(t_scene, dataclasses.replace(few, min_stable=-1))
    assert err.value.code == ErrorCode.BAD_PARAMETER
