"""``./pg worker``: trajectory workers (and topology servers) for any orchestrator on the ROS domain, on this
host or another one, in the foreground until SIGINT/SIGTERM/SIGHUP.

Each is a supervised process (restarted when it dies) named after the host (``/traj_<host>_<k>/pg_traj``,
:func:`pg_bringup.graph.worker_nodes`), so that workers of several hosts never share a name. An orchestrator
finds them on the graph at run time and hands them candidates as they come free. They read no mesh file: an
orchestrator sends the object inline, so nothing of this host's disk is reachable from the domain. No graph
lock is taken: workers add to whatever graph the domain runs, or wait for one.

Other hosts see these workers only when discovery is opened (``--network subnet`` or ``--peer HOST``, the
same on the orchestrator's side); by default they serve this host alone. Exit codes: 0 stopped by a signal,
1 a node died for good, 2 bad arguments, 4 the workers did not come up.
"""

from __future__ import annotations

import argparse
import os
import socket
import sys
import time
from pathlib import Path

from pg_bringup.foreground import run_in_foreground, start_supervised
from pg_bringup.graph import worker_nodes
from pg_bringup.graph_lock import domain_id
from pg_bringup.network import add_network_arguments, apply_network
from pg_bringup.ros_client import RosClient, default_params_file
from pg_bringup.supervisor import Supervisor
from pg_core.params import ParamError, load_params
from pg_msgs.action import OptimizeTopology, OptimizeTrajectory
from pg_ros.action_client import LockedActionClient

READY_WAIT = 90.0  # s for every server to be up
ACTIONS = {"pg_traj": (OptimizeTrajectory, "optimize_trajectory"), "pg_topopt": (OptimizeTopology, "optimize_topology")}


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="./pg worker", description="Serve trajectory/topology goals of any orchestrator.")
    p.add_argument("--traj", type=int, default=1, help="trajectory workers (default 1; one per spare core)")
    p.add_argument("--topopt", type=int, default=0, help="topology servers (default 0)")
    p.add_argument("--host", default=socket.gethostname(), help="the name the workers go by (default: host name)")
    p.add_argument("--params", type=Path, help="ROS params YAML (default: the workspace's config/params.yaml)")
    p.add_argument("--logs", type=Path, help="folder of the node logs (default: out/worker-logs/<time>/)")
    p.add_argument("--quiet", action="store_true", help="node output only in the log files, not on stderr")
    add_network_arguments(p)
    return p


def main(argv: list[str]) -> int:
    args = parser().parse_args(argv)
    if args.traj < 0 or args.topopt < 0 or args.traj + args.topopt == 0:
        print("pg worker: give at least one worker (--traj N, --topopt M; neither negative)", file=sys.stderr)
        return 2
    try:
        load_params(args.params)
    except (ParamError, OSError) as exc:
        print(f"pg worker: {exc}", file=sys.stderr)
        return 2
    reach = apply_network(args)
    return run_in_foreground("pg worker", "the workers", lambda started: serve_workers(args, reach, started))


def serve_workers(args: argparse.Namespace, reach: str, started: list[Supervisor]) -> int | None:
    """Start the workers and say when every one serves (None), or the exit code of why they cannot."""
    logs = (args.logs or Path.cwd() / "out" / "worker-logs" / time.strftime("%Y%m%d_%H%M%S")).resolve()
    nodes = worker_nodes(args.host, args.traj, args.topopt)
    # No mesh file is read on a goal's word: the object comes inline (an empty root list refuses every path).
    extra_args = {spec.label: ["-p", 'mesh_roots:=[""]'] for spec in nodes}
    for spec in nodes:
        if spec.name == "pg_traj":
            extra_args[spec.label] += ["-p", f"host:={args.host}"]
    start_supervised(started, nodes, args.params or default_params_file(), logs, args.quiet, extra_args)
    actions = [f"{spec.namespace}/{spec.name}/{ACTIONS[spec.name][1]}" for spec in nodes]
    with RosClient("pg_worker") as ros:
        for spec, action in zip(nodes, actions, strict=True):
            client = LockedActionClient(ros.node, ACTIONS[spec.name][0], action)
            if not client.wait_for_server(timeout_sec=READY_WAIT):
                print(f"pg worker: {action} did not come up within {READY_WAIT:.0f} s (logs: {logs})", file=sys.stderr)
                return 4
    print(
        f"pg worker: ready on ROS domain {domain_id()} as host '{args.host}' (pid {os.getpid()}): "
        f"{', '.join(actions)}; {reach}; logs in {logs}",
        flush=True,
    )
    return None
