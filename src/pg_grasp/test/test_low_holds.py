"""The lower floors for parts held near the floor, on tables whose bar's underside is the only hold: found from
the geometry alone, and shown to let the candidate stage hold the bar where the default floors did not."""

import dataclasses

import numpy as np
import pytest
from grasp_shapes import cube, gravity, t_shape, table

from pg_core.errors import ErrorCode, PgError
from pg_core.params import Params, TopoptParams, TrajParams
from pg_core.scene import make_scene
from pg_grasp.low_holds import LOW_CONTACT_FLOOR, floors_to_retry, highest_hold, low_hold_floors
from pg_grasp.pipeline import generate_candidates
from pg_grasp.sampling import FingerModel

SMALL = dataclasses.replace(Params().grasp, n_points=400, n_candidates=3000, path_voxel=0.003, min_stable=0)


def floors(underside: float):
    scene = make_scene(table(underside), Params().scene)
    return scene, low_hold_floors(scene.mesh, scene.floor_z, gravity(), Params().grasp, Params().traj)


def with_changes(holds) -> tuple:
    """The grasp parameters and finger model of the changed floors."""
    overrides = holds.overrides()
    grasp = dataclasses.replace(
        SMALL, contact_floor_clearance=overrides.get("grasp.contact_floor_clearance", SMALL.contact_floor_clearance)
    )
    traj = dataclasses.replace(
        TrajParams(),
        skeleton_floor_clearance=overrides.get("traj.skeleton_floor_clearance", TrajParams().skeleton_floor_clearance),
    )
    return grasp, FingerModel.from_params(traj, TopoptParams())


def test_the_highest_hold_is_the_bars_underside():
    scene = make_scene(table(0.012), Params().scene)
    assert highest_hold(scene.mesh, scene.floor_z, gravity()) == pytest.approx(0.012, abs=1e-9)
    on_floor = make_scene(cube(), Params().scene)
    assert highest_hold(on_floor.mesh, on_floor.floor_z, gravity()) == 0.0


@pytest.mark.parametrize("underside", [0.012, 0.009])
def test_lower_floors_let_the_candidates_hold_a_low_bar(underside):
    """At the default floors no GC holds the bar (the finger's path has no room under it); at the floors
    found, candidates hold it by its underside."""
    scene, holds = floors(underside)
    assert holds is not None and holds.changes, holds
    names = {change.name: change for change in holds.changes}
    assert names["traj.skeleton_floor_clearance"].after < TrajParams().skeleton_floor_clearance
    if underside < Params().grasp.contact_floor_clearance:
        assert names["grasp.contact_floor_clearance"].after == LOW_CONTACT_FLOOR
    else:
        assert "grasp.contact_floor_clearance" not in names
    with pytest.raises(PgError) as err:
        generate_candidates(scene, SMALL)
    assert err.value.code == ErrorCode.NO_STABLE_CANDIDATE
    grasp, finger = with_changes(holds)
    result = generate_candidates(scene, grasp, finger)
    assert result.candidates
    undersides = [np.isclose(c.contacts[:, 2] - scene.floor_z, underside, atol=1e-6).any() for c in result.candidates]
    assert all(undersides)  # the bar's underside is the only surface that carries the weight


def test_a_hold_too_low_for_any_finger_says_how_high_one_must_be():
    _, holds = floors(0.006)
    assert holds is not None and holds.changes == ()
    assert "6.0 mm above the floor" in holds.reason and "at least 8.2 mm up" in holds.reason


def test_parts_with_high_holds_or_none_change_nothing():
    for mesh in (t_shape(), cube()):
        scene = make_scene(mesh, Params().scene)
        assert low_hold_floors(scene.mesh, scene.floor_z, gravity(), Params().grasp, Params().traj) is None
    _, high = floors(0.030)
    assert high is None


def test_a_retry_is_proposed_only_for_no_stable_candidate_at_the_default_floors():
    scene = make_scene(table(0.009), Params().scene)

    def proposed(code=ErrorCode.NO_STABLE_CANDIDATE, **sections):
        params = Params()
        for section, values in sections.items():
            setattr(params, section, dataclasses.replace(getattr(params, section), **values))
        return floors_to_retry(code, scene.mesh, scene.floor_z, gravity(), params)

    assert proposed().changes
    assert proposed(ErrorCode.NO_REACHABLE_CANDIDATE) is None
    assert proposed(grasp={"low_hold_retry": False}) is None
    assert proposed(grasp={"contact_floor_clearance": 0.005}) is None  # the user's own floor
    assert proposed(traj={"skeleton_floor_clearance": 0.004}) is None
