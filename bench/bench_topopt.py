"""Benchmark of the topology stage (pg_topopt.pipeline.design_gripper) at the default 2 mm voxels.

Per object: design grid, the voxels of it the optimiser may fill (the rest is kept void), DOFs, CG iterations
and OC iterations of each SIMP resolution, mean seconds per solve (multigrid-CG, setup included), seconds of
the whole stage (and its CPU seconds), and peak resident memory of the process (each object runs in its own
subprocess, so the peaks are separate; "base" is the peak before the design starts, i.e. the imports).

Objects: the bundled evaluation set (``bench/objects/manifest.json``, placement and object mass from
there; forward grasps only) or, with ``--primitives``, boxes, a cylinder and a capsule. The grasp and
trajectory are built by ``src/pg_topopt/test/cases.py`` (three side contacts with bent fingers, straight
approach along the tool axis), not by pg_grasp/pg_traj: synthetic but realistically sized.

    python bench/bench_topopt.py                 # the bundled objects
    python bench/bench_topopt.py --only bunny    # one of them
    python bench/bench_topopt.py --primitives
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
for pkg in ("pg_core", "pg_topopt"):
    sys.path.insert(0, str(ROOT / "src" / pkg))
sys.path.insert(0, str(ROOT / "src" / "pg_topopt" / "test"))
sys.path.insert(0, str(ROOT / "bench" / "objects"))

PRIMITIVES = {
    "box-50": ("box", (0.05, 0.05, 0.11)),
    "cylinder-60": ("cylinder", (0.03, 0.11)),
    "capsule-60": ("capsule", (0.08, 0.03)),
    "box-80": ("box", (0.08, 0.08, 0.12)),
    "box-140": ("box", (0.14, 0.10, 0.16)),  # a design box of ~500k voxels, the size of the paper's bunny
}


def _mesh(kind: str, dims):
    import trimesh

    if kind == "box":
        return trimesh.creation.box(dims)
    if kind == "cylinder":
        return trimesh.creation.cylinder(radius=dims[0], height=dims[1], sections=64)
    return trimesh.creation.capsule(height=dims[0], radius=dims[1], count=[32, 32])


def bundled_names() -> list[str]:
    """Forward-grasp objects of the evaluation set (the synthetic side grip assumes the tool axis level)."""
    import evaluation_set as es

    return [e["name"] for e in es.load_manifest()["objects"] if e["grasp"] == "forward"]


def make_case(name: str):
    from cases import side_grip_case, side_grip_from_scene

    if name in PRIMITIVES:
        kind, dims = PRIMITIVES[name]
        return side_grip_case(_mesh(kind, dims), name)
    import evaluation_set as es

    _, scene, params = es.entry_setup(es.entry_by_name(name))
    return side_grip_from_scene(scene, name, params)


def run_one(name: str) -> dict:
    """Design the gripper for one object and return the figures (runs in the child process)."""
    import numpy as np

    from pg_topopt.pipeline import design_gripper

    case = make_case(name)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    t0 = time.perf_counter()
    cpu0 = os.times()
    with tempfile.TemporaryDirectory() as out:
        res = design_gripper(
            case.scene, case.contacts, case.normals, case.forces, case.keyframes, case.skeleton, case.params, out
        )
    cpu1 = os.times()
    wall = time.perf_counter() - t0
    stages = []
    k = 0
    for shape, dofs, n in res.stages:
        sec = res.solve_seconds[k : k + n]
        its = res.cg_iterations[k : k + n]
        stages.append({"shape": list(shape), "dofs": dofs, "iterations": len(sec), "s_per_solve": float(np.mean(sec)),
                       "cg_per_solve": float(np.mean(its))})  # fmt: skip
        k += n
    return {
        "name": name,
        "grid": list(res.grid_shape),
        "active": res.active_voxels,
        "stages": stages,
        "iterations": res.iterations,
        "simp_s": res.timings.get("simp", 0.0),
        "total_s": wall,
        "cpu_s": (cpu1.user + cpu1.system) - (cpu0.user + cpu0.system),
        "timings": res.timings,
        "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "base_mb": base,
        "mass_g": res.mass_kg * 1000,
        "ok": bool(res.checks.get("ok", False)),
        "error": res.error,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", help="object name (repeatable)")
    ap.add_argument("--primitives", action="store_true", help="boxes, cylinder, capsule instead of the bundled set")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(run_one(args.child)))
        return
    names = args.only or (list(PRIMITIVES) if args.primitives else bundled_names())
    rows = []
    for name in names:
        proc = subprocess.run([sys.executable, __file__, "--child", name], capture_output=True, text=True, check=False)
        if proc.returncode != 0:
            lines = proc.stderr.strip().splitlines()
            print(f"{name}: not run: {lines[-1] if lines else proc.returncode}", file=sys.stderr)
            continue
        rows.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    load = os.getloadavg()
    print(f"pg_topopt benchmark, 2 mm voxels, {os.cpu_count()} cores, load average {load[0]:.1f} at the end")
    head = (
        "object",
        "grid",
        "active voxels",
        "DOFs coarse/fine",
        "its c+f",
        "s/solve c/f",
        "CG its c/f",
        "SIMP s",
        "total s",
        "cpu s",
        "peak MB",
        "mass g",
        "ok",
    )
    print(" | ".join(head))
    for r in rows:
        st = r["stages"]
        c, f = (st[0], st[-1]) if len(st) > 1 else (None, st[0])
        cells = (
            r["name"],
            "×".join(map(str, r["grid"])),
            str(r["active"]),
            f"{c['dofs'] if c else '-'}/{f['dofs']}",
            f"{c['iterations'] if c else 0}+{f['iterations']}",
            f"{c['s_per_solve']:.2f}/{f['s_per_solve']:.2f}" if c else f"-/{f['s_per_solve']:.2f}",
            f"{c['cg_per_solve']:.1f}/{f['cg_per_solve']:.1f}" if c else f"-/{f['cg_per_solve']:.1f}",
            f"{r['simp_s']:.1f}",
            f"{r['total_s']:.1f}",
            f"{r['cpu_s']:.1f}",
            f"{r['peak_mb']:.0f} (base {r['base_mb']:.0f})",
            f"{r['mass_g']:.0f}",
            "yes" if r["ok"] else f"NO: {r['error']}",
        )
        print(" | ".join(cells))
    for r in rows:
        t = r["timings"]
        print(f"{r['name']}: " + ", ".join(f"{k} {v:.1f} s" for k, v in t.items()))


if __name__ == "__main__":
    main()
