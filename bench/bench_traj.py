"""Benchmark of the trajectory + skeleton co-optimization (pg_traj), at the paper's defaults.

Per object and grasp candidate it prints: the world build time (offset surface, geodesic table, culling grid;
cached on disk afterwards), objective evaluations per CPU-second at the start design (x = 0) and at random
points of the search box (what CRS's initial population costs), and for the full CRS2 run the evaluations to
success, the evaluations per CPU-second over the whole candidate ("ev/s run": initial design, search and arm
check) and inside the CRS2 search alone ("ev/s CRS": pg_traj.crs2 and the objective), the share of evaluations
cut short ("cut %": stopped once their cost reached the CRS2 population's worst, which CRS2 discards; see
pg_traj.crs2), evaluations per wall-clock second ("ev/s wall") and the seconds per candidate. The per-CPU-
second figures are per core: with ``--threads 2`` they count both threads' CPU time (spinning between
evaluations included). Two reference lines end the report: the CRS2 overhead at the population (NLopt's own
cost per evaluation with a trivial objective, so all of it is the optimizer and its Python callback, beside
the trial step of pg_traj.crs2, its port), and a segment-query comparison of the numba collision code (culling
grid + triangle grid) against trimesh's embree caster (``intersects_location`` with multiple hits), which also
tells how fast the machine runs at the time (its speed drifts by up to ~45 % here).

Objects: the tests' fork-lift slot box and ring (hand-picked contacts), and evaluation-set objects with
candidates from pg_grasp (``--grasp NAME ...``: the top ``--per-object`` candidates; ``NAME:R1,R2``: ranks
R1 and R2).

Usage: python bench/bench_traj.py [--max-time 120] [--grasp mug bunny front_key:5] [--per-object 2]
       [--population 10000] [--threads 1]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("pg_core", "pg_grasp", "pg_traj"):
    sys.path.insert(0, str(ROOT / "src" / pkg))
sys.path.insert(0, str(ROOT / "src" / "pg_traj" / "test"))
sys.path.insert(0, str(ROOT / "bench" / "objects"))

from pg_core.params import Params  # noqa: E402
from pg_traj.crs2 import mt_seed, random_trial  # noqa: E402
from pg_traj.energy import Objective  # noqa: E402
from pg_traj.initialize import initial_design  # noqa: E402
from pg_traj.optimize import optimize_candidate  # noqa: E402
from pg_traj.path_collision import collision_world, path_collision  # noqa: E402


def evals_per_cpu_second(objective: Objective, xs: np.ndarray) -> float:
    objective(xs[0])
    start = time.process_time()
    for x in xs:
        objective(x)
    return len(xs) / max(time.process_time() - start, 1e-9)


def cases(args):
    import traj_cases

    for name in ("slot_case", "ring_case"):
        case_fn = getattr(traj_cases, name)
        scene, cand = case_fn().scene, case_fn().candidate
        yield name.replace("_case", ""), scene, [cand]
    if args.grasp:
        from evaluation_set import entry_by_name, entry_setup

        from pg_grasp.pipeline import generate_candidates
        from pg_grasp.sampling import FingerModel

        for spec in args.grasp:
            obj, _, ranks = spec.partition(":")
            _, scene, params = entry_setup(entry_by_name(obj))
            t = time.monotonic()
            found = generate_candidates(scene, params.grasp, FingerModel.from_params(params.traj, params.topopt))
            print(f"# {obj}: pg_grasp gave {len(found.candidates)} candidates in {time.monotonic() - t:.1f} s")
            if ranks:
                yield obj, scene, [found.candidates[int(r)] for r in ranks.split(",")]
            else:
                yield obj, scene, found.candidates[: args.per_object]


def crs_overhead(population: int, dimension: int = 30, evaluations: int = 60000) -> str:
    """CPU µs per evaluation of NLopt's GN_CRS2_LM outside a trivial objective (what pg_traj.crs2 replaced:
    Vitter's method A scans the whole population for each trial, and each evaluation is a Python callback),
    beside the port's trial step with NLopt's sampling and with Floyd's (its default)."""
    import nlopt

    opt = nlopt.opt(nlopt.GN_CRS2_LM, dimension)
    nlopt.srand(0)
    opt.set_lower_bounds(-np.ones(dimension))
    opt.set_upper_bounds(np.ones(dimension))
    opt.set_population(population)
    opt.set_maxeval(population + evaluations)
    opt.set_min_objective(lambda x, grad: float(x[0] * x[0] + x[1]))
    t = time.process_time()
    opt.optimize(np.zeros(dimension))
    spent = time.process_time() - t
    ps = np.random.default_rng(0).uniform(-1.0, 1.0, (population, dimension))
    lb, ub = -np.ones(dimension), np.ones(dimension)
    trial = {}
    for exact in (True, False):
        _trials(mt_seed(0), ps, lb, ub, exact, 10)
        t = time.process_time()
        _trials(mt_seed(0), ps, lb, ub, exact, evaluations)
        trial[exact] = (time.process_time() - t) * 1e6 / evaluations
    return (
        f"CRS2 overhead, population {population}, {dimension} dimensions: NLopt with a trivial objective "
        f"{spent * 1e6 / opt.get_numevals():.1f} µs per evaluation (optimizer + Python callback); "
        f"pg_traj.crs2's trial step {trial[True]:.2f} µs with NLopt's sampling, {trial[False]:.2f} µs with Floyd's"
    )


@nb.njit
def _trials(mt, ps, lb, ub, exact, count):
    x, pick = np.empty(ps.shape[1]), np.empty(ps.shape[1], np.int64)
    for i in range(count):
        random_trial(mt, ps, i % ps.shape[0], x, lb, ub, exact, pick)
    return x


def segment_query_comparison(world, n: int = 20000) -> str:
    """The same random segments near the surface through pg_traj's collision code and through trimesh/embree."""
    rng = np.random.default_rng(0)
    mesh = world.surface.mesh
    lo, hi = mesh.bounds
    a = rng.uniform(lo - 0.01, hi + 0.01, (n, 3))
    b = a + rng.normal(0.0, 0.02, (n, 3))
    segs = np.stack([a, b], axis=1)
    path_collision(world, segs[:10])
    t = time.process_time()
    path_collision(world, segs)
    ours = time.process_time() - t
    d = b - a
    length = np.linalg.norm(d, axis=1)
    t = time.process_time()
    mesh.ray.intersects_location(a, d / length[:, None], multiple_hits=True)
    theirs = time.process_time() - t
    return (
        f"segment queries ({n} segments, all crossings): pg_traj {ours * 1e6 / n:.2f} µs/segment "
        f"(inside + wrap-around included), trimesh/embree {theirs * 1e6 / n:.2f} µs/segment (crossings only)"
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--max-time", type=float, default=120.0, help="s per candidate (paper defaults: 600)")
    ap.add_argument("--population", type=int, default=Params().traj.population)
    ap.add_argument("--grasp", nargs="*", default=[], help="evaluation-set objects to run pg_grasp on")
    ap.add_argument("--per-object", type=int, default=2)
    ap.add_argument("--random", type=int, default=300, help="random points for the throughput figure")
    ap.add_argument("--threads", type=int, default=1, help="threads per evaluation (traj.threads)")
    args = ap.parse_args()
    params = dataclasses.replace(
        Params().traj, max_time=args.max_time, population=args.population, threads=args.threads
    )
    header = (
        f"{'object':<10} {'cand':>4} {'world s':>7} {'ev/s x=0':>9} {'ev/s rand':>9} {'success':>7} "
        f"{'evals':>7} {'cut %':>5} {'ev/s run':>8} {'ev/s CRS':>8} {'ev/s wall':>9} {'s/cand':>7}  terms / error"
    )
    print(
        f"# pg_traj co-optimization, population {params.population}, max_evals {params.max_evals}, "
        f"max_time {params.max_time} s, {params.threads} thread(s) per evaluation"
    )
    print(header)
    last_world = None
    for name, scene, candidates in cases(args):
        t = time.monotonic()
        world = collision_world(scene.mesh_object, params.offset)
        world_s = time.monotonic() - t
        last_world = world
        for i, cand in enumerate(candidates):
            label = getattr(cand, "rank", i)  # pg_grasp's rank where there is one
            try:
                start = initial_design(world, scene, cand.contacts, cand.normals, params)
            except Exception as exc:  # report and go on with the next candidate
                print(f"{name:<10} {label:>4} {world_s:>7.1f}  initial design failed: {exc}")
                continue
            obj = Objective(world, scene.T_base_object, start, params, scene.floor_z)
            rng = np.random.default_rng(1)
            at_zero = evals_per_cpu_second(obj, np.zeros((args.random, obj.dimension)))
            at_random = evals_per_cpu_second(obj, rng.uniform(obj.lower, obj.upper, (args.random, obj.dimension)))
            cpu = time.process_time()
            result = optimize_candidate(scene, cand, params, world)
            cpu = time.process_time() - cpu
            run_rate = result.evaluations / max(cpu, 1e-9)
            crs_rate = result.evaluations / max(result.search_cpu_s, 1e-9)
            cut = 100 * result.cut_short / max(result.evaluations, 1)
            wall_rate = result.evaluations / max(result.elapsed_s, 1e-9)
            terms = " ".join(f"{k}={v:.3g}" for k, v in result.terms.items())
            note = terms if result.success else f"{result.error} [{terms}]"
            print(
                f"{name:<10} {label:>4} {world_s:>7.1f} {at_zero:>9.0f} {at_random:>9.0f} {result.success!s:>7} "
                f"{result.evaluations:>7} {cut:>5.1f} {run_rate:>8.0f} {crs_rate:>8.0f} {wall_rate:>9.0f} "
                f"{result.elapsed_s:>7.1f}  {note}",
                flush=True,
            )
            world_s = 0.0
    print(crs_overhead(params.population))
    if last_world is not None:
        print(segment_query_comparison(last_world))


if __name__ == "__main__":
    main()
