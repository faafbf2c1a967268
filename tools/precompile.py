#!/usr/bin/env python3
"""Compile the numba kernels of pg_traj and pg_topopt into their on-disk cache (``./pg setup`` runs it).

Without it, the first design after an install or an upgrade compiles them in every worker process, about a
minute each, inside the trajectory stage's budgets. Here one small case runs through the library as a design
does (a 6 x 6 x 10 cm box, three contacts on its front face): the collision world, a short trajectory search
and a few topology iterations, so every kernel is compiled for the argument types a design passes. A marker
file in the cache folder (named after the kernels' sources, see ``pg_core.cache``) records a finished run;
with it the script does nothing. A failure here is not fatal for the setup: the kernels then compile on
first use, as they would have without it.

It must import the packages from where the nodes import them (the colcon install), not from ``src/``:
numba files a kernel's cache under a hash of its source file's folder. So it runs inside the workspace
environment:

    ./pg exec python tools/precompile.py [--force]
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import trimesh

from pg_core.cache import configure_numba
from pg_core.params import Params
from pg_core.robot import default_robot, solve_ik
from pg_core.scene import make_scene
from pg_core.transforms import transform_points

MARKER = ".precompiled"


def marker_path() -> Path:
    """The marker of a finished run, in the kernels' cache folder for the current sources."""
    return configure_numba() / MARKER


def box_case(params: Params) -> SimpleNamespace:
    """The box placed by ``make_scene``; three contacts on the face towards the flange, around its axis."""
    scene = make_scene(trimesh.creation.box((0.06, 0.06, 0.10)), params.scene)
    front = scene.mesh.bounds[0, 1]  # the face nearest the flange (tool axis = base +y)
    offsets = np.array([[-0.012, 0.012], [0.012, 0.012], [0.0, -0.015]])  # (base x, base z) about the axis
    contacts = np.array([[scene.ffo[0] + dx, front, scene.ffo[2] + dz] for dx, dz in offsets])
    normals = np.tile([0.0, -1.0, 0.0], (3, 1))
    return SimpleNamespace(scene=scene, contacts=contacts, normals=normals, rank=0)


def compile_trajectory(case: SimpleNamespace, params: Params) -> None:
    from pg_traj.optimize import optimize_candidate
    from pg_traj.path_collision import collision_world

    world = collision_world(case.scene.mesh_object, params.traj.offset, max_vertices=500, use_cache=False)
    small = dataclasses.replace(
        params.traj, population=40, max_evals=400, tip_search_evals=100, tip_search_population=20, max_time=120.0
    )
    optimize_candidate(case.scene, case, small, world)


def compile_topology(case: SimpleNamespace, params: Params) -> None:
    from pg_topopt.pipeline import design_gripper

    scene = case.scene
    back = scene.T_base_flange.copy()
    back[:3, 3] -= 0.04 * back[:3, 2]
    keyframes = np.stack([solve_ik(default_robot(), back, scene.q_grasp), scene.q_grasp])
    contacts_f = transform_points(np.linalg.inv(scene.T_base_flange), case.contacts)
    skeleton = np.linspace(0.0, 1.0, 4)[None, :, None] * contacts_f[:, None, :]  # straight fingers
    forces = -0.4 * case.normals + np.array([0.0, 0.0, 1.0 / 3.0])
    topopt = dataclasses.replace(params.topopt, voxel=0.004, margin=0.01, iterations=3)
    coarse = dataclasses.replace(params, topopt=topopt)
    with tempfile.TemporaryDirectory(prefix="pg_precompile_") as out:
        design_gripper(scene, case.contacts, case.normals, forces, keyframes, skeleton, coarse, out)


def main(argv: list[str]) -> int:
    marker = marker_path()
    if marker.is_file() and "--force" not in argv:
        return 0
    t0 = time.monotonic()
    print(f"[pg setup] compiling the trajectory and topology kernels into {marker.parent}", file=sys.stderr, flush=True)
    params = Params()
    case = box_case(params)
    compile_trajectory(case, params)
    compile_topology(case, params)
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.write_text(f"compiled in {time.monotonic() - t0:.1f} s\n")
    print(f"[pg setup] kernels compiled in {time.monotonic() - t0:.1f} s", file=sys.stderr, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
