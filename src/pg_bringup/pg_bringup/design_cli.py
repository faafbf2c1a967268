"""``./pg design MESH`` and ``./pg demo``: run the whole pipeline through the live node graph.

When no graph is running (no ``/design_gripper`` server on this ROS domain), the command starts one with
the supervisor — every node of :func:`pg_bringup.graph.graph_nodes` as its own process, all with the same
params file — and stops it at the end. One graph per domain (:mod:`pg_bringup.graph_lock`): a design
started while another ``./pg design`` runs its graph waits for it to end, and one sent to a busy served
graph (``./pg serve``) waits for its turn. Progress is one bar per stage; SIGINT (Ctrl-C), SIGTERM and
SIGHUP cancel the goal (every stage stops, the record of what was done is written) and shut the graph
down. Exit codes: 0 success, 1 the design failed (reason on stderr), 2 bad input, 4 the graph could not be
started or reached, 124 past ``--timeout``, 128 + the signal when stopped by one (130, 143, 129).
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import sys
import time
from pathlib import Path

from tqdm import tqdm

from pg_bringup.graph import graph_nodes
from pg_bringup.graph_lock import PRIVATE, SERVED, GraphLock, domain_id
from pg_bringup.network import add_network_arguments, apply_network
from pg_bringup.object_args import add_object_args, cli_params, request_overrides, spec_from_args
from pg_bringup.quick import QUICK_OVERRIDES
from pg_bringup.ros_client import ClientError, RosClient, default_params_file
from pg_bringup.signals import Interrupted, ignored_signals, stop_signals
from pg_bringup.supervisor import Supervisor, SupervisorError
from pg_core.errors import ErrorCode, PgError
from pg_core.params import ParamError
from pg_core.record import OutputFolderError, check_output_folder
from pg_msgs.action import DesignGripper
from pg_ros.action_client import AnsweredResult, LockedActionClient
from pg_ros.convert import parameters_msg
from pg_ros.node_watch import NodeWatch

ACTION = "/design_gripper"
STAGES = ("candidates", "trajectory", "topology", "verification", "physics", "execution", "record")
ROOT = Path(os.environ.get("PG_ROOT", Path.cwd()))  # the repository (./pg and the Docker image set it)


def parser(prog: str = "./pg design") -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=prog, description="Design a passive gripper and its insert trajectory.")
    add_object_args(p)
    p.add_argument("--out", type=Path, help="folder of the design record (default: out/<mesh-name>/)")
    p.add_argument("--execute", action="store_true", help="then run the pick on the (simulated) UR5")
    p.add_argument(
        "--quick",
        action="store_true",
        help="reduced budgets for a fast look: " + ", ".join(f"{k}={v}" for k, v in QUICK_OVERRIDES.items()),
    )
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="pg_traj worker processes the graph starts (default 2; 0: only the workers already on the graph, "
        "e.g. from ./pg worker); the orchestrator uses every worker it finds",
    )
    p.add_argument(
        "--no-topopt",
        action="store_true",
        help="start no topology server: use those of ./pg worker --topopt on the graph (this or another host)",
    )
    p.add_argument("--real-robot", action="store_true", help="do not start the simulated UR5")
    add_network_arguments(p)
    p.add_argument("--timeout", type=float, default=7200.0, help="seconds before giving up (default 2 h)")
    return p


def run_design(args: argparse.Namespace) -> int:
    try:
        cli_params(args)  # validate the params file and --set before starting anything
        overrides = request_overrides(args, ("scene", "grasp", "traj", "topopt", "driver", "verify"))
        spec = spec_from_args(args)
    except (ParamError, PgError, ValueError) as exc:
        print(f"pg design: {exc}", file=sys.stderr)
        return 2
    if args.workers < 0:
        print("pg design: --workers must be 0 or more", file=sys.stderr)
        return 2
    reach = apply_network(args)
    if args.network != "localhost" or args.peer:
        print(f"pg design: {reach}", file=sys.stderr)
    out = (args.out or ROOT / "out" / Path(args.mesh).stem).resolve()
    try:
        check_output_folder(out)
    except OutputFolderError as exc:
        print(f"pg design: {exc.message}", file=sys.stderr)
        return 2
    goal = DesignGripper.Goal(
        object=spec, parameters=parameters_msg(overrides), output_dir=str(out), execute=args.execute, quick=args.quick
    )
    lock = GraphLock(PRIVATE)
    started: list[Supervisor] = []  # the graph this CLI starts, if any (listed before its first process)
    deadline = time.monotonic() + args.timeout
    try:
        with stop_signals(), RosClient("pg_design") as ros:
            client = LockedActionClient(ros.node, DesignGripper, ACTION)
            queued = False
            while True:
                if not started:
                    claim_graph(args, out, client, lock, deadline, started)
                try:
                    code = send(client, goal, args.timeout, NodeWatch(ros.node, "orchestrator"))
                    break
                except BusyError:
                    if time.monotonic() > deadline:
                        print(f"pg design: the graph stayed busy for {args.timeout:.0f} s: gave up", file=sys.stderr)
                        code = TIMED_OUT
                        break
                    if not queued:
                        print("pg design: the graph is busy with another design: queued", file=sys.stderr)
                        queued = True
                    time.sleep(QUEUE_POLL)
    except Interrupted as exc:  # while waiting for a graph (send() handles one during the design)
        print(f"\npg design: {exc.name}: stopped before the design started", file=sys.stderr)
        code = exc.exit_code
    except (ClientError, SupervisorError) as exc:
        print(f"pg design: {exc}", file=sys.stderr)
        code = TIMED_OUT if isinstance(exc, WaitedTooLongError) else 4
    finally:
        with ignored_signals():  # a second signal must not leave the graph running
            for supervisor in started:
                supervisor.stop()
            lock.release()
    return code


class BusyError(Exception):
    """The orchestrator refused the goal: it is running another design."""


class WaitedTooLongError(ClientError):
    """The graph of another design held this ROS domain past ``--timeout``."""


def claim_graph(
    args: argparse.Namespace,
    out: Path,
    client: LockedActionClient,
    lock: GraphLock,
    deadline: float,
    started: list[Supervisor],
) -> None:
    """Make sure one graph serves ``/design_gripper`` on this domain: a served or foreign one, or one this
    CLI starts (its supervisor goes into ``started``). Waits while another ./pg design runs its own graph
    here: one graph per domain, never two answering the same action."""
    announced = False
    while True:
        if lock.acquire():
            if client.wait_for_server(timeout_sec=1.5):  # a graph not started by ./pg (e.g. ros2 launch)
                lock.release()
                return
            start_graph(args, out, started)
            if not client.wait_for_server(timeout_sec=60.0):
                raise ClientError(f"{ACTION} did not appear within 60 s (logs: {out.parent / (out.name + '.logs')})")
            return
        holder = lock.holder()
        if holder is not None and holder.role == SERVED:
            if client.wait_for_server(timeout_sec=60.0):
                return
            raise ClientError(f"{holder.describe()} holds this ROS domain but {ACTION} did not answer within 60 s")
        if time.monotonic() > deadline:
            raise WaitedTooLongError(f"another design's graph held ROS domain {domain_id()} past --timeout: gave up")
        if not announced:
            who = holder.describe() if holder is not None else "another ./pg design"
            print(
                f"pg design: {who} runs its graph on ROS domain {domain_id()}: queued until it ends "
                "(or use ./pg serve for a graph that stays up)",
                file=sys.stderr,
            )
            announced = True
        time.sleep(QUEUE_POLL)


def start_graph(args: argparse.Namespace, out: Path, started: list[Supervisor]) -> None:
    """Start the graph for this run (the user's params file or the workspace's, the recorder writing
    run.mcap); its supervisor goes into ``started`` before the first process, so a signal during the
    start-up still stops every process."""
    params_file = args.params or default_params_file()  # --set overrides travel in the goal
    logs = out.parent / (out.name + ".logs")
    nodes = graph_nodes(workers=args.workers, topopt=not args.no_topopt, simulated=not args.real_robot, record=True)
    print(f"starting the node graph ({len(nodes)} processes; logs in {logs})", file=sys.stderr)
    # This graph reads only the user's mesh folder and writes only beside the record (see pg_core.paths).
    extra_args = {
        spec.label: ["-p", f"mesh_roots:={json.dumps([str(Path(args.mesh).resolve().parent)])}"] for spec in nodes
    }
    extra_args["orchestrator"] += [
        "-p",
        f"workers:={args.workers}",
        "-p",
        f"output_roots:={json.dumps([str(out.parent)])}",
    ]
    extra_args["recorder"] += ["-p", f"output:={logs / time.strftime('session_%Y%m%d_%H%M%S.mcap')}"]
    sup = Supervisor(nodes, params_file, log_dir=logs, echo=None, extra_args=extra_args)
    started.append(sup)
    sup.start()


TIMED_OUT = 124  # exit code of a design that ran past its --timeout (as timeout(1) has it)
CANCEL_WAIT = 60.0  # s: how long a design cancelled for its --timeout may take to end and write its record
STOP_WAIT = 20.0  # s: the same after a signal, when whoever sent it is waiting for the process to end
QUEUE_POLL = 1.0  # s: how often a queued design looks for its turn


def send(client: LockedActionClient, goal, timeout: float, orchestrator: NodeWatch | None = None) -> int:
    """Send the goal, show its progress, print the summary; the exit code: 0 success, 1 failure, 4 no
    answer, ``TIMED_OUT`` past ``timeout`` s (cancelled), 1 when the ``orchestrator`` node is lost meanwhile,
    128 + the signal on SIGINT/SIGTERM/SIGHUP
    (cancelled; the summary of what the record holds is printed when it comes in time). Raises BusyError when
    the orchestrator refuses the goal because it runs another design."""
    bars: dict[str, tqdm] = {}
    tty = sys.stderr.isatty()
    said: dict[str, float] = {}

    def on_feedback(msg) -> None:
        feedback = msg.feedback
        if not tty:  # a log, not a terminal: one line per stage and at most one every 5 s
            if feedback.stage not in said or time.monotonic() - said[feedback.stage] > 5.0:
                said[feedback.stage] = time.monotonic()
                print(
                    f"[{feedback.stage}] {100 * feedback.progress:3.0f}% {feedback.detail}", file=sys.stderr, flush=True
                )
            return
        for name, bar in bars.items():
            if name != feedback.stage and bar.n < 100 and STAGES.index(name) < STAGES.index(feedback.stage):
                bar.update(100 - bar.n)
        bar = bars.get(feedback.stage)
        if bar is None:
            bar = bars[feedback.stage] = tqdm(
                total=100,
                desc=f"{feedback.stage:<12}",
                position=len(bars),
                file=sys.stderr,
                bar_format="{desc} {bar} {percentage:3.0f}% {elapsed} {postfix}",
            )
        bar.update(max(0, round(100 * feedback.progress) - bar.n))
        bar.set_postfix_str(feedback.detail[:70])

    deadline = time.monotonic() + timeout
    handle = None
    try:
        try:
            handle = client.send_goal_answered(goal, feedback_callback=on_feedback)
        except TimeoutError as exc:
            print(f"pg design: the orchestrator did not answer: {exc}", file=sys.stderr)
            return 4
        if not handle.accepted:
            raise BusyError()
        result_future = AnsweredResult(client, handle)
        while not result_future.done():
            if orchestrator is not None and orchestrator.lost():
                print(
                    "pg design: the orchestrator died (or was restarted) during the design: no record of it "
                    "was written (NODE_LOST); its log says why",
                    file=sys.stderr,
                )
                return 1
            if time.monotonic() > deadline:
                print(f"pg design: gave up after {timeout:.0f} s, cancelling every stage ...", file=sys.stderr)
                handle.cancel_goal_async()
                end = time.monotonic() + CANCEL_WAIT  # the orchestrator writes the record of what it has
                while not result_future.done() and time.monotonic() < end:
                    time.sleep(0.1)
                if result_future.done():
                    summary(result_future.result().result)
                return TIMED_OUT
            time.sleep(0.1)
    except KeyboardInterrupt as exc:
        if handle is None:
            raise
        signum = exc.signum if isinstance(exc, Interrupted) else signal.SIGINT
        print(f"\npg design: {signal.Signals(signum).name}: cancelling every stage ...", file=sys.stderr)
        handle.cancel_goal_async()
        try:  # the orchestrator ends the stages and writes the record of what was done
            end = time.monotonic() + STOP_WAIT
            while not result_future.done() and time.monotonic() < end:
                time.sleep(0.05)
            if result_future.done():
                summary(result_future.result().result)
        except KeyboardInterrupt:
            print("pg design: a second signal: not waiting for the record", file=sys.stderr)
        return 128 + signum
    finally:
        for bar in bars.values():
            bar.close()
    result = result_future.result().result
    summary(result)
    return 0 if result.success else 1


def summary(result) -> None:
    record = Path(result.record_path) if result.record_path else None
    doc = json.loads(record.read_text()) if record is not None and record.is_file() else {}
    verdict = "SUCCESS" if result.success else f"FAILED ({ErrorCode(result.error.code).name}): {result.error.message}"
    lines = [f"design: {verdict}", f"record: {record.parent if record is not None else 'not written'}"]
    for adjustment in doc.get("adjustments", []):
        changes = ", ".join(f"{c['parameter']} {c['from']:g} → {c['to']:.4g}" for c in adjustment["changes"])
        lines.append(f"adjusted ({adjustment['stage']}): {changes} m; {adjustment['reason']}")
    if doc.get("grasp", {}).get("given"):
        lines.append("grasp: the contacts given (--contacts), not sampled")
    if "gripper" in doc:
        g = doc["gripper"]
        lines.append(f"gripper: {g['mass_g']:.1f} g, {g['volume_cm3']:.1f} cm3, voxel {g['voxel_mm']:.1f} mm")
    for name, c in doc.get("verification", {}).items():
        value = "-" if c.get("value") is None else f"{c['value']:.4g}"
        lines.append(f"  {'PASS' if c['passed'] else 'FAIL'} {name}: {value} {c.get('unit', '')} {c.get('detail', '')}")
    physics = doc.get("physics")
    if physics:
        angles = ", ".join(
            f"{label} {physics[key]:.0f}°"
            for key, label in (("roll_cw_deg", "roll CW"), ("roll_ccw_deg", "roll CCW"), ("tilt_deg", "tilt"))
            if physics.get(key) is not None
        )
        picked = f"physics: {physics['pickups']}/{physics['trials_run']} picked up"
        lines.append(picked + (f"; {angles}" if angles else ""))
    t = doc.get("timing", {})
    lines.append("time: " + ", ".join(f"{k.removesuffix('_s')} {v:.1f} s" for k, v in t.items() if v is not None))
    print("\n".join(lines), file=sys.stdout if result.success else sys.stderr)


def main(argv: list[str]) -> int:
    return run_design(parser().parse_args(argv))


def demo_main(argv: list[str]) -> int:
    """``./pg demo``: the bundled demo object of bench/objects, end to end with the simulated pick, at the
    paper's settings except that the first successful candidate ends the trajectory stage."""
    p = argparse.ArgumentParser(
        prog="./pg demo", description="Design and simulate the pick of the bundled demo object."
    )
    p.add_argument("--quick", action="store_true", help="reduced budgets (see ./pg design --help)")
    p.add_argument("--out", type=Path, default=ROOT / "out" / "demo")
    extra = p.parse_args(argv)
    sys.path.insert(0, str(ROOT / "bench" / "objects"))
    from evaluation_set import demo_entry  # the manifest of the bundled objects

    entry = demo_entry()
    mesh = ROOT / "bench" / "objects" / entry["file"]
    # One successful candidate is enough for a demo (the paper's runs stopped after three).
    args = [str(mesh), "--execute", "--out", str(extra.out), "--set", "traj.successes=1"]
    if entry.get("grasp") == "down":
        args.append("--down")
    for name, value in entry.get("params", {}).items():
        args += ["--set", f"{name}={value}"]
    if extra.quick:
        args.append("--quick")
    print(f"demo: {entry['name']} ({entry.get('note', '')})", file=sys.stderr)
    return run_design(parser("./pg demo").parse_args(args))
