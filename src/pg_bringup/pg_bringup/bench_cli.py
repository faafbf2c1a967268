"""``./pg bench``: the full pipeline on the evaluation set (bench/objects/manifest.json), one table.

``--manifest FILE`` runs another set of the same format instead, e.g. the generated test families
(bench/families/manifest.json, written by bench/families.py). When its entries carry a ``family`` tag (and
``held_out``), the table gets those two columns and ends with a summary: per family, verified designs over all
its parts run and over its held-out ones.

Each experiment runs through its own freshly started node graph (so the peak memory of its processes is
its own), like ``./pg design`` would, and the figures come from the design record it writes. The table
(Markdown, CSV and JSON in ``--out``) lists per object: faces, candidates sampled / stable / reachable,
candidates tried, seconds per stage and in total, the topology's design grid, the voxels it may fill and its
linear solves (what its cost grows with), peak memory, success, the verification figures and the gripper mass;
then the medians and the success rate beside the paper's published figures.

``--jobs N`` runs N experiments at once, each in a child ``./pg bench --only NAME`` process on its own
``ROS_DOMAIN_ID`` (its graph's action names would otherwise collide with the others'); by default as many
as the cores allow at ``--workers`` trajectory workers plus one more process per experiment. Experiments
that run side by side share the machine, so their times are those of a loaded machine.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import re
import statistics
import subprocess
import sys
import time
from pathlib import Path

from pg_bringup.design_cli import ACTION, ROOT, TIMED_OUT, send, start_graph
from pg_bringup.design_cli import parser as design_parser
from pg_bringup.object_args import overrides
from pg_bringup.ros_client import ClientError, RosClient
from pg_bringup.supervisor import SupervisorError
from pg_core.errors import PgError
from pg_core.params import ParamError, params_from_dict
from pg_msgs.action import DesignGripper
from pg_ros.action_client import LockedActionClient
from pg_ros.convert import object_spec, parameters_msg

PAPER = {  # "Algorithm Performance", on a 40-core cluster
    "candidates_s": "< 60",
    "trajectory_s_per_candidate": "780 (420-1560)",
    "candidates_tried": "5",
    "topology_s": "5160",
    "total_s": "9480",
    "success": "23/23",
}
# The paper's Table 2 (real UR5, 10 tries each): experiment → pickups, roll CW, roll CCW, forward tilt (deg,
# means). The manifest's note names the experiment an object stands for ("A1-f: ...").
PAPER_TABLE2 = {
    "A1-f": (10, 170, -162, 68), "A1-s": (10, 34, -23, 30), "A2": (10, 360, -360, 53), "A3": (10, 360, -359, -292),
    "A4": (10, 237, -28, 25), "A5": (10, 52, -59, 34), "B": (10, 60, -194, 145), "C1": (10, 341, -246, 118),
    "C2": (10, 38, -238, 276), "C3": (10, 242, -189, 83), "C4": (10, 360, -332, 316), "C5": (2, 149, -14, 9),
    "C6": (6, 308, -358, 28), "C7": (10, 255, -66, 34), "D1": (10, 62, -107, 68), "D2": (10, 92, -101, 26),
    "D3": (9, 27, -21, 19), "D5": (10, 127, -59, 14), "D6": (10, 101, -89, 69), "D7": (8, 97, -178, 40),
    "D8": (10, 50, -104, 30),
}  # fmt: skip
COLUMNS = [
    "object", "faces", "sampled", "stable", "reachable", "tried", "candidates_s", "trajectory_s", "topology_s",
    "grid", "active_voxels", "solves", "verification_s", "physics_s", "total_s", "peak_mb", "success",
    "max_penetration_mm", "contact_distance_mm", "floor_clearance_mm", "arm_clearance_mm", "mass_g", "pickups",
    "cw_deg", "ccw_deg", "tilt_deg", "paper_pickups_cw_ccw_tilt", "error",
]  # fmt: skip


def paper_experiment(entry: dict) -> str:
    """The paper's Table 2 row of the experiment the entry stands for, as "pickups/10, CW, CCW, tilt"; ""
    when its note names none that the table holds."""
    found = re.match(r"\s*([A-D]\d?(?:-[fs])?):", entry.get("note", ""))
    row = PAPER_TABLE2.get(found.group(1)) if found else None
    return "" if row is None else f"{row[0]}/10, {row[1]}, {row[2]}, {row[3]}"


def objects_module():
    sys.path.insert(0, str(ROOT / "bench" / "objects"))
    import evaluation_set

    return evaluation_set


def parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="./pg bench", description="Run the pipeline on the evaluation set (or another manifest of that format)."
    )
    p.add_argument("--manifest", type=Path, default=None, help="the set to run (default: bench/objects/manifest.json)")
    p.add_argument("--list", action="store_true", help="print the experiment names, one a line")
    p.add_argument("--only", help="NAME[,NAME...] of the experiments to run")
    p.add_argument("--quick", action="store_true", help="reduced budgets (see ./pg design --help)")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override one parameter for every experiment, over the entry's own settings, e.g. --set sim.trials=0",
    )
    p.add_argument("--out", type=Path, default=ROOT / "out" / "bench")
    p.add_argument("--workers", type=int, default=2, help="pg_traj workers per run")
    p.add_argument("--timeout", type=float, default=3600.0, help="seconds per experiment")
    p.add_argument("--jobs", type=int, default=None, help="experiments at once (default: from the core count)")
    p.add_argument("--row-json", type=Path, help=argparse.SUPPRESS)  # a child's result row (see --jobs)
    args = p.parse_args(argv)
    try:
        params_from_dict(overrides(args))
    except ParamError as exc:
        p.error(str(exc))
    args.manifest = (args.manifest or objects_module().MANIFEST).resolve()
    if not args.manifest.is_file():
        p.error(f"--manifest {args.manifest}: no such file")
    if args.jobs is None:
        args.jobs = default_jobs(args.workers)
    if args.jobs < 1 or args.workers < 1:
        p.error("--jobs and --workers must be at least 1")
    return args


def default_jobs(workers: int) -> int:
    """Experiments at once: one per ``workers + 1`` cores (the trajectory workers, then the other nodes)."""
    return max(1, (os.cpu_count() or 1) // (workers + 1))


def goal_for(entry: dict, args: argparse.Namespace) -> DesignGripper.Goal:
    ev = objects_module()
    _, scene, _ = ev.entry_setup(entry)  # the placement, with the entry's settings applied
    path = entry["path"]
    down = entry["grasp"] == "down"
    pose = None if entry["placement"] == "default" else scene.T_base_object
    settings = {**entry.get("params", {}), **overrides(args)}
    params_from_dict(settings)  # validated before anything starts
    return DesignGripper.Goal(
        object=object_spec(mesh_path=path, units="m", pose=pose, down=down),
        parameters=parameters_msg(settings),
        output_dir=str((args.out / entry["name"]).resolve()),
        execute=False,
        quick=args.quick,
    )


def run_one(entry: dict, args: argparse.Namespace) -> dict:
    out = (args.out / entry["name"]).resolve()
    gargs = design_parser().parse_args([entry["path"], "--workers", str(args.workers)])
    row: dict = {"object": entry["name"], "faces": entry.get("faces")}
    row |= {key: entry[key] for key in ("family", "held_out") if key in entry}
    row["paper_pickups_cw_ccw_tilt"] = paper_experiment(entry)
    started: list = []  # the graph's supervisor, there before its first process starts (see start_graph)
    t0 = time.monotonic()
    try:
        # Built before the graph starts: an entry whose mesh or placement the library refuses costs no graph.
        goal = goal_for(entry, args)
    except PgError as exc:
        row |= {"success": False, "error": str(exc)[:160], "total_s": time.monotonic() - t0}
        return row
    try:
        with RosClient("pg_bench") as ros:
            client = LockedActionClient(ros.node, DesignGripper, ACTION)
            start_graph(gargs, out, started)
            if not client.wait_for_server(timeout_sec=60.0):
                raise ClientError(f"{ACTION} did not appear within 60 s")
            if send(client, goal, args.timeout) == TIMED_OUT:
                row["error"] = f"timed out after {args.timeout:g} s (cancelled)"
            row["peak_mb"] = max(started[0].peak_memory().values(), default=0) / 1e6
    except (ClientError, SupervisorError) as exc:
        row["error"] = str(exc)
    finally:
        for sup in started:
            sup.stop()
    found = figures(out / "design.json")
    if row.get("error"):  # the timeout says more than the record's CANCELED
        found.pop("error", None)
    row.update(found)
    row.setdefault("total_s", time.monotonic() - t0)
    return row


def figures(record_path: Path) -> dict:
    if not record_path.is_file():
        return {"success": False}
    rec = json.loads(record_path.read_text())
    c, t, v = rec.get("counts", {}), rec.get("timing", {}), rec.get("verification", {})
    physics = rec.get("physics") or {}
    topology = rec.get("topology") or {}

    def mm(name):
        value = v.get(name, {}).get("value")
        return None if value is None else value * 1000.0

    return {
        "sampled": c.get("sampled"), "stable": c.get("stable"), "reachable": c.get("reachable"),
        "tried": c.get("candidates_tried"), "candidates_s": t.get("candidates_s"),
        "trajectory_s": t.get("trajectory_s"),
        "topology_s": t.get("topology_s"), "verification_s": t.get("verification_s"),
        "grid": "×".join(map(str, topology["grid"])) if topology else None,
        "active_voxels": topology.get("active_voxels"), "solves": topology.get("solves"),
        "physics_s": t.get("physics_s"), "total_s": t.get("total_s"),
        "success": rec["success"], "max_penetration_mm": mm("max_penetration"),
        "contact_distance_mm": mm("contact_distance"), "floor_clearance_mm": mm("floor_clearance"),
        "arm_clearance_mm": mm("arm_clearance"), "mass_g": rec.get("gripper", {}).get("mass_g"),
        "pickups": f"{physics['pickups']}/{physics['trials_run']}" if physics else None,
        "cw_deg": physics.get("roll_cw_deg"), "ccw_deg": physics.get("roll_ccw_deg"),
        "tilt_deg": physics.get("tilt_deg"),
        "error": "" if rec["success"] else f"{rec['error']['name']}: {rec['error']['message']}"[:160],
    }  # fmt: skip


def median(rows: list[dict], key: str):
    values = [r[key] for r in rows if isinstance(r.get(key), (int, float))]
    return statistics.median(values) if values else None


def fmt(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.3g}" if abs(value) < 1000 else f"{value:.0f}"
    return str(value)


def family_summary(rows: list[dict]) -> list[dict]:
    """Per family, in the order of first appearance: parts run and verified, over all of them and over the
    held-out ones. Empty when no row has a family (the evaluation set)."""
    out: dict[str, dict] = {}
    for row in rows:
        if row.get("family") is None:
            continue
        empty = {"family": row["family"], "total": 0, "verified": 0, "held_out": 0, "held_out_verified": 0}
        tally = out.setdefault(row["family"], empty)
        ok = bool(row.get("success"))
        tally["total"] += 1
        tally["verified"] += ok
        if row.get("held_out"):
            tally["held_out"] += 1
            tally["held_out_verified"] += ok
    return list(out.values())


def table_columns(rows: list[dict]) -> list[str]:
    """COLUMNS, with ``family`` and ``held_out`` after the object's name when the rows come from families."""
    if not any(row.get("family") is not None for row in rows):
        return COLUMNS
    return [COLUMNS[0], "family", "held_out", *COLUMNS[1:]]


def run_settings(args: argparse.Namespace) -> list[str]:
    """The options every experiment of the run shared, as given (``--quick``, each ``--set``)."""
    return (["--quick"] if args.quick else []) + [f"--set {item}" for item in args.set]


def write_tables(rows: list[dict], out: Path, settings: list[str] = ()) -> str:
    """bench.md (returned), bench.csv and bench.json in ``out``; ``settings`` (see run_settings) are stated
    under the tables."""
    out.mkdir(parents=True, exist_ok=True)
    columns = table_columns(rows)
    med = {k: median(rows, k) for k in COLUMNS[1:-1] if k != "success"}
    ok = sum(bool(r.get("success")) for r in rows)
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(fmt(r.get(k)) for k in columns) + " |" for r in rows]
    cells = [f"{ok}/{len(rows)}" if k == "success" else fmt(med.get(k)) for k in columns[1:-1]]
    lines.append("| **median** | " + " | ".join(cells) + " | |")
    per_candidate = (med.get("trajectory_s") or 0) / max(1, med.get("tried") or 1)
    lines += [
        "",
        "| figure | this run (median, 2 cores) | paper (40 cores) |",
        "|---|---|---|",
        f"| GC stage, s | {fmt(med.get('candidates_s'))} | {PAPER['candidates_s']} |",
        f"| trajectory, s per candidate | {fmt(per_candidate)} | {PAPER['trajectory_s_per_candidate']} |",
        f"| candidates tried | {fmt(med.get('tried'))} | {PAPER['candidates_tried']} |",
        f"| topology, s | {fmt(med.get('topology_s'))} | {PAPER['topology_s']} |",
        f"| total, s | {fmt(med.get('total_s'))} | {PAPER['total_s']} |",
        f"| success | {ok}/{len(rows)} | {PAPER['success']} |",
    ]
    families = family_summary(rows)
    if families:
        lines += ["", "| family | verified | held-out verified |", "|---|---|---|"]
        lines += [
            f"| {f['family']} | {f['verified']}/{f['total']} | {f['held_out_verified']}/{f['held_out']} |"
            for f in families
        ]
    if settings:
        lines += ["", f"settings: {' '.join(settings)}"]
    text = "\n".join(lines) + "\n"
    (out / "bench.md").write_text(text)
    with open(out / "bench.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    doc = {"rows": rows, "median": med, "paper": PAPER, "settings": list(settings)}
    doc |= {"families": families} if families else {}
    (out / "bench.json").write_text(json.dumps(doc, indent=2) + "\n")
    return text


def main(argv: list[str]) -> int:
    args = parse(argv)
    entries = objects_module().load_manifest(args.manifest)["objects"]
    if args.list:
        print("\n".join(e["name"] for e in entries))
        return 0
    if args.only:
        wanted = [n.strip() for n in args.only.split(",") if n.strip()]
        unknown = sorted(set(wanted) - {e["name"] for e in entries})
        if unknown:
            print(f"pg bench: unknown experiment(s) {', '.join(unknown)} (see ./pg bench --list)", file=sys.stderr)
            return 2
        entries = [e for e in entries if e["name"] in wanted]
    if args.row_json is not None:  # a child of --jobs: one experiment, its row to the parent
        row = run_one(entries[0], args)
        args.row_json.write_text(json.dumps(row) + "\n")
        return 0
    rows = run_serial(entries, args) if args.jobs == 1 or len(entries) == 1 else run_parallel(entries, args)
    print(write_tables(rows, args.out, run_settings(args)))
    return 0 if all(r.get("success") for r in rows) else 1


def run_serial(entries: list[dict], args: argparse.Namespace) -> list[dict]:
    rows: list[dict] = []
    for entry in entries:
        print(f"== {entry['name']}", file=sys.stderr, flush=True)
        rows.append(run_one(entry, args))
        write_tables(rows, args.out, run_settings(args))
    return rows


def child_command(entry: dict, args: argparse.Namespace, row_json: Path) -> list[str]:
    cmd = [sys.executable, "-m", "pg_bringup.cli", "bench", "--only", entry["name"], "--out", str(args.out)]
    cmd += ["--manifest", str(args.manifest)]
    cmd += ["--workers", str(args.workers), "--timeout", str(args.timeout), "--jobs", "1", "--row-json", str(row_json)]
    cmd += [part for item in args.set for part in ("--set", item)]
    return cmd + (["--quick"] if args.quick else [])


def run_parallel(entries: list[dict], args: argparse.Namespace) -> list[dict]:
    """Up to ``args.jobs`` child processes at once, slot k on ROS domain (base + 1 + k) mod 100; the table
    is rewritten (in manifest order) whenever one ends; a child that dies leaves a row with its exit code."""
    args.out.mkdir(parents=True, exist_ok=True)
    base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    pending, running, done = list(entries), {}, {}
    order = {e["name"]: i for i, e in enumerate(entries)}
    while pending or running:
        free = [k for k in range(args.jobs) if k not in {slot for slot, *_ in running.values()}]
        while pending and free:
            entry, slot = pending.pop(0), free.pop(0)
            row_json, log = args.out / f"{entry['name']}.row.json", args.out / f"{entry['name']}.bench.log"
            row_json.unlink(missing_ok=True)
            env = {**os.environ, "ROS_DOMAIN_ID": str((base + 1 + slot) % 100)}
            with open(log, "w") as f:
                proc = subprocess.Popen(
                    child_command(entry, args, row_json), stdout=f, stderr=subprocess.STDOUT, env=env
                )
            running[entry["name"]] = (slot, proc, row_json, time.monotonic())
            print(f"== {entry['name']} (domain {env['ROS_DOMAIN_ID']}, log {log})", file=sys.stderr, flush=True)
        time.sleep(0.5)
        for name, (_slot, proc, row_json, t0) in list(running.items()):
            if proc.poll() is None:
                continue
            del running[name]
            if row_json.is_file():
                done[name] = json.loads(row_json.read_text())
            else:
                done[name] = {"object": name, "success": False, "total_s": time.monotonic() - t0,
                              "error": f"the bench process ended with exit code {proc.returncode}"}  # fmt: skip
            print(f"== {name}: {'success' if done[name].get('success') else 'failed'}", file=sys.stderr, flush=True)
            write_tables(sorted(done.values(), key=lambda r: order[r["object"]]), args.out, run_settings(args))
    return sorted(done.values(), key=lambda r: order[r["object"]])
