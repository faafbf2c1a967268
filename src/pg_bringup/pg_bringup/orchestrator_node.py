"""The ``orchestrator`` node: serves ``DesignGripper`` (``/design_gripper``), the whole pipeline.

candidates (pg_grasp service) → trajectory (ranked candidates handed to the idle pg_traj workers in
parallel, until ``traj.successes`` succeed or they run out) → topology (pg_topopt on the best success)
→ verification (independent, :mod:`pg_bringup.verify`) → physics (the pickup in MuJoCo, :mod:`pg_sim.physics`;
the next successful trajectory is tried when the object does not come up) → optionally the pick on the arm →
the design record (:mod:`pg_core.record`) and its report. Feedback names the stage and its progress;
cancel stops every stage; a failure anywhere ends with a specific reason and still writes the record.
"""

from __future__ import annotations

import contextlib
import json
import shutil
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import numpy as np
import trimesh
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from pg_bringup.action_worker import ActionWorker, FoundServers, FoundWorkers
from pg_bringup.design_record import RunOutcome, build_record
from pg_bringup.fallback import first_that_works
from pg_bringup.quick import QUICK_OVERRIDES
from pg_bringup.report import write_report
from pg_bringup.verify import verify_design
from pg_bringup.worker_pool import PoolCanceled, WorkerPool, WorkersLost
from pg_core.errors import ErrorCode, PgError
from pg_core.paths import check_within
from pg_core.record import OutputFolderError, check_output_folder, plain, write_record
from pg_core.robot import JOINT_NAMES
from pg_grasp.low_holds import floors_to_retry
from pg_msgs.action import DesignGripper, ExecutePick, OptimizeTopology, OptimizeTrajectory
from pg_msgs.srv import GenerateGraspCandidates, LoadScene
from pg_pick.timing import plan_pick, write_trajectory_csv
from pg_pick.ur_interface import JOINT_STATES_TOPIC, joint_vectors
from pg_ros.action_client import AnsweredResult, LockedActionClient
from pg_ros.convert import (
    contacts_from_msgs,
    error_msg,
    inline_object,
    keyframes_from_msg,
    keyframes_msg,
    mesh_arrays,
    parameters_from_msg,
    parameters_msg,
    scene_from_spec,
    skeleton_from_msg,
    xyz,
)
from pg_ros.helper_node import helper_node, take_queued
from pg_ros.node_params import declare_mesh_roots, declare_params, declare_roots
from pg_ros.node_watch import NodeWatch
from pg_ros.stage_server import GoalContext, StageServer, run_node
from pg_sim.physics.design import DesignError, load_design
from pg_sim.physics.protocol import RISE_FRACTION, simulate_design

GRASP_SERVICE = "/generate_grasp_candidates"
DRIVER_ACTION = "/driver/execute_pick"
SIM_LOAD_SCENE = "/sim_ur5/load_scene"
SCENE_WAIT = 120.0  # s for the simulated arm to build the object's twin (a few seconds; more on a busy machine)
RECORDER_SPLIT = "/recorder/split"
RECORD_TOPIC = "/pg/design_record"
RECORD_SETTLE = 0.3  # s for the recorder to receive the record before its file is closed
SERVER_WAIT = 10.0  # s to wait for a stage's server before failing with its name
RESTART_WAIT = 60.0  # s the same for a server that may be coming back from a restart
ANSWER_GRACE = 120.0  # s past traj.max_time (a worker's first goal on a new object builds its collision world)


class NodeLostError(PgError):
    """The node serving a request died or was restarted while it held the request."""

    def __init__(self, label: str) -> None:
        super().__init__(ErrorCode.NODE_LOST, f"{label} died or was restarted while it held the request")
        self.label = label


class CanceledError(Exception):
    """The goal was cancelled while a stage ran."""


@contextlib.contextmanager
def staged_record(run: RunOutcome, prefix: str):
    """The run's record as it would be written, in a temporary folder made here (yielded) and removed after."""
    staging = Path(tempfile.mkdtemp(prefix=prefix))
    try:
        record, files = build_record(run)
        yield write_record(staging / "record", record, files).parent
    finally:
        shutil.rmtree(staging, ignore_errors=True)  # made above, holds only the staged copy


class Orchestrator(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("orchestrator", **kwargs)
        self.params = declare_params(self)
        self.workers = int(self.declare_parameter("workers", 2).value)
        self.out_root = Path(self.declare_parameter("out_root", "out").value)
        self.mesh_roots = declare_mesh_roots(self)
        self.output_roots = declare_roots(
            self, "output_roots", [str(self.out_root)], "folders a goal's output_dir must lie in"
        )
        group = ReentrantCallbackGroup()
        self.grasp = self.create_client(GenerateGraspCandidates, GRASP_SERVICE, callback_group=group)
        self.traj_servers = FoundServers(self, OptimizeTrajectory, callback_group=group)  # any host of the domain
        self.topopt_servers = FoundServers(self, OptimizeTopology, callback_group=group)
        self.driver = LockedActionClient(self, ExecutePick, DRIVER_ACTION, callback_group=group)
        self.split = self.create_client(Trigger, RECORDER_SPLIT, callback_group=group)
        self.load_scene = self.create_client(LoadScene, SIM_LOAD_SCENE, callback_group=group)
        latched = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.record_pub = self.create_publisher(String, RECORD_TOPIC, latched)
        # The arm's latest state, the start of the record's trajectory.csv; never spun (read when needed),
        # so the joint states at up to 500 Hz cost this node nothing.
        self.state_node = helper_node(self, "state")
        self._joint_states = self.state_node.create_subscription(
            JointState, self.resolve_topic_name(JOINT_STATES_TOPIC), lambda _msg: None, 1
        )
        self.server = StageServer(self, DesignGripper, "/design_gripper", self.execute)
        self.get_logger().info(
            f"serving /design_gripper; {self.workers} trajectory workers started with it, and any others on the graph"
        )

    # ------------------------------------------------------------ helpers
    def _wait(self, future, ctx: GoalContext, timeout: float | None = None, on_cancel=None, watch=None):
        """The result of ``future``; CanceledError on cancel, NodeLostError when ``watch`` sees its node go."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while not future.done():
            if ctx.should_stop():
                if on_cancel:
                    on_cancel()
                raise CanceledError()
            if watch is not None and watch.lost():
                raise NodeLostError(watch.label)
            if deadline and time.monotonic() > deadline:
                raise PgError(ErrorCode.INTERNAL, f"no answer within {timeout:.0f} s")
            time.sleep(0.02)
        return future.result()

    def _send(self, client, goal, ctx: GoalContext, feedback_callback=None):
        """The goal handle of ``goal`` sent to ``client`` (see LockedActionClient.send_goal_answered)."""
        try:
            handle = client.send_goal_answered(goal, feedback_callback=feedback_callback, should_stop=ctx.should_stop)
        except TimeoutError as exc:
            raise PgError(ErrorCode.INTERNAL, str(exc)) from exc
        if handle is None:
            raise CanceledError()
        return handle

    def _once_more_if_lost(self, what: str, call):
        """``call()``, and once more when the node serving it was lost meanwhile (the supervisor restarts it);
        a second loss ends the design with NODE_LOST."""
        try:
            return call()
        except NodeLostError as exc:
            self.get_logger().warning(f"{exc.message}: {what} once more")
            return call()

    def _need(self, client, name: str, wait: float = SERVER_WAIT) -> None:
        ready = (
            client.wait_for_service(timeout_sec=wait)
            if hasattr(client, "wait_for_service")
            else (client.wait_for_server(timeout_sec=wait))
        )
        if not ready:
            raise PgError(ErrorCode.INTERNAL, f"{name} is not running (waited {SERVER_WAIT:.0f} s): start the graph")

    # ------------------------------------------------------------ the run
    def execute(self, goal, ctx: GoalContext):
        with tempfile.TemporaryDirectory(prefix="pg_design_") as work:  # the stages' files until the record has them
            return self._execute(goal, ctx, Path(work))

    def _execute(self, goal, ctx: GoalContext, work: Path):
        run = RunOutcome(source=goal.object.mesh_path or "inline")
        t0 = time.monotonic()
        out_dir = Path(goal.output_dir) if goal.output_dir else self.out_root / (Path(run.source).stem or "inline")
        overrides = [*(parameters_msg(QUICK_OVERRIDES).overrides if goal.quick else []), *goal.parameters.overrides]
        goal.parameters.overrides = overrides
        result = DesignGripper.Result()
        try:
            check_within(out_dir, self.output_roots, "output folder", "output_roots")
            check_output_folder(out_dir)  # refused before minutes of work, and nothing there is touched
        except PgError as exc:
            result.error = error_msg(exc.code, exc.message)
            return result
        stage = "candidates"
        try:
            run.params = parameters_from_msg(goal.parameters, self.params)
            run.scene = scene_from_spec(goal.object, run.params, self.mesh_roots)
            for repair in run.scene.repairs:
                self.get_logger().warning(f"the object mesh: {repair}")
            cands = self.candidates_or_lower_floors(goal, ctx, run)
            stage = "trajectory"
            spec = inline_object(goal.object, run.params, self.mesh_roots)  # its servers may be on other hosts
            wins = self.stage_trajectory(goal, ctx, run, cands, spec)
            stages = {"name": "topology"}

            def design_of(win):
                stages["name"] = "topology"
                design = self.stage_topology(goal, ctx, run, *win, spec, work)
                stages["name"] = "verification"
                self.stage_verification(ctx, run, design)
                stages["name"] = "physics"
                self.stage_physics(ctx, run)
                return design

            try:
                (best, best_traj), design = first_that_works(
                    wins,
                    design_of,
                    label=lambda win: f"rank {win[0].rank}",
                    retry=(ErrorCode.TOPOLOGY_FAILED, ErrorCode.PICKUP_FAILED),
                    on_failure=lambda win, exc: self.get_logger().warning(
                        f"{stages['name']} failed for rank {win[0].rank} ({exc.message}); trying the next trajectory"
                    ),
                )
            finally:
                stage = stages["name"]
            if goal.execute and run.success:
                stage = "execution"
                self.stage_execution(ctx, run)
            result.candidate, result.design = best, design
            result.keyframes, result.skeleton = best_traj.keyframes, best_traj.skeleton
        except CanceledError:
            run.error_code, run.error_message, run.error_stage = ErrorCode.CANCELED, f"canceled during {stage}", stage
        except PgError as exc:
            run.error_code, run.error_message, run.error_stage = exc.code, exc.message, stage
        except Exception as exc:  # the run ends with a record whatever happened
            run.error_code, run.error_message, run.error_stage = (
                ErrorCode.INTERNAL,
                f"{type(exc).__name__}: {exc}",
                stage,
            )
            self.get_logger().error(f"{stage}: {exc!r}")
        run.timing["total_s"] = time.monotonic() - t0
        ctx.feedback(stage="record", progress=0.0, detail=str(out_dir))
        record, files = build_record(run)
        self.record_pub.publish(String(data=json.dumps(plain(record))))  # into the run's recording too
        time.sleep(RECORD_SETTLE)
        run.mcap_path = self._split_recording()
        record, files = build_record(run)
        try:
            path = write_record(out_dir, record, files)
        except (OutputFolderError, OSError) as exc:  # e.g. the folder changed or the disk is full meanwhile
            kept = f"; the recording stays at {run.mcap_path}" if run.mcap_path else ""
            message = f"the design record was not written: {exc}{kept}"
            self.get_logger().error(message)
            result.error = error_msg(getattr(exc, "code", ErrorCode.INTERNAL), message)
            return result
        try:
            write_report(out_dir)
        except Exception as exc:  # a report problem must not lose the record
            self.get_logger().error(f"report.html not written: {exc!r}")
        result.success = bool(record["success"])
        result.error = error_msg(record["error"]["code"], record["error"]["message"])
        result.record_path = str(path)
        for key in ("candidates", "trajectory", "topology", "total"):
            setattr(result, f"{key}_seconds", float(run.timing.get(f"{key}_s", 0.0)))
        return result

    def candidates_or_lower_floors(self, goal, ctx: GoalContext, run: RunOutcome) -> list:
        """The candidates; when none is stable at the default floors and the part's holds lie near the
        floor, once more at the floors :func:`pg_grasp.low_holds.floors_to_retry` finds, which then hold for
        every later stage (``run.adjustments`` records the change). When no floor would do, the error says
        how high a hold must be."""

        def ask() -> list:
            return self._once_more_if_lost("asking for candidates", lambda: self.stage_candidates(goal, ctx, run))

        try:
            return ask()
        except PgError as exc:
            scene = run.scene
            if scene.contacts_object is not None:  # the user chose the contacts: no other floor changes them
                raise
            holds = floors_to_retry(exc.code, scene.mesh, scene.floor_z, scene.gravity_dir, run.params)
            if holds is None:
                raise
            if not holds.changes:
                raise PgError(exc.code, f"{exc.message}; {holds.reason}") from exc
            first_error = exc.message
        changes = ", ".join(f"{c.name} {c.before:g} → {c.after:.4g} m" for c in holds.changes)
        self.get_logger().warning(f"no stable candidate: {holds.reason}; trying once more with {changes}")
        ctx.feedback(stage="candidates", progress=0.0, detail=f"holds near the floor: trying {changes}")
        goal.parameters.overrides = [*goal.parameters.overrides, *parameters_msg(holds.overrides()).overrides]
        run.params = parameters_from_msg(goal.parameters, self.params)
        run.adjustments.append(
            {
                "stage": "candidates",
                "reason": holds.reason,
                "first_error": first_error,
                "changes": [change.to_record() for change in holds.changes],
            }
        )
        try:
            return ask()
        except PgError as exc:
            raise PgError(exc.code, f"{exc.message} (also with {changes}: {holds.reason})") from exc

    def stage_candidates(self, goal, ctx: GoalContext, run: RunOutcome) -> list:
        t = time.monotonic()
        given = run.scene is not None and run.scene.contacts_object is not None
        detail = "checking the given contacts" if given else "sampling and ranking grasp configurations"
        ctx.feedback(stage="candidates", progress=0.0, detail=detail)
        self._need(self.grasp, "the pg_grasp service", wait=RESTART_WAIT)
        req = GenerateGraspCandidates.Request(object=goal.object, parameters=goal.parameters)
        watch = NodeWatch(self, "pg_grasp")
        resp = self._wait(self.grasp.call_async(req), ctx, watch=watch)
        run.timing["candidates_s"] = run.timing.get("candidates_s", 0.0) + time.monotonic() - t
        run.counts.update(sampled=resp.sampled, stable=resp.stable, reachable=resp.reachable)
        if resp.error.code != ErrorCode.OK:
            raise PgError(resp.error.code, resp.error.message)
        run.counts["candidates"] = len(resp.candidates)
        ctx.feedback(stage="candidates", progress=1.0, detail=f"{len(resp.candidates)} ranked candidates")
        return list(resp.candidates)

    def stage_trajectory(self, goal, ctx: GoalContext, run: RunOutcome, cands: list, spec):
        """Hand the ranked candidates to the pg_traj workers on the graph (:class:`WorkerPool`), the object
        ``spec`` inline: the successes, best first."""
        t = time.monotonic()
        last: dict[int, object] = {}

        def feedback_for(cand):
            def keep(msg) -> None:
                last[cand.rank] = msg.feedback

            return keep

        def make_goal(cand):
            return OptimizeTrajectory.Goal(object=spec, candidate=cand, parameters=goal.parameters)

        budget = run.params.traj.max_time  # a worker stops at its budget; one that gives no answer long after is lost
        answer_within = max(2.0 * budget, budget + ANSWER_GRACE) if budget > 0 else None
        workers = FoundWorkers(
            self.traj_servers,
            partial(
                ActionWorker,
                self,
                make_goal=make_goal,
                feedback_for=feedback_for,
                should_stop=ctx.should_stop,
                answer_within=answer_within,
            ),
        )

        pool = WorkerPool(
            workers,
            succeeded=lambda result: result.success,
            needed=run.params.traj.successes,
            stage_time=run.params.traj.stage_time,
        )

        def progress(outcome, running: int, queued: int) -> None:
            done = outcome.finished
            latest = [f"rank {r}: {m.evaluations} evals, cost {m.best.total:.3g}" for r, m in sorted(last.items())]
            ctx.feedback(
                stage="trajectory",
                progress=len(done) / max(1, min(len(cands), len(done) + running + queued)),
                detail=f"{len(done)} tried, {sum(r.success for _, r in done)} succeeded; " + "; ".join(latest[-2:]),
            )

        try:
            outcome = pool.run(cands, should_stop=ctx.should_stop, on_progress=progress)
        except PoolCanceled as exc:
            raise CanceledError() from exc
        except WorkersLost as exc:
            raise PgError(ErrorCode.NODE_LOST, f"trajectory stage: {exc}") from exc
        finally:
            run.timing["trajectory_s"] = time.monotonic() - t
        if outcome.stopped_by_time:
            self.get_logger().info(f"trajectory stage: {run.params.traj.stage_time:g} s spent, going on")
        for loss in outcome.losses:
            self.get_logger().warning(
                f"{loss.worker} was lost while on rank {loss.item.rank} ({loss.reason}); the rank was re-queued"
            )
        done = outcome.finished
        run.counts["candidates_tried"] = len(done)
        run.counts["trajectory_jobs_lost"] = len(outcome.losses)
        run.trajectory_jobs = [
            {
                "rank": int(cand.rank),
                "worker": outcome.workers_of[id(cand)],
                "host": result.host,
                "seconds": outcome.seconds_of[id(cand)],
                "worker_seconds": float(result.seconds),
                "success": bool(result.success),
                "evaluations": int(result.evaluations),
                "error": result.error.message,
            }
            for cand, result in done
        ]
        run.trajectory_jobs += [
            {
                "rank": int(loss.item.rank),
                "worker": loss.worker,
                "host": "",
                "seconds": None,
                "success": False,
                "lost": True,
                "error": loss.reason,
            }
            for loss in outcome.losses
        ]
        wins = sorted([(c, r) for c, r in done if r.success], key=lambda cr: cr[0].rank)
        if not wins:
            reasons = {r.error.message.split(" (")[0] for _, r in done if r.error.message}
            reasons |= {f"{loss.worker} lost on rank {loss.item.rank}" for loss in outcome.losses}
            raise PgError(
                ErrorCode.NO_TRAJECTORY,
                f"no collision-free trajectory for {len(done)} candidates"
                + (f" ({'; '.join(sorted(reasons))})" if reasons else ""),
            )
        return wins

    @staticmethod
    def _choose(run: RunOutcome, cand, traj) -> None:
        """Make ``cand`` and its trajectory the run's (what the record and the later stages use)."""
        contacts, normals, forces = contacts_from_msgs(run.scene, cand.contacts)
        run.candidate = dict(
            contacts=contacts,
            normals=normals,
            forces=forces,
            rank=cand.rank,
            partial_min_wrench=cand.partial_min_wrench,
            finger_length=cand.finger_length,
        )
        run.keyframes = keyframes_from_msg(traj.keyframes)
        run.skeleton = skeleton_from_msg(traj.skeleton)

    def stage_topology(self, goal, ctx: GoalContext, run: RunOutcome, cand, traj, spec, work: Path):
        """One topology run on ``cand`` and its trajectory, on any pg_topopt server of the graph (the graph's own
        or one of ``./pg worker --topopt``, on any host; the object ``spec`` inline, the files back as bytes,
        written under ``work``). A server lost while it holds the goal (died, restarted, host gone) costs one
        more try; a second loss ends the design with NODE_LOST. The execute loop tries the next successful
        trajectory when this one raises TOPOLOGY_FAILED (its seconds add up in ``topology_s``)."""
        t = time.monotonic()
        self._choose(run, cand, traj)
        g = OptimizeTopology.Goal(
            object=spec,
            candidate=cand,
            keyframes=traj.keyframes,
            skeleton=traj.skeleton,
            voxel_size=0.0,
            output_dir="",
            parameters=goal.parameters,
        )
        iterations = max(1, run.params.topopt.iterations)
        history = run.history["topology"] = []

        def on_feedback(msg):
            f = msg.feedback
            history.append([f.iteration, f.compliance, f.volume_fraction, f.change])
            ctx.feedback(
                stage="topology",
                progress=min(1.0, f.iteration / iterations),
                detail=f"iteration {f.iteration}: compliance {f.compliance:.4g}, volume {f.volume_fraction:.3f}",
            )

        servers = FoundWorkers(
            self.topopt_servers,
            partial(
                ActionWorker,
                self,
                make_goal=lambda _: g,
                feedback_for=lambda _: on_feedback,
                should_stop=ctx.should_stop,
            ),
        )

        pool = WorkerPool(
            servers, succeeded=lambda _: True, needed=1, max_losses=1, lost_after=RESTART_WAIT, what="pg_topopt server"
        )
        try:
            outcome = pool.run([cand], should_stop=ctx.should_stop)
        except PoolCanceled as exc:
            raise CanceledError() from exc
        except WorkersLost as exc:
            raise PgError(ErrorCode.NODE_LOST, f"topology stage: {exc}") from exc
        finally:
            run.timing["topology_s"] = run.timing.get("topology_s", 0.0) + time.monotonic() - t
        run.counts["topology_tried"] = run.counts.get("topology_tried", 0) + len(outcome.finished) + len(outcome.losses)
        for loss in outcome.losses:
            self.get_logger().warning(
                f"{loss.worker} died or was restarted while it held the request: running topology once more"
            )
        if not outcome.finished:
            lost = ", ".join(loss.worker for loss in outcome.losses)
            raise PgError(ErrorCode.NODE_LOST, f"topology stage: the goal was lost twice ({lost})")
        res = outcome.finished[0][1]
        run.topology = {
            "grid": [int(n) for n in res.grid_shape],
            "voxel_m": run.params.topopt.voxel,
            "active_voxels": int(res.active_voxels),
            "dofs": int(res.dofs),
            "iterations": int(res.iterations),
            "solves": int(res.solves),
            "solve_s": float(res.solve_seconds),
            "seconds": float(res.seconds),
        }
        if not res.success:
            raise PgError(res.error.code or ErrorCode.TOPOLOGY_FAILED, res.error.message)
        d = res.design
        folder = work / f"topology_rank_{cand.rank}"
        folder.mkdir(exist_ok=True)
        paths = {}
        for key, name, data in (
            ("stl", "gripper.stl", d.stl),
            ("pads", "gripper_pads.stl", d.pads_stl),
            ("threemf", "gripper.3mf", d.threemf),
        ):
            if len(data):
                (folder / name).write_bytes(bytes(data))
                paths[key] = str(folder / name)
        run.gripper = dict(
            mass_kg=d.mass,
            volume_m3=d.volume,
            voxel_m=d.voxel_size,
            bbox_min=xyz(d.bbox_min),
            bbox_max=xyz(d.bbox_max),
            stl=paths.get("stl", ""),
            pads=paths.get("pads", ""),
            threemf=paths.get("threemf", ""),
        )
        return d

    def stage_verification(self, ctx: GoalContext, run: RunOutcome, design) -> None:
        t = time.monotonic()
        ctx.feedback(stage="verification", progress=0.0, detail="sweeping the gripper along the trajectory")
        v, f = mesh_arrays(design.mesh)
        body = trimesh.Trimesh(v, f, process=False)
        c = run.candidate
        checks = verify_design(run.scene, c["contacts"], c["normals"], run.keyframes, body, run.params)
        run.verification = {k: chk.as_dict() for k, chk in checks.items()}
        run.timing["verification_s"] = time.monotonic() - t
        q_start, run.trajectory_start = self._start_state(run.params)
        csv_path = Path(tempfile.mkdtemp(prefix="pg_pick_")) / "trajectory.csv"
        run.trajectory_csv = write_trajectory_csv(plan_pick(q_start, run.keyframes, run.params), csv_path)
        ctx.feedback(
            stage="verification", progress=1.0, detail=f"{sum(x.passed for x in checks.values())}/{len(checks)} passed"
        )

    def stage_physics(self, ctx: GoalContext, run: RunOutcome) -> None:
        """The physics check (:mod:`pg_sim.physics`) of a verified design, on its record as it would be
        written: ``sim.trials`` pickups and the post-grasp tests. Raises PICKUP_FAILED when trial 0 (the
        object placed as designed) does not come up, so that the next trajectory is tried. Skipped when
        ``sim.trials`` is 0 or the design failed its verification."""
        sim = run.params.sim
        run.physics = None
        if sim.trials == 0 or not run.success:
            return
        t = time.monotonic()
        ctx.feedback(stage="physics", progress=0.0, detail=f"{sim.trials} pickup trial(s) in MuJoCo")
        try:
            with staged_record(run, "pg_physics_") as folder:
                result = simulate_design(load_design(folder, sim), sim)
        except DesignError as exc:
            raise PgError(ErrorCode.INTERNAL, f"the physics check could not read the design: {exc}") from exc
        run.physics = result.to_record()
        run.timing["physics_s"] = time.monotonic() - t
        ctx.feedback(stage="physics", progress=1.0, detail=f"{result.pickups}/{len(result.trials)} picked up")
        if not result.nominal_success:
            trial = result.trials[0]
            raise PgError(
                ErrorCode.PICKUP_FAILED,
                f"in the physics check the object placed as designed was not picked up ({trial.reason}; it rose "
                f"{1000 * trial.rise:.0f} mm)",
            )

    def _start_state(self, params) -> tuple[np.ndarray, str]:
        """Where the pick starts (rad, controller joint order) and where that came from: the arm's latest
        /joint_states (the real one's or the simulated one's), else ``driver.sim_initial_joints``."""
        latest = None
        for msg, _info in take_queued(self._joint_states):
            latest = msg
        vectors = joint_vectors(latest, JOINT_NAMES) if latest is not None else None
        if vectors is None:
            return np.asarray(params.driver.sim_initial_joints, dtype=float), "driver.sim_initial_joints"
        return vectors[0], JOINT_STATES_TOPIC

    def stage_execution(self, ctx: GoalContext, run: RunOutcome) -> None:
        t = time.monotonic()
        self._need(self.driver, "the driver's execute_pick action")

        def on_feedback(msg):
            ctx.feedback(stage="execution", progress=msg.feedback.progress, detail=msg.feedback.phase)

        twin = self._load_twin(ctx, run)
        g = ExecutePick.Goal(keyframes=keyframes_msg(run.keyframes), mode="")
        watch = NodeWatch(self, "driver")
        try:
            handle = self._send(self.driver, g, ctx, on_feedback)
            try:
                res = self._wait(
                    AnsweredResult(self.driver, handle), ctx, on_cancel=handle.cancel_goal_async, watch=watch
                ).result
            except NodeLostError as exc:  # never redone on its own: the arm stopped somewhere mid-pick
                raise PgError(
                    ErrorCode.NODE_LOST, f"{exc.message} during the pick: check the arm before the next one"
                ) from exc
        finally:
            if twin:
                self.load_scene.call_async(LoadScene.Request(record_dir=""))  # the arm carries nothing again
        run.timing["execution_s"] = time.monotonic() - t
        run.verification["execution"] = {
            "value": res.max_tracking_error,
            "tolerance": run.params.driver.goal_tolerance,
            "unit": "rad",
            "passed": bool(res.success),
            "detail": res.error.message or f"pick took {res.duration:.2f} s",
        }
        if res.object_tracked:
            need = RISE_FRACTION * run.params.driver.lift_height
            run.verification["object_lift"] = {
                "value": res.object_rise,
                "tolerance": need,
                "unit": "m",
                "passed": bool(res.object_rise >= need),
                "detail": f"the simulated arm's twin of the object rose {1000 * res.object_rise:.0f} mm during the "
                f"{1000 * run.params.driver.lift_height:.0f} mm lift (needed: {1000 * need:.0f} mm)",
            }

    def _load_twin(self, ctx: GoalContext, run: RunOutcome) -> bool:
        """Give the simulated arm the design's object (its digital twin, ``/pg/object_pose``) when one serves
        ``/sim_ur5/load_scene`` and ``sim.twin`` is on; whether it carries it now. A real arm has no such
        service: nothing happens. The record is staged in a folder made here and removed after the answer
        (the arm has read it)."""
        if not run.params.sim.twin or not self.load_scene.wait_for_service(timeout_sec=0.5):
            return False
        ctx.feedback(stage="execution", progress=0.0, detail="the simulated arm loads the object's twin")
        with staged_record(run, "pg_twin_") as folder:
            answer = self._wait(
                self.load_scene.call_async(LoadScene.Request(record_dir=str(folder))), ctx, timeout=SCENE_WAIT
            )
        if not answer.success:
            self.get_logger().warning(f"the simulated arm carries no object: {answer.message}")
        return bool(answer.success)

    def _split_recording(self) -> Path | None:
        """Close the recorder's current file (it starts a new one) and return its path, if a recorder runs."""
        if not self.split.wait_for_service(timeout_sec=0.5):
            return None
        future = self.split.call_async(Trigger.Request())
        deadline = time.monotonic() + 10
        while not future.done() and time.monotonic() < deadline:
            time.sleep(0.02)
        if not future.done() or not future.result().success:
            return None
        return Path(future.result().message)


def main() -> int:
    return run_node(Orchestrator)


if __name__ == "__main__":
    sys.exit(main())
