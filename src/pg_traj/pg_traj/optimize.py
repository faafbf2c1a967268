"""Search for a collision-free skeleton + insert trajectory for one grasp candidate.

Controlled random search with local mutation (CRS2-LM: NLopt's ``GN_CRS2_LM`` ported to numba,
:mod:`pg_traj.crs2`) minimises :class:`pg_traj.energy.Objective` over the box bounds (intermediate finger
joints ±``finger_joint_bound`` metres, intermediate keyframe joints ±``keyframe_bounds_deg``), with the
population, the relative tolerance (``rtol``, on the objective value as the authors' release sets it), the
evaluation and time budgets and the seed of :class:`pg_core.params.TrajParams`: a run repeats exactly.

It stops as soon as an evaluation has E_g = E_t = E_r = 0 (a collision-free design; L may be non-zero),
when ``should_stop()`` says so (a cancel), or when CRS2's own criteria end it. The whole UR5 is
then checked along the trajectory (:mod:`pg_traj.arm_check`): a design whose arm touches the object or the
floor is not a success; nor is one on whose way in the object passes deeper than ``contact_sweep`` through a
contact point, where its pad will be (:mod:`pg_traj.contact_sweep`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from pg_core.errors import ErrorCode, PgError
from pg_core.params import TrajParams
from pg_core.robot import UR5, default_robot
from pg_core.scene import Scene
from pg_core.transforms import invert, transform_points
from pg_traj.arm_check import arm_clearance
from pg_traj.contact_sweep import contact_depth
from pg_traj.crs2 import ProgressFn, Search, StopFn, crs2_lm
from pg_traj.energy import Design, Objective
from pg_traj.initialize import initial_design
from pg_traj.path_collision import CollisionWorld, collision_world


@dataclass
class TrajResult:
    """Outcome for one grasp candidate.

    ``skeleton`` (3, m, 3) is in the flange frame (tool0 at the grasp pose), joint 0 the FFO and joint
    m−1 the contact itself (the optimizer's finger ends at the tip on the offset surface, ``offset`` outside
    the contact along its normal: the collision model's own end point). ``keyframes`` (n, 6) rad, approach
    first, grasp last. ``terms``: E_g, E_t (m), E_r (m), L (rad²) of the best design. ``arm_clearance``:
    least distance (m) of the UR5 links to the object and the floor along the trajectory (negative:
    penetration depth bound; ``nan`` when not checked). ``history``: (evaluations, best cost) pairs.
    """

    success: bool
    keyframes: np.ndarray
    skeleton: np.ndarray
    cost: float
    terms: dict
    evaluations: int
    elapsed_s: float
    arm_clearance: float
    error: str = ""
    rank: int = -1
    error_code: int = 0
    canceled: bool = False
    history: list = field(default_factory=list)
    search_cpu_s: float = math.nan  # CPU seconds of this process inside the CRS2 search (optimizer + evaluations)
    cut_short: int = 0  # evaluations stopped once their cost reached the population's worst (see crs2)
    tip_evaluations: int = 0  # of ``evaluations``, those of the finger-tip pre-search (see tip_search)
    contact_depth: float = math.nan  # m the object passes through a contact on the way in (see contact_sweep)


STOPS = {
    "max_evals": "the evaluation budget traj.max_evals is spent",
    "max_time": "the time budget traj.max_time is spent",
    "rtol": "the best cost improved by less than traj.rtol",
}  # why a search that found no design ended (crs2's reasons)


def run_crs(
    objective: Objective,
    params: TrajParams,
    progress: ProgressFn | None = None,
    should_stop: StopFn | None = None,
) -> Search:
    """Minimise ``objective`` from x = 0 with CRS2-LM (:func:`pg_traj.crs2.crs2_lm`) at the population,
    tolerance, budgets and seed of ``params``."""
    return crs2_lm(
        objective,
        int(params.population),
        int(params.max_evals),
        float(params.rtol),
        int(params.seed),
        float(params.max_time),
        progress,
        should_stop,
    )


def tip_search(
    world: CollisionWorld,
    scene: Scene,
    design: Design,
    params: TrajParams,
    progress: ProgressFn | None = None,
    should_stop: StopFn | None = None,
    robot: UR5 | None = None,
) -> Search:
    """CRS2 over the keyframes alone for the three finger tips: each finger shrunk to its tip point.

    A relaxation of the whole problem (no finger bodies; the tips and the FFO keep their floor terms): every
    collision-free design also clears the tips, so a candidate whose tips find no way in within this small
    budget (a few traced paths per evaluation, ``tip_search_population`` and ``tip_search_evals`` instead of
    the full population and budget: 1-4 s) is given up before the full search would spend its budget on it.
    Returns the search. The full search keeps the paper's start (x = 0) rather than the tips' solution: that
    start did not save evaluations (bench notes in README).
    """
    tips = design.skeleton[:, -1:, :]
    points = Design(np.concatenate([tips, tips], axis=1), design.keyframes)
    tip_params = dataclasses.replace(
        params,
        finger_joints=2,
        population=max(params.tip_search_population, 6 * (params.n_keyframes - 2) + 1),
        max_evals=params.tip_search_evals,
    )
    objective = Objective(world, scene.T_base_object, points, tip_params, scene.floor_z, robot)
    return run_crs(objective, tip_params, progress, should_stop)


def optimize_candidate(
    scene: Scene,
    candidate,
    params: TrajParams,
    world: CollisionWorld | None = None,
    progress: ProgressFn | None = None,
    should_stop: StopFn | None = None,
    robot: UR5 | None = None,
) -> TrajResult:
    """Co-optimize skeleton and trajectory for ``candidate`` (anything with ``.contacts`` and ``.normals``,
    (3, 3) base frame, and optionally ``.rank``). Failures (no initial curve, unreachable approach, no
    collision-free design, arm collision) come back as a result with ``success`` False and ``error`` set."""
    robot = robot or default_robot()
    start = time.monotonic()
    rank = int(getattr(candidate, "rank", -1))
    contacts = np.asarray(candidate.contacts, dtype=float).reshape(3, 3)
    normals = np.asarray(candidate.normals, dtype=float).reshape(3, 3)
    world = world or collision_world(scene.mesh_object, params.offset)
    try:
        design = initial_design(world, scene, contacts, normals, params)
    except PgError as exc:
        return _failure(params, rank, exc.code, exc.message, start)
    objective = Objective(world, scene.T_base_object, design, params, scene.floor_z, robot)
    tip_evals = 0
    search = None
    if params.tip_search_evals > 0:
        tips = tip_search(world, scene, design, params, progress, should_stop, robot)
        tip_evals = tips.evals
        if tips.canceled:  # the best so far is the start design: one evaluation of it
            search = run_crs(objective, params, None, lambda: True)
        elif not tips.solved:
            t = tips.best_terms
            result = _failure(
                params,
                rank,
                ErrorCode.NO_TRAJECTORY,
                f"the finger tips alone find no collision-free way in ({tips.evals} evaluations of the tip "
                f"pre-search; at best their paths still cross the object over {t.get('E_t', math.nan):.4g} m "
                f"and dip {t.get('E_r', math.nan):.4g} m below the floor clearances)",
                start,
            )
            result.evaluations = result.tip_evaluations = tip_evals
            return result
    if search is None:
        counted = progress
        if progress is not None and tip_evals:  # feedback counts the pre-search's evaluations too

            def counted(evals: int, cost: float, terms: dict, elapsed: float) -> None:
                progress(tip_evals + evals, cost, terms, elapsed)

        search = run_crs(objective, params, counted, should_stop)
    best = objective.design(search.best_x)
    skeleton = _with_contacts(best, scene, contacts)
    elapsed = time.monotonic() - start
    result = TrajResult(
        success=False,
        keyframes=best.keyframes,
        skeleton=skeleton,
        cost=float(search.best_cost),
        terms={k: float(search.best_terms.get(k, math.nan)) for k in ("E_g", "E_t", "E_r", "L")},
        evaluations=tip_evals + search.evals,
        elapsed_s=elapsed,
        tip_evaluations=tip_evals,
        arm_clearance=math.nan,
        rank=rank,
        canceled=search.canceled,
        history=search.history,
        search_cpu_s=search.search_cpu_s,
        cut_short=search.cut_short,
    )
    if search.canceled:
        result.error, result.error_code = "canceled", int(ErrorCode.CANCELED)
        return result
    if not search.solved:
        t = result.terms
        result.error = (
            f"no collision-free design in {search.evals} evaluations "
            f"(E_g {t['E_g']:.4g} m, E_t {t['E_t']:.4g} m, E_r {t['E_r']:.4g} m; {STOPS[search.reason]})"
        )
        result.error_code = int(ErrorCode.NO_TRAJECTORY)
        return result
    clearance = arm_clearance(scene, best.keyframes, robot=robot)
    result.arm_clearance = clearance
    result.elapsed_s = time.monotonic() - start
    if clearance < params.arm_clearance or clearance <= 0.0:
        result.error = (
            f"the arm comes within {clearance:.4f} m of the object or the floor (needs > {params.arm_clearance} m)"
        )
        result.error_code = int(ErrorCode.ARM_COLLISION)
        return result
    depth, which = contact_depth(scene, best.keyframes, contacts, robot)
    result.contact_depth = depth
    result.elapsed_s = time.monotonic() - start
    if depth > params.contact_sweep:
        result.error = (
            f"the object passes {depth * 1000:.2f} mm through contact {which} on the way in, which would cut its "
            f"pad away (allowed {params.contact_sweep * 1000:.2f} mm)"
        )
        result.error_code = int(ErrorCode.NO_TRAJECTORY)
        return result
    result.success = True
    return result


def _with_contacts(design: Design, scene: Scene, contacts: np.ndarray) -> np.ndarray:
    """The skeleton with each finger's last joint moved from the tip back onto its contact (flange frame)."""
    skel = design.skeleton.copy()
    skel[:, -1] = transform_points(invert(scene.T_base_flange), contacts)
    return skel


def _failure(params: TrajParams, rank: int, code: ErrorCode, message: str, start: float) -> TrajResult:
    m, n = params.finger_joints, params.n_keyframes
    return TrajResult(
        success=False,
        keyframes=np.zeros((n, 6)),
        skeleton=np.zeros((3, m, 3)),
        cost=math.inf,
        terms={},
        evaluations=0,
        elapsed_s=time.monotonic() - start,
        arm_clearance=math.nan,
        error=message,
        rank=rank,
        error_code=int(code),
    )
