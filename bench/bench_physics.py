"""Benchmark of the physics check (pg_sim.physics): the paper's protocol on existing design records.

Per record: pickups k/N, the roll CW / roll CCW / forward tilt angles (degrees, as in the paper's Table 2),
the simulated seconds, the wall seconds of the whole check (model building included) and, of those, the
seconds spent decomposing the meshes into convex parts. Each record runs in a fresh process; with
``--cold`` the decomposition cache starts empty (``PG_CACHE_DIR`` set to a new temporary folder), which is
what the first check of a new gripper costs. Records are read, never written.

    python bench/bench_physics.py out/pallet out/bunny            # 10 trials + the 3 post-grasp tests each
    python bench/bench_physics.py --cold --trials 10 out/*/
    python bench/bench_physics.py --threads 1 out/mug        # one trial or test at a time
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = """
import json, sys
from pg_core.params import SimParams
from pg_sim.physics.design import load_design
from pg_sim.physics.protocol import simulate_design
params = SimParams(trials=int(sys.argv[2]), seed=int(sys.argv[3]), threads=int(sys.argv[4]))
block = simulate_design(load_design(sys.argv[1], params), params).to_record()
print(json.dumps(block))
"""


def run_one(record: Path, trials: int, seed: int, threads: int, cold: bool) -> dict:
    env = dict(os.environ)
    with tempfile.TemporaryDirectory(prefix="pg-physics-cache-") as cache:
        if cold:
            env["PG_CACHE_DIR"] = cache
        done = subprocess.run(
            [sys.executable, "-c", CHILD, str(record), str(trials), str(seed), str(threads)],
            capture_output=True,
            text=True,
            env=env,
            check=False,
        )
    if done.returncode:
        return {"error": (done.stderr.strip().splitlines() or ["failed"])[-1]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def degrees(value: float | None) -> str:
    return "-" if value is None else f"{value:.0f}"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("records", nargs="+", help="design record folders")
    parser.add_argument("--trials", type=int, default=10)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--threads", type=int, default=2, help="sim.threads: trials and tests at once")
    parser.add_argument("--cold", action="store_true", help="start each record with an empty decomposition cache")
    args = parser.parse_args()
    header = (
        f"{'record':<24} {'pickups':>7} {'CW':>5} {'CCW':>5} {'tilt':>5} {'sim s':>7} {'wall s':>7} {'decomp s':>8}"
    )
    header += "  reasons"
    print(header)
    print("-" * len(header))
    for record in map(Path, args.records):
        block = run_one(record, args.trials, args.seed, args.threads, args.cold)
        if "error" in block:
            print(f"{record.name:<24} error: {block['error']}")
            continue
        reasons = sorted({trial["reason"] for trial in block["trials"] if trial["reason"]})
        print(
            f"{record.name:<24} {block['pickups']:>3}/{block['trials_run']:<3} {degrees(block['roll_cw_deg']):>5} "
            f"{degrees(block['roll_ccw_deg']):>5} {degrees(block['tilt_deg']):>5} {block['sim_s']:>7.1f} "
            f"{block['wall_s']:>7.1f} {block['decompose_s']:>8.1f}  {', '.join(reasons)}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
