"""The ``driver`` node: runs a pick (``pg_msgs/action/ExecutePick`` at ``/driver/execute_pick``) on a UR5
through the interfaces of the Universal_Robots_ROS2_Driver, or on the simulated UR5 (``sim_ur5``).

A goal carries the keyframes (positions only, first = approach, last = grasp) and an output mode. The
driver

1. reads the robot state from ``/joint_states`` by joint name (``pg_core.robot.JOINT_NAMES``), waiting up to
   ``driver.state_wait`` for a fresh one, and refuses to start when it is **unknown** (no state naming all
   six joints ever arrived: ``ROBOT_STATE_UNKNOWN``), **stale** (the newest one was received more than
   ``driver.stale_timeout`` ago: ``ROBOT_STATE_STALE``) or when the robot is not where the plan begins
   (``START_STATE_MISMATCH``, below);
   it also waits (as long) for the mode's command topic to have a subscriber, the controller, and refuses
   with ``CONTROLLER_INACTIVE`` when none appears (an inactive controller would drop every command);
2. plans the pick from the measured position at rest with :func:`pg_pick.timing.plan_pick` (approach →
   insert → lift → retreat, sampled at ``driver.control_rate``) and refuses a plan that leaves the joint
   limits (``NO_TRAJECTORY``);
3. sends it in one of two modes:

   - ``trajectory``: one ``trajectory_msgs/JointTrajectory`` on
     ``/scaled_joint_trajectory_controller/joint_trajectory`` that passes the controller's validation (the six
     joints by name, strictly increasing ``time_from_start``, zero velocity at the last point): positions,
     velocities and accelerations of the plan at about ``TRAJECTORY_POINT_RATE`` points per second plus every
     segment end (the keyframes), stamped ``TRAJECTORY_LEAD`` seconds ahead so that the controller starts it
     at a known instant; then it monitors the joint states while the trajectory runs;
   - ``stream``: ``std_msgs/Float64MultiArray`` positions (controller joint order) on
     ``/forward_position_controller/commands``, the next plan sample at every tick of a timer at the control
     rate (a late tick delays the rest of the motion rather than making the arm jump two samples); at each
     rest point of the plan (the keyframes, the end of each phase) the stream holds until the measured
     state is within ``driver.goal_tolerance`` of it, so a lagging servo cannot round the corner there.

**Where the plan begins.** The approach starts at the measured position, so the plan always begins where
the robot was when it was planned. The start check therefore asks whether the robot is *still* there and
at rest: when the goal arrives every joint must be slower than ``driver.start_velocity_tolerance`` (a
robot that moves is being commanded by someone else), and just before the first command goes out (the
trajectory's first point / the first streamed position) the newest joint state must lie within
``driver.start_tolerance`` rad (max over joints) of the plan's first sample. Either failure is
``START_STATE_MISMATCH``.

**Stopping.** A cancel of the goal, a call of ``~/stop`` (``std_srvs/Trigger``) and joint states going stale
while the arm moves all bring it to a jerk-limited stop (:func:`pg_pick.timing.stop_profile`, the project's
limits) from the commanded state: in stream mode the stop's samples are streamed from the last command
sent, then streaming stops and the controller holds the last position; in trajectory mode a stop trajectory
replaces the running one. The goal then ends: CANCELED for a cancel or ``~/stop``, ROBOT_STATE_STALE for
stale states. A stream that waits at a rest point longer than ``driver.settle_timeout``, and a pick whose arm
does not come within ``driver.goal_tolerance`` of its end that long after the plan ended, end
``PICK_NOT_SETTLED``.

**Threads.** The action server and ``~/stop`` run on the process's multi-threaded executor (``run_node``);
the commands out and the stream timer on a helper node ``<name>_io`` spun by its own single-threaded
executor in a thread of its own. The joint states are not taken by an executor: a thread takes what the
subscription (on a helper node ``<name>_state`` that nothing spins) has queued every ``STATE_POLL`` s
(``STATE_POLL_RUN`` while a pick runs), each state with its reception time, and every read of the newest
state takes what came since first. Why: an executor wakes, rebuilds its wait set and waits again for every
message, ~1 ms of CPU per state on these machines, 14 % of a core at 125 Hz whether or not a pick runs;
taken in batches the idle driver costs 3-4 % (``bench/bench_driver.py --sections idle``).

**Result.** ``success`` when the plan ran to its end and the arm came within ``driver.goal_tolerance`` of
the final position within ``driver.settle_timeout``; ``max_tracking_error``: the largest
|commanded − measured| joint position (rad) over the joint states received while the pick ran, each state
compared at its header stamp with the command in force then (stream: the newest position sent; trajectory:
the plan interpolated at that time); ``duration``: seconds from the first command to the end;
``object_tracked`` and ``object_rise``: whether ``/pg/object_pose`` (the simulated arm's digital twin of the
object) was heard during the pick, and how far (m) the object rose from the start of the pick to the end of
the lift (:class:`pg_pick.object_heights.ObjectHeights`; a real arm publishes no such pose). Feedback
(``phase`` of :data:`pg_pick.timing.PHASES` or ``stopping``, ``progress`` 0…1 within that phase as
:meth:`TimedTrajectory.progress` defines it, ``elapsed`` s since the goal started) at
``driver.feedback_rate``.
"""

from __future__ import annotations

import contextlib
import math
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pg_core.errors import ErrorCode, PgError
from pg_core.params import DriverParams
from pg_core.robot import JOINT_NAMES, default_robot
from pg_msgs.action import ExecutePick
from pg_pick.object_heights import ObjectHeights
from pg_pick.timing import Limits, TimedTrajectory, plan_pick, stop_profile
from pg_pick.ur_interface import (
    JOINT_STATES_TOPIC,
    OBJECT_POSE_TOPIC,
    STREAM_TOPIC,
    TRAJECTORY_TOPIC,
    joint_vectors,
    stamp_ns,
)
from pg_ros.convert import error_msg, keyframes_from_msg
from pg_ros.helper_node import helper_node, take_queued
from pg_ros.node_params import declare_params
from pg_ros.stage_server import GoalContext, StageServer, run_node

ACTION = "~/execute_pick"
STOP_SERVICE = "~/stop"
MODES = ("trajectory", "stream")
TRAJECTORY_POINT_RATE = 25.0  # Hz: points per second of a sent trajectory (the controller splines between)
# s: a trajectory's header stamp lies this far ahead, so it starts at a known time. It must cover the time the
# message takes to reach the controller: one that arrives after its stamp starts late there (sim_ur5) or jumps
# ahead to catch up (joint_trajectory_controller), and the tracking error grows by the top speed times the
# delay (1.5 rad/s x 0.1 s = 0.15 rad in a pick). 0.05 s left no room for a scheduling hiccup of the sender,
# DDS or the receiver, which reach ~0.25 s on a loaded 2-core machine; 0.3 s delays each pick that much.
TRAJECTORY_LEAD = 0.3
# s: a stop trajectory's first point lies this far into the stop; the controller blends from the arm's state
# at reception to it, which absorbs the (unknown) time the message took to arrive.
STOP_BLEND = 0.2
MONITOR_PERIOD = 0.02  # s: how often the goal's thread checks cancel, stop, stale states and the end
STATE_POLL = 0.05  # s: how often the queued joint states are taken while no pick runs
STATE_POLL_RUN = 0.005  # s: the same while a pick runs (the stream's rest points and stale check use them)
STATE_DEPTH = 200  # joint states the subscription keeps: 0.4 s at 500 Hz, many polls' worth
OBJECT_DEPTH = 100  # object poses the subscription keeps: 2 s at the simulated arm's 50 Hz
OBJECT_WAIT = 3.0  # s: how long the end of a pick waits for the object's pose at the end of the lift


@dataclass(frozen=True)
class RobotState:
    """One joint state in controller joint order: ``q`` rad, ``qd`` rad/s, ``stamp_ns`` its header stamp (ROS
    time; the reception time when the stamp is 0), ``received`` the monotonic reception time, s."""

    q: np.ndarray
    qd: np.ndarray
    stamp_ns: int
    received: float


def state_from_msg(msg: JointState, received: float, now_ns: int) -> RobotState | None:
    """A JointState mapped by name, or None when it does not name all six joints with positions. A missing
    velocity counts as 0."""
    vectors = joint_vectors(msg, JOINT_NAMES)
    if vectors is None:
        return None
    q, qd = vectors
    stamp = stamp_ns(msg.header.stamp)
    return RobotState(q, qd if np.all(np.isfinite(qd)) else np.zeros(6), stamp if stamp != 0 else now_ns, received)


def sample_at(traj: TimedTrajectory, tau: float) -> np.ndarray:
    """Position (6,) of ``traj`` at ``tau`` s from its start, linear between samples, held outside."""
    f = min(max(tau * traj.rate, 0.0), len(traj.t) - 1.0)
    i = min(int(f), len(traj.t) - 2) if len(traj.t) > 1 else 0
    w = f - i
    return traj.q[i] if len(traj.t) == 1 else (1.0 - w) * traj.q[i] + w * traj.q[i + 1]


def point_indices(traj: TimedTrajectory, first_time: float = 0.0) -> list[int]:
    """Samples sent as trajectory points: about ``TRAJECTORY_POINT_RATE`` per second from ``first_time`` on,
    every segment end (the keyframes) and the last sample; never sample 0 (the state before the trajectory)."""
    stride = max(1, round(traj.rate / TRAJECTORY_POINT_RATE))
    last = len(traj.t) - 1
    first = max(1, math.ceil(first_time * traj.rate - 1e-9))
    keep = set(range(first, last + 1, stride)) | {int(k) for k in traj.segment_ends if k >= first} | {last}
    return sorted(k for k in keep if k >= 1)


def _duration(seconds: float) -> Duration:
    ns = round(seconds * 1e9)
    return Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def trajectory_msg(traj: TimedTrajectory, indices: list[int], stamp_ns: int = 0, shift: float = 0.0) -> JointTrajectory:
    """A JointTrajectory of the samples ``indices`` (time_from_start = t − ``shift``), header stamp
    ``stamp_ns`` (0 = start at reception)."""
    msg = JointTrajectory(joint_names=list(traj.joint_names))
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(int(stamp_ns), 1_000_000_000)
    msg.points = [
        JointTrajectoryPoint(
            positions=traj.q[k].tolist(),
            velocities=traj.qd[k].tolist(),
            accelerations=traj.qdd[k].tolist(),
            time_from_start=_duration(float(traj.t[k]) - shift),
        )
        for k in indices
    ]
    return msg


class Tracker:
    """The largest |commanded − measured| joint position (rad) of a run. Commands are either streamed
    positions (in force from the time they were sent until the next) or trajectories (in force from their
    start time, sampled at the state's time); states are compared at their header stamps (ns)."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._positions: deque[tuple[int, np.ndarray]] = deque()
        self._segments: list[tuple[int, TimedTrajectory]] = []
        self.max_error = 0.0
        self.samples = 0

    def position(self, t_ns: int, q: np.ndarray) -> None:
        with self._lock:
            self._positions.append((t_ns, np.array(q, dtype=float)))

    def trajectory(self, start_ns: int, traj: TimedTrajectory) -> None:
        with self._lock:
            self._segments.append((start_ns, traj))

    def state(self, t_ns: int, q: np.ndarray) -> None:
        with self._lock:
            ref = self._reference(t_ns)
            if ref is not None:
                self.max_error = max(self.max_error, float(np.max(np.abs(q - ref))))
                self.samples += 1

    def _reference(self, t_ns: int) -> np.ndarray | None:
        if self._positions:
            while len(self._positions) > 1 and self._positions[1][0] <= t_ns:
                self._positions.popleft()  # states arrive in time order: older commands are done with
            t0, q = self._positions[0]
            return q if t0 <= t_ns else None
        active = [(s, tr) for s, tr in self._segments if s <= t_ns]
        if not active:
            return None
        start, traj = active[-1]
        return sample_at(traj, (t_ns - start) * 1e-9)


@dataclass
class PickRun:
    """One goal in progress (shared by the goal's thread, the stream timer and the state callback)."""

    plan: TimedTrajectory
    mode: str
    t0: float = 0.0  # monotonic time of the plan's t = 0
    t0_ns: int = 0  # the same instant in ROS time
    plan_sample: int = 0  # last plan sample streamed
    stop: TimedTrajectory | None = None
    stop_t0: float = 0.0  # monotonic time of the stop's t = 0
    stop_sample: int = 0  # last stop sample streamed
    end: float = math.inf  # monotonic time the last command is due (trajectory mode)
    end_ns: int = 0  # ROS time the last command is due or was sent
    stop_code: ErrorCode | None = None
    stop_message: str = ""
    commands_done: bool = False  # stream: the last sample was sent
    hold_since: float | None = None  # stream: monotonic time the stream began to wait at a rest point
    lift_end_ns: int = 0  # ROS time the plan left its lift phase (0: not yet)
    timer: object = None  # stream: the timer that sends the samples
    tracker: Tracker = field(default_factory=Tracker)
    lock: threading.RLock = field(default_factory=threading.RLock)  # re-entered: holding() may request a stop

    def __post_init__(self) -> None:
        # Samples where the plan is at rest between two segments (the keyframes, the phase ends).
        self.rest_points = frozenset(int(k) for k in self.plan.segment_ends[1:-1])

    def request_stop(self, code: ErrorCode, message: str) -> None:
        """Ask for a stop (the first reason counts)."""
        with self.lock:
            if self.stop_code is None:
                self.stop_code, self.stop_message = code, message

    @property
    def final(self) -> TimedTrajectory:
        """What the arm follows last: the stop when there is one, else the plan."""
        return self.stop if self.stop is not None else self.plan


class DriverNode(Node):
    """Serves ExecutePick (one goal at a time) and ``~/stop``; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__("driver", **kwargs)
        self.params = declare_params(self, ("driver",))
        d: DriverParams = self.params.driver
        self.robot = default_robot()
        self.limits = Limits.from_params(d, self.robot.velocity_limit)
        self._state: RobotState | None = None
        self._state_lock = threading.Lock()
        self._run: PickRun | None = None
        # The commands out and the stream timer live on a second node spun by its own single-threaded
        # executor: rclpy's multi-threaded executor costs far more per callback, and a 125–500 Hz loop on it
        # both loads the CPU and delays the timer. The joint states come in on a third that nothing spins
        # (see the module docstring). The names are resolved by this node, so remappings given to the
        # process apply.
        self.io = helper_node(self, "io")
        self.state_node = helper_node(self, "state")
        self._take_lock = threading.Lock()
        self._states = self.state_node.create_subscription(
            JointState, self.resolve_topic_name(JOINT_STATES_TOPIC), lambda _msg: None, STATE_DEPTH
        )
        self._object_poses = self.state_node.create_subscription(
            PoseStamped, self.resolve_topic_name(OBJECT_POSE_TOPIC), lambda _msg: None, OBJECT_DEPTH
        )
        self.object_heights = ObjectHeights()
        self._closing = threading.Event()
        self._state_thread = threading.Thread(target=self._poll_states, name="driver_states", daemon=True)
        self._state_thread.start()
        self.stream_pub = self.io.create_publisher(Float64MultiArray, self.resolve_topic_name(STREAM_TOPIC), 10)
        self.trajectory_pub = self.io.create_publisher(JointTrajectory, self.resolve_topic_name(TRAJECTORY_TOPIC), 10)
        self._io_executor = SingleThreadedExecutor(context=self.context)
        self._io_executor.add_node(self.io)
        self._io_thread = threading.Thread(target=self._spin_io, name="driver_io", daemon=True)
        self._io_thread.start()
        self.create_service(Trigger, STOP_SERVICE, self.on_stop, callback_group=ReentrantCallbackGroup())
        self.server = StageServer(self, ExecutePick, ACTION, self.execute)
        self.get_logger().info(
            f"serving {self.resolve_action_name()} ({d.output_mode} mode by default, {d.control_rate:g} Hz)"
        )

    def _spin_io(self) -> None:
        with contextlib.suppress(ExternalShutdownException):  # the process is shutting down (SIGINT/SIGTERM)
            self._io_executor.spin()

    def destroy_node(self) -> None:
        self._closing.set()
        self._state_thread.join(timeout=5)
        self._io_executor.shutdown()
        self._io_thread.join(timeout=5)
        self.io.destroy_node()
        self.state_node.destroy_node()
        super().destroy_node()

    def resolve_action_name(self) -> str:
        return f"{self.get_namespace().rstrip('/')}/{self.get_name()}/{ACTION.removeprefix('~/')}"

    # --- robot state ------------------------------------------------------------------------------------

    def now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _poll_states(self) -> None:
        while not self._closing.wait(STATE_POLL if self._run is None else STATE_POLL_RUN):
            try:
                self.take_states()
                for msg, _info in take_queued(self._object_poses):
                    self.object_heights.add(stamp_ns(msg.header.stamp), msg.pose.position.z)
            except InvalidHandle:
                return  # destroyed while shutting down
            except Exception:
                if not self.context.ok():  # shutting down: no take once the context is gone
                    return
                raise

    def take_states(self) -> None:
        """Every queued joint state, oldest first, each received at the time DDS received it (the message
        info's system-clock stamp, moved onto the monotonic clock)."""
        offset = time.monotonic() - time.time_ns() * 1e-9
        with self._take_lock:  # one taker at a time keeps the states in their order
            for msg, info in take_queued(self._states):
                received_ns = info.get("received_timestamp") or 0
                if received_ns:
                    self.on_state(msg, min(received_ns * 1e-9 + offset, time.monotonic()), received_ns)
                else:
                    self.on_state(msg, time.monotonic(), self.now_ns())

    def on_state(self, msg: JointState, received: float, received_ns: int) -> None:
        """Keep the state (``received``: monotonic s; ``received_ns``: the same in ROS time, the stamp of a
        state without one) and hand it to the running pick's tracker."""
        state = state_from_msg(msg, received, received_ns)
        if state is None:
            return
        with self._state_lock:
            self._state = state
        run = self._run
        if run is not None and run.t0_ns:
            run.tracker.state(state.stamp_ns, state.q)

    def latest_state(self) -> RobotState | None:
        """The newest joint state, after taking what arrived since the last poll (a check just before the
        first command must see the arm as it is, not as it was up to a poll period ago)."""
        self.take_states()
        with self._state_lock:
            return self._state

    def state_age(self) -> float:
        """Seconds since the newest joint state arrived (inf without one)."""
        state = self.latest_state()
        return math.inf if state is None else time.monotonic() - state.received

    def wait_for_state(self, timeout: float) -> RobotState:
        """A fresh joint state, waiting up to ``timeout`` s for one: ROBOT_STATE_UNKNOWN when none ever
        arrived, ROBOT_STATE_STALE when the newest stays older than ``driver.stale_timeout``."""
        deadline = time.monotonic() + timeout
        while self.latest_state() is None or self.state_age() > self.params.driver.stale_timeout:
            if time.monotonic() >= deadline:
                if self.latest_state() is None:
                    raise PgError(
                        ErrorCode.ROBOT_STATE_UNKNOWN,
                        f"no joint state naming {', '.join(JOINT_NAMES)} arrived on {JOINT_STATES_TOPIC} within "
                        f"{timeout:g} s: is the robot (or sim_ur5) running?",
                    )
                break
            time.sleep(0.01)
        return self.fresh_state()

    def wait_for_controller(self, mode: str, timeout: float) -> None:
        """Wait up to ``timeout`` s until the mode's command topic has a subscriber (the controller), so the
        first command is not lost to discovery; CONTROLLER_INACTIVE when none appears."""
        pub = self.stream_pub if mode == "stream" else self.trajectory_pub
        topic = pub.topic_name  # as remapped
        deadline = time.monotonic() + timeout
        while pub.get_subscription_count() == 0:
            if time.monotonic() >= deadline:
                raise PgError(
                    ErrorCode.CONTROLLER_INACTIVE,
                    f"nothing subscribes to {topic} (waited {timeout:g} s): is its controller active? (the UR "
                    "driver loads forward_position_controller inactive)",
                )
            time.sleep(0.01)

    def fresh_state(self) -> RobotState:
        """The newest joint state, or ROBOT_STATE_STALE when it is older than ``driver.stale_timeout``."""
        state = self.latest_state()
        age = self.state_age()
        limit = self.params.driver.stale_timeout
        if state is None or age > limit:
            raise PgError(ErrorCode.ROBOT_STATE_STALE, f"the newest joint state is {age:.3f} s old (limit {limit:g} s)")
        return state

    # --- stop service -----------------------------------------------------------------------------------

    def on_stop(self, _request, response):
        run = self._run
        if run is None:
            response.success, response.message = False, "no pick is running"
            return response
        run.request_stop(ErrorCode.CANCELED, "stopped by a call of ~/stop")
        response.success, response.message = True, "stopping"
        return response

    # --- the goal ---------------------------------------------------------------------------------------

    def execute(self, goal, ctx: GoalContext):
        d = self.params.driver
        mode = goal.mode or d.output_mode
        if mode not in MODES:
            raise PgError(ErrorCode.BAD_PARAMETER, f"mode must be one of {MODES} or empty, got {goal.mode!r}")
        keyframes = keyframes_from_msg(goal.keyframes)
        state = self.wait_for_state(d.state_wait)
        self.wait_for_controller(mode, d.state_wait)
        speed = float(np.max(np.abs(state.qd)))
        if speed > d.start_velocity_tolerance:
            raise PgError(
                ErrorCode.START_STATE_MISMATCH,
                f"the robot is moving ({speed:.3f} rad/s, limit {d.start_velocity_tolerance:g} rad/s): the pick "
                "starts from rest",
            )
        plan = plan_pick(state.q, keyframes, d, robot=self.robot)
        self.check_limits(plan)
        state = self.fresh_state()
        gap = float(np.max(np.abs(state.q - plan.q[0])))
        if gap > d.start_tolerance:
            raise PgError(
                ErrorCode.START_STATE_MISMATCH,
                f"the robot moved {gap:.4f} rad away from where the plan begins (limit {d.start_tolerance:g} rad)",
            )
        run = PickRun(plan, mode)
        self._run = run
        try:
            return self.run_pick(run, ctx)
        finally:
            self._run = None

    def check_limits(self, plan: TimedTrajectory) -> None:
        low, high = plan.q < self.robot.lower, plan.q > self.robot.upper
        if np.any(low | high):
            k, j = np.argwhere(low | high)[0]
            raise PgError(
                ErrorCode.NO_TRAJECTORY,
                f"the pick takes {JOINT_NAMES[j]} to {plan.q[k, j]:.4f} rad at t = {plan.t[k]:.3f} s, outside its "
                f"limits [{self.robot.lower[j]:.4f}, {self.robot.upper[j]:.4f}] rad",
            )

    def run_pick(self, run: PickRun, ctx: GoalContext):
        d = self.params.driver
        if run.mode == "stream":
            self.start_stream(run)
        else:
            self.start_trajectory(run)
        period = 1.0 / d.feedback_rate
        next_feedback = 0.0
        while True:
            now = time.monotonic()
            if ctx.should_stop():
                run.request_stop(ErrorCode.CANCELED, "canceled by the client")
            if run.mode == "trajectory":
                if self.state_age() > d.stale_timeout:
                    run.request_stop(
                        ErrorCode.ROBOT_STATE_STALE,
                        f"joint states went stale ({self.state_age():.3f} s old, limit {d.stale_timeout:g} s)",
                    )
                if run.stop_code is not None and run.stop is None:
                    self.send_stop_trajectory(run, now)
                if now >= run.end:
                    break
            elif run.commands_done:
                break
            if not run.lift_end_ns and run.stop is None and self._past_lift(run, now):
                run.lift_end_ns = self.now_ns()
            if now >= next_feedback:
                self.feedback(run, ctx, now)
                next_feedback = now + period
            time.sleep(MONITOR_PERIOD)
        if run.timer is not None:
            self.io.destroy_timer(run.timer)
        return self.finish(run, ctx)

    def plan_sample_now(self, run: PickRun, now: float) -> int:
        """The plan's sample the arm is commanded to now (``now``: monotonic s)."""
        if run.mode == "stream":
            return run.plan_sample  # the last sample sent (the stream holds at rest points, so time is no index)
        return min(max(round((now - run.t0) * run.plan.rate), 0), len(run.plan.t) - 1)

    def _past_lift(self, run: PickRun, now: float) -> bool:
        """Whether the plan has gone past its lift (or, without a lift, reached its end)."""
        k = self.plan_sample_now(run, now)
        names = run.plan.phase_names
        if k >= len(run.plan.t) - 1 or "lift" not in names:
            return k >= len(run.plan.t) - 1
        return int(run.plan.phase[k]) > names.index("lift")

    def feedback(self, run: PickRun, ctx: GoalContext, now: float) -> None:
        if run.stop is not None:
            n = len(run.stop.t) - 1
            progress = 1.0 if n <= 0 else min(1.0, (now - run.stop_t0) / run.stop.duration)
            ctx.feedback(phase="stopping", progress=float(progress), elapsed=ctx.elapsed())
            return
        k = self.plan_sample_now(run, now)
        ctx.feedback(phase=run.plan.phase_of(k), progress=run.plan.progress(k), elapsed=ctx.elapsed())

    def finish(self, run: PickRun, ctx: GoalContext):
        """Wait for the arm to settle on the final position (not when the states are stale) and fill the result."""
        d = self.params.driver
        target = run.final.q[-1]
        gap = math.inf
        if run.stop_code != ErrorCode.ROBOT_STATE_STALE:
            deadline = time.monotonic() + d.settle_timeout
            while True:
                state = self.latest_state()
                if state is not None and state.stamp_ns >= run.end_ns and self.state_age() <= d.stale_timeout:
                    gap = float(np.max(np.abs(state.q - target)))
                    if gap <= d.goal_tolerance:
                        break
                if time.monotonic() >= deadline:
                    break
                time.sleep(MONITOR_PERIOD)
        result = ExecutePick.Result()
        result.max_tracking_error = run.tracker.max_error
        result.duration = time.monotonic() - run.t0
        self.object_result(run, result)
        ctx.feedback(
            phase="stopping" if run.stop is not None else run.plan.phase_names[-1], progress=1.0, elapsed=ctx.elapsed()
        )
        if run.stop_code is not None:
            result.success = False
            result.error = error_msg(run.stop_code, run.stop_message)
        elif gap > d.goal_tolerance:
            result.success = False
            result.error = error_msg(
                ErrorCode.PICK_NOT_SETTLED,
                f"the arm did not reach the end of the pick: {gap:.4f} rad away (tolerance {d.goal_tolerance:g} rad) "
                f"{d.settle_timeout:g} s after the plan ended",
            )
        else:
            result.success = True
            result.error = error_msg()
        self.get_logger().info(
            f"pick ({run.mode}) ended: {'success' if result.success else result.error.message}; max tracking error "
            f"{result.max_tracking_error:.4g} rad over {run.tracker.samples} states, {result.duration:.2f} s"
        )
        return result

    def object_result(self, run: PickRun, result) -> None:
        """Fill ``object_tracked`` and ``object_rise`` (m, from the start of the pick to the end of its lift)
        when the object's poses were heard during the pick, waiting up to :data:`OBJECT_WAIT` for the pose at
        the end of the lift (the simulated arm's twin may run behind the arm)."""
        end_ns = run.lift_end_ns or self.now_ns()
        deadline = time.monotonic() + OBJECT_WAIT
        while time.monotonic() < deadline:
            newest = self.object_heights.newest_stamp()
            if newest is None or newest >= end_ns or not self.object_heights.heard_between(run.t0_ns, end_ns):
                break
            time.sleep(MONITOR_PERIOD)
        rise = self.object_heights.rise(run.t0_ns, end_ns)
        result.object_tracked = rise is not None
        result.object_rise = float(rise) if rise is not None else 0.0

    # --- trajectory mode --------------------------------------------------------------------------------

    def start_trajectory(self, run: PickRun) -> None:
        lead_ns = round(TRAJECTORY_LEAD * 1e9)
        now, now_ns = time.monotonic(), self.now_ns()
        run.t0, run.t0_ns = now + TRAJECTORY_LEAD, now_ns + lead_ns
        run.end, run.end_ns = run.t0 + run.plan.duration, run.t0_ns + round(run.plan.duration * 1e9)
        run.tracker.trajectory(run.t0_ns, run.plan)
        self.trajectory_pub.publish(trajectory_msg(run.plan, point_indices(run.plan), stamp_ns=run.t0_ns))

    def send_stop_trajectory(self, run: PickRun, now: float) -> None:
        """Replace the running trajectory by a jerk-limited stop from the plan's sample one control period
        before now (at or before the arm's state at its controller's last cycle). The points keep the stop's
        timing (time_from_start = stop time − time since the stop's start); the controller blends from the
        arm's state at reception to the first point, ``STOP_BLEND`` s into the stop."""
        plan = run.plan
        k = min(max(math.floor((now - run.t0) * plan.rate) - 1, 0), len(plan.t) - 1)
        stop = stop_profile(plan.q[k], plan.qd[k], plan.qdd[k], self.limits, plan.rate, plan.joint_names)
        stop_t0 = run.t0 + k / plan.rate
        shift = max(now - stop_t0, 0.0)
        msg = trajectory_msg(stop, point_indices(stop, STOP_BLEND), shift=shift)
        if stop.duration - shift < STOP_BLEND:  # a short stop: one point, reached within the blend time
            msg.points = msg.points[-1:]
            msg.points[-1].time_from_start = _duration(STOP_BLEND)
        with run.lock:
            run.stop, run.stop_t0 = stop, stop_t0
            run.end = now + max(stop.duration - shift, STOP_BLEND)
            run.end_ns = self.now_ns() + round((run.end - now) * 1e9)
        run.tracker.trajectory(run.t0_ns + round(k / plan.rate * 1e9), stop)
        self.trajectory_pub.publish(msg)
        self.get_logger().warn(f"stopping ({run.stop_message}) in {stop.duration:.2f} s")

    # --- stream mode ------------------------------------------------------------------------------------

    def start_stream(self, run: PickRun) -> None:
        run.t0, run.t0_ns = time.monotonic(), self.now_ns()
        self.publish_position(run, run.plan.q[0])
        run.timer = self.io.create_timer(1.0 / run.plan.rate, lambda: self.on_stream_tick(run))

    def publish_position(self, run: PickRun, q: np.ndarray) -> None:
        run.tracker.position(self.now_ns(), q)
        self.stream_pub.publish(Float64MultiArray(data=q.tolist()))

    def on_stream_tick(self, run: PickRun) -> None:
        """Send the sample due now: the plan's, or once a stop was asked for, the stop's."""
        if run.commands_done:
            return
        d = self.params.driver
        now = time.monotonic()
        if run.stop is None and self.state_age() > d.stale_timeout:
            run.request_stop(
                ErrorCode.ROBOT_STATE_STALE,
                f"joint states went stale ({self.state_age():.3f} s old, limit {d.stale_timeout:g} s)",
            )
        plan = run.plan
        with run.lock:
            if run.stop is None and run.stop_code is not None:
                k = run.plan_sample  # the stop starts from the last position sent, with its velocity and acceleration
                run.stop = stop_profile(plan.q[k], plan.qd[k], plan.qdd[k], self.limits, plan.rate, plan.joint_names)
                run.stop_t0, run.stop_sample = (
                    now - 1.0 / plan.rate,
                    0,
                )  # sample 0 (= plan sample k) went out a tick ago
                self.get_logger().warn(f"stopping ({run.stop_message}) in {run.stop.duration:.2f} s")
            if run.stop is not None:
                run.stop_sample = min(run.stop_sample + 1, len(run.stop.t) - 1)
                q, run.commands_done = run.stop.q[run.stop_sample], run.stop_sample == len(run.stop.t) - 1
            elif self.holding(run, now):
                q = plan.q[run.plan_sample]
            else:
                run.plan_sample = min(run.plan_sample + 1, len(plan.t) - 1)
                q, run.commands_done = plan.q[run.plan_sample], run.plan_sample == len(plan.t) - 1
        self.publish_position(run, q)
        if run.commands_done:
            run.end_ns = self.now_ns()

    def holding(self, run: PickRun, now: float) -> bool:
        """Whether the stream waits at the rest point it last sent (a keyframe, or the end of a phase) for
        the arm to arrive within ``driver.goal_tolerance``: a servo that lags would otherwise round the corner
        there, e.g. start the lift before the insert reached the grasp. Longer than
        ``driver.settle_timeout`` stops the pick (PICK_NOT_SETTLED)."""
        plan, d = run.plan, self.params.driver
        if run.plan_sample == 0 or run.plan_sample >= len(plan.t) - 1 or run.plan_sample not in run.rest_points:
            return False
        state = self.latest_state()
        gap = math.inf if state is None else float(np.max(np.abs(state.q - plan.q[run.plan_sample])))
        if gap <= d.goal_tolerance:
            run.hold_since = None
            return False
        if run.hold_since is None:
            run.hold_since = now
        elif now - run.hold_since > d.settle_timeout:
            run.request_stop(
                ErrorCode.PICK_NOT_SETTLED,
                f"the arm did not reach the {plan.phase_of(run.plan_sample)} rest point at "
                f"t = {plan.t[run.plan_sample]:.3f} s within "
                f"{d.settle_timeout:g} s ({gap:.4f} rad away)",
            )
        return True


def main() -> int:
    return run_node(DriverNode)


if __name__ == "__main__":
    sys.exit(main())
