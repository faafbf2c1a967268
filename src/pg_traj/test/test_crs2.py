"""The numba CRS2-LM against NLopt's GN_CRS2_LM, which it ports; its simplex sampling; its stops."""

import dataclasses
import math

import nlopt
import numpy as np
import pytest

from pg_core.errors import PgError
from pg_core.params import Params
from pg_traj.crs2 import crs2_lm, floyd_pick, mt_seed, urand
from pg_traj.energy import Objective
from pg_traj.initialize import initial_design

PARAMS = dataclasses.replace(Params().traj, population=60, max_evals=1500, rtol=0.0, max_time=0.0)


def _objective(case, threads=1):
    """The case's objective with the floor clearance 1 mm above the grasp pose's FFO: E_r is at least 1 mm
    for every design, so no design is collision-free and a run spends its whole budget; the collision terms
    still decide between the designs."""
    floor = case.scene.ffo[2] - case.scene.floor_z + 0.001
    params = dataclasses.replace(PARAMS, threads=threads, floor_clearance=floor)
    start = initial_design(case.world, case.scene, case.candidate.contacts, case.candidate.normals, params)
    return Objective(case.world, case.scene.T_base_object, start, params, case.scene.floor_z)


def _nlopt_run(obj, population, max_evals, rtol, seed):
    """NLopt's own run with full evaluations: the evaluations, the best and the improvements."""
    seen = {"evals": 0, "best": math.inf, "x": None, "improved": []}

    def f(x, grad):
        cost = obj.terms(x)["cost"]
        seen["evals"] += 1
        if cost < seen["best"]:
            seen["best"], seen["x"] = cost, x.copy()
            seen["improved"].append((seen["evals"], cost))
        return cost

    opt = nlopt.opt(nlopt.GN_CRS2_LM, obj.dimension)
    nlopt.srand(seed)
    opt.set_lower_bounds(obj.lower)
    opt.set_upper_bounds(obj.upper)
    opt.set_population(population)
    opt.set_maxeval(max_evals)
    opt.set_ftol_rel(rtol)
    opt.set_min_objective(f)
    opt.optimize(np.zeros(obj.dimension))
    return seen


def _improvements(search):
    """The history's entries where the best improved (the others are every HISTORY_PERIOD evaluations)."""
    out, best = [], math.inf
    for evals, cost in search.history:
        if cost < best:
            out.append((evals, cost))
            best = cost
    return out


def test_the_port_repeats_nlopt_exactly(slot_case):
    """With NLopt's sampling and random stream the port visits NLopt's points: the same number of
    evaluations (past the budget, as NLopt checks it only after a rejected trial), the same improvements at
    the same evaluations, the same best point to the bit. NLopt evaluates everything in full; the port cuts
    most rejected trials short at the population's worst (its cutoff), which changes none of its decisions."""
    obj = _objective(slot_case)
    ref = _nlopt_run(obj, PARAMS.population, PARAMS.max_evals, 0.0, 7)
    ours = crs2_lm(obj, PARAMS.population, PARAMS.max_evals, 0.0, 7, exact_nlopt=True)
    assert not ours.solved and ours.reason == "max_evals"
    assert ours.evals == ref["evals"] > PARAMS.max_evals
    assert _improvements(ours) == ref["improved"] and len(ref["improved"]) > 5
    np.testing.assert_array_equal(ours.best_x, ref["x"])
    assert ours.best_cost == ref["best"]
    assert ours.cut_short > 200
    full = obj.terms(ours.best_x)
    assert ours.best_terms == {k: full[k] for k in ("E_g", "E_t", "E_r", "L", "cost")}


def test_rtol_stops_where_nlopt_stops(ring_case):
    """The relative tolerance on the best cost (NLopt's ftol_rel) ends both runs at the same evaluation."""
    obj = _objective(ring_case)
    ref = _nlopt_run(obj, 40, 100000, 1e-3, 3)
    ours = crs2_lm(obj, 40, 100000, 1e-3, 3, exact_nlopt=True)
    assert ours.reason == "rtol" and ours.evals == ref["evals"] < 100000
    assert ours.best_cost == ref["best"]


def test_threads_and_sampling(slot_case):
    """Two threads per evaluation leave the search unchanged; Floyd's sampling (the default) runs the same
    algorithm on another random stream, and repeats itself."""
    one = crs2_lm(_objective(slot_case), PARAMS.population, PARAMS.max_evals, 0.0, 7)
    two = crs2_lm(_objective(slot_case, threads=2), PARAMS.population, PARAMS.max_evals, 0.0, 7)
    again = crs2_lm(_objective(slot_case), PARAMS.population, PARAMS.max_evals, 0.0, 7)
    exact = crs2_lm(_objective(slot_case), PARAMS.population, PARAMS.max_evals, 0.0, 7, exact_nlopt=True)
    for other in (two, again):
        assert other.evals == one.evals and other.cut_short == one.cut_short
        np.testing.assert_array_equal(other.best_x, one.best_x)
        assert other.history == one.history
    assert one.history != exact.history
    # The same start: the population is drawn before any trial, from the same stream.
    assert one.history[:1] == exact.history[:1]


def test_floyd_draws_every_subset_alike():
    """n distinct values of [0, k), each value equally often (k = 12, n = 5: each in 5/12 of the draws), and
    each of the C(6, 2) = 15 pairs of a smaller case equally often."""
    mt = mt_seed(1)
    pick = np.zeros(5, np.int64)
    counts = np.zeros(12)
    draws = 24000
    for _ in range(draws):
        floyd_pick(mt, 12, 5, pick)
        assert len(set(pick.tolist())) == 5 and pick.min() >= 0 and pick.max() < 12
        counts[pick] += 1
    expected = draws * 5 / 12
    assert np.abs(counts - expected).max() < 4 * math.sqrt(expected)
    pairs = {}
    pick2 = np.zeros(2, np.int64)
    for _ in range(15000):
        floyd_pick(mt, 6, 2, pick2)
        key = tuple(sorted(pick2.tolist()))
        pairs[key] = pairs.get(key, 0) + 1
    assert len(pairs) == 15 and max(pairs.values()) - min(pairs.values()) < 8 * math.sqrt(1000)


def test_the_random_stream_is_mt19937():
    """The state and the draws are numpy's RandomState (the reference MT19937) for the same seed."""
    mt = mt_seed(5489)
    ref = np.random.RandomState(5489)
    ours = [urand(mt, 0.0, 1.0) for _ in range(1000)]  # crosses a state refill (624 words)
    np.testing.assert_array_equal(ours, ref.random_sample(1000))


def test_cancel_time_budget_and_bad_population(slot_case):
    obj = _objective(slot_case)
    canceled = crs2_lm(obj, 60, 10**9, 0.0, 0, should_stop=lambda: True)
    assert canceled.canceled and canceled.evals == 1 and canceled.best_terms["cost"] == obj(np.zeros(obj.dimension))
    timed = crs2_lm(obj, 60, 10**9, 0.0, 0, max_time=0.3)
    assert timed.reason == "max_time" and timed.evals > 60
    with pytest.raises(PgError, match="population"):
        crs2_lm(obj, obj.dimension, 100, 0.0, 0)
