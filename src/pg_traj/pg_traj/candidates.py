"""The candidate loop (issue 4 point 6): try ranked grasp candidates in order until enough succeed."""

from __future__ import annotations

import time
from collections.abc import Iterable

from pg_core.params import Params, TrajParams
from pg_core.robot import UR5
from pg_core.scene import Scene
from pg_traj.optimize import ProgressFn, StopFn, TrajResult, optimize_candidate
from pg_traj.path_collision import CollisionWorld, collision_world


def optimize_candidates(
    scene: Scene,
    candidates: Iterable,
    params: Params | TrajParams,
    progress: ProgressFn | None = None,
    should_stop: StopFn | None = None,
    world: CollisionWorld | None = None,
    robot: UR5 | None = None,
) -> list[TrajResult]:
    """Optimize each candidate (objects with ``.contacts``, ``.normals``, (3, 3) base frame, and ``.rank``),
    in the order given (pg_grasp returns them best first), until ``successes`` of them succeed, the
    candidates run out, ``should_stop()`` is true, or ``stage_time`` seconds have passed with at least one
    success (checked between candidates). Returns every attempted candidate's result.

    ``progress`` gets the per-candidate figures; its terms dict also holds ``candidate`` (the index in
    this call) and ``rank``.
    """
    traj = params.traj if isinstance(params, Params) else params
    world = world or collision_world(scene.mesh_object, traj.offset)
    results: list[TrajResult] = []
    start = time.monotonic()
    for index, candidate in enumerate(candidates):
        if should_stop is not None and should_stop():
            break
        if 0 < traj.stage_time < time.monotonic() - start and any(r.success for r in results):
            break
        rank = int(getattr(candidate, "rank", index))

        def report(evals: int, cost: float, terms: dict, elapsed: float, index: int = index, rank: int = rank) -> None:
            if progress is not None:
                progress(evals, cost, {**terms, "candidate": index, "rank": rank}, elapsed)

        result = optimize_candidate(scene, candidate, traj, world, report, should_stop, robot)
        result.rank = rank
        results.append(result)
        if result.canceled or sum(r.success for r in results) >= traj.successes:
            break
    return results
