"""``./pg serve``: the whole node graph in the foreground, for cell controllers that call it for weeks.

What ``ros2 launch`` would do on a full ROS install: every node of :func:`pg_bringup.graph.graph_nodes` as
its own supervised process (restarted when it dies), all with the same params file, each with its own log
file and its lines on stderr prefixed with its name (journald keeps them). One line on stdout says when the
graph is ready. SIGINT, SIGTERM or SIGHUP stop it (every node, within a few seconds). It holds the ROS
domain's graph lock (:mod:`pg_bringup.graph_lock`), so ``./pg design`` uses this graph instead of starting
its own. Exit codes: 0 stopped by a signal, 1 a node died for good, 2 bad arguments, 4 the domain already
has a graph or the graph did not come up.

The served graph reads mesh files only under ``--mesh-root`` (default: the folder it is started in) and
writes records only under ``--out-root`` (default ``out/``) and ``--allow-output`` folders.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from pg_bringup.foreground import run_in_foreground, start_supervised
from pg_bringup.graph import graph_nodes
from pg_bringup.graph_lock import SERVED, GraphLock, domain_id
from pg_bringup.network import add_network_arguments, apply_network
from pg_bringup.ros_client import RosClient, default_params_file
from pg_bringup.supervisor import Supervisor
from pg_core.params import ParamError, load_params
from pg_msgs.action import DesignGripper
from pg_msgs.srv import GenerateGraspCandidates
from pg_ros.action_client import LockedActionClient

ROOT = Path(os.environ.get("PG_ROOT", Path.cwd()))
READY_WAIT = 90.0  # s: how long the graph may take to serve its entry points


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="./pg serve", description="Run the node graph until SIGINT/SIGTERM/SIGHUP.")
    p.add_argument("--params", type=Path, help="ROS params YAML (default: the workspace's config/params.yaml)")
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="pg_traj worker processes (default 2; 0: only workers of ./pg worker, on this or other hosts)",
    )
    p.add_argument(
        "--no-topopt",
        action="store_true",
        help="start no topology server: use those of ./pg worker --topopt on the graph (this or another host)",
    )
    p.add_argument("--real-robot", action="store_true", help="do not start the simulated UR5")
    p.add_argument("--no-record", action="store_true", help="no recorder (designs then have no run.mcap)")
    p.add_argument("--logs", type=Path, help="folder of the node logs (default: out/serve-logs/<time>/)")
    p.add_argument("--out-root", type=Path, help="where records go by default (default: out/)")
    p.add_argument(
        "--allow-output", type=Path, action="append", default=[], help="another folder goals may write under"
    )
    p.add_argument(
        "--mesh-root", type=Path, action="append", default=[], help="a folder mesh files may be read from (repeat)"
    )
    p.add_argument("--quiet", action="store_true", help="node output only in the log files, not on stderr")
    add_network_arguments(p)
    return p


def main(argv: list[str]) -> int:
    args = parser().parse_args(argv)
    try:
        load_params(args.params)
    except (ParamError, OSError) as exc:
        print(f"pg serve: {exc}", file=sys.stderr)
        return 2
    if args.workers < 0:
        print("pg serve: --workers must be 0 or more", file=sys.stderr)
        return 2
    reach = apply_network(args)
    lock = GraphLock(SERVED)
    if not lock.acquire():
        holder = lock.holder()
        who = holder.describe() if holder is not None else "another process"
        print(f"pg serve: {who} already runs the graph on ROS domain {domain_id()}", file=sys.stderr)
        return 4
    return run_in_foreground("pg serve", "the graph", lambda started: serve(args, reach, started), release=lock.release)


def serve(args: argparse.Namespace, reach: str, started: list[Supervisor]) -> int | None:
    """Start the graph and say when it is ready (None), or the exit code of why it cannot serve."""
    logs = (args.logs or ROOT / "out" / "serve-logs" / time.strftime("%Y%m%d_%H%M%S")).resolve()
    out_root = (args.out_root or ROOT / "out").resolve()
    mesh_roots = [str(root.resolve()) for root in args.mesh_root] or [str(Path.cwd().resolve())]
    output_roots = [str(out_root), *(str(root.resolve()) for root in args.allow_output)]
    with RosClient("pg_serve") as ros:
        design = LockedActionClient(ros.node, DesignGripper, "/design_gripper")
        if design.wait_for_server(timeout_sec=2.0):
            print(f"pg serve: /design_gripper is already served on ROS domain {domain_id()}", file=sys.stderr)
            return 4
        nodes = graph_nodes(
            workers=args.workers, topopt=not args.no_topopt, simulated=not args.real_robot, record=not args.no_record
        )
        extra_args = {spec.label: ["-p", f"mesh_roots:={json.dumps(mesh_roots)}"] for spec in nodes}
        extra_args["orchestrator"] += [
            "-p",
            f"workers:={args.workers}",
            "-p",
            f"out_root:={out_root}",
            "-p",
            f"output_roots:={json.dumps(output_roots)}",
        ]
        if not args.no_record:
            extra_args["recorder"] += ["-p", f"output:={logs / 'session.mcap'}"]
        start_supervised(started, nodes, args.params or default_params_file(), logs, args.quiet, extra_args)
        grasp = ros.node.create_client(GenerateGraspCandidates, "/generate_grasp_candidates")
        if not (design.wait_for_server(timeout_sec=READY_WAIT) and grasp.wait_for_service(timeout_sec=10.0)):
            print(f"pg serve: the graph did not come up within {READY_WAIT:.0f} s (logs: {logs})", file=sys.stderr)
            return 4
        print(
            f"pg serve: ready on ROS domain {domain_id()} (pid {os.getpid()}): /design_gripper, "
            f"/generate_grasp_candidates; {len(nodes)} nodes, logs in {logs}, records under {out_root}, "
            f"meshes read from {', '.join(mesh_roots)}; {reach}",
            flush=True,
        )
    return None
