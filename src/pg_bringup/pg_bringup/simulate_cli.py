"""``./pg simulate RECORD_DIR [--trials N] [--seed S]``: run the physics check on an existing design record.

The record folder (``design.json``, ``object.stl``, ``gripper.stl``, ``gripper_pads.stl``, ``trajectory.csv``;
records written before the physics check existed work too) is simulated in MuJoCo with the paper's protocol
(:mod:`pg_sim.physics.protocol`): N seeded pickup trials, then the roll CW, roll CCW and forward tilt tests
from the lifted state of trial 0. The ``physics`` block of ``design.json`` is replaced by the result
(:mod:`pg_sim.physics.record_io`: the one key, written atomically); nothing else in the folder changes.

The ``sim`` parameters are the defaults of ``pg_core.params``, then those the record states
(``parameters.sim``), then the options. Exit code: 0 when trial 0 (the object placed as designed) came up,
1 when it did not, 2 for bad input (a missing folder or file, a bad option).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pg_core.params import ParamError, SimParams, params_from_dict


def parse(argv: list[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="./pg simulate",
        description="Pickup trials and roll/tilt tests of a design record in MuJoCo; updates its physics block.",
    )
    parser.add_argument("record", help="a design record folder (holds design.json)")
    parser.add_argument("--trials", type=int, help="pickup trials (default: sim.trials, 10)")
    parser.add_argument("--seed", type=int, help="seed of the placement errors (default: sim.seed, 0)")
    parser.add_argument("--no-write", action="store_true", help="print the result, leave design.json as it is")
    parser.add_argument("--json", action="store_true", help="print the physics block as JSON")
    return parser.parse_args(argv)


def sim_params(record: dict, trials: int | None, seed: int | None) -> SimParams:
    """The ``sim`` section: defaults, then the record's ``parameters.sim``, then the options."""
    stated = record.get("parameters", {}).get("sim", {})
    overrides = {f"sim.{name}": value for name, value in (stated if isinstance(stated, dict) else {}).items()}
    if trials is not None:
        overrides["sim.trials"] = trials
    if seed is not None:
        overrides["sim.seed"] = seed
    return params_from_dict(overrides).sim


def summary(block: dict) -> str:
    """A few lines for the terminal."""

    def degrees(value: float | None) -> str:
        return "-" if value is None else f"{value:.0f}"

    lines = [
        f"pickups {block['pickups']}/{block['trials_run']}  roll CW {degrees(block['roll_cw_deg'])} deg  "
        f"CCW {degrees(block['roll_ccw_deg'])} deg  tilt {degrees(block['tilt_deg'])} deg  "
        f"(simulated {block['sim_s']:.1f} s in {block['wall_s']:.1f} s)"
    ]
    for trial in block["trials"]:
        outcome = "ok" if trial["success"] else trial["reason"]
        lines.append(
            f"  trial {trial['index']}: dx {trial['dx'] * 1e3:+.1f} mm  dy {trial['dy'] * 1e3:+.1f} mm  "
            f"yaw {trial['dyaw'] * 57.29578:+.1f} deg  rise {trial['rise'] * 1e3:.0f} mm  {outcome}"
        )
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    args = parse(argv)
    folder = Path(args.record)
    try:
        record = json.loads((folder / "design.json").read_text())
        params = sim_params(record, args.trials, args.seed)
        from pg_sim.physics.design import load_design
        from pg_sim.physics.protocol import simulate_design

        design = load_design(folder, params)
    except (OSError, ValueError, ParamError) as exc:
        print(f"pg simulate: {exc}", file=sys.stderr)
        return 2
    block = simulate_design(design, params).to_record()
    if not args.no_write:
        from pg_sim.physics.record_io import write_physics_block

        write_physics_block(folder, block)
    print(json.dumps(block, indent=2) if args.json else summary(block))
    return 0 if block["nominal_success"] else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
