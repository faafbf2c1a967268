"""The candidate loop: ranked order, stop after k successes, every result returned."""

import dataclasses
from types import SimpleNamespace

import numpy as np

from pg_core.params import Params
from pg_traj.candidates import optimize_candidates

PARAMS = dataclasses.replace(Params().traj, population=300, max_evals=5000, max_time=30.0)


def test_stops_after_k_successes_and_keeps_failures(slot_case):
    good = slot_case.candidate
    on_floor = good.contacts.copy()
    on_floor[:, 2] = 0.0
    bad = SimpleNamespace(contacts=on_floor, normals=good.normals, rank=0)
    ranked = [
        bad,
        SimpleNamespace(contacts=good.contacts, normals=good.normals, rank=1),
        SimpleNamespace(contacts=good.contacts, normals=good.normals, rank=2),
        SimpleNamespace(contacts=good.contacts, normals=good.normals, rank=3),
    ]
    seen = []
    params = dataclasses.replace(PARAMS, successes=2)
    results = optimize_candidates(
        slot_case.scene, ranked, params, progress=lambda e, c, t, el: seen.append(t["rank"]), world=slot_case.world
    )
    assert [r.rank for r in results] == [0, 1, 2]
    assert [r.success for r in results] == [False, True, True]
    assert results[0].error
    assert set(seen) <= {1, 2} and seen


def test_cancel_before_start_tries_nothing(slot_case):
    results = optimize_candidates(
        slot_case.scene, [slot_case.candidate], Params(), should_stop=lambda: True, world=slot_case.world
    )
    assert results == []
    assert np.all(slot_case.candidate.contacts)  # the candidate is untouched


def test_after_the_stage_time_the_successes_so_far_are_enough(slot_case):
    good = slot_case.candidate
    ranked = [SimpleNamespace(contacts=good.contacts, normals=good.normals, rank=r) for r in range(3)]
    params = dataclasses.replace(PARAMS, successes=3, stage_time=1e-6)
    results = optimize_candidates(slot_case.scene, ranked, params, world=slot_case.world)
    assert [r.rank for r in results] == [0] and results[0].success
