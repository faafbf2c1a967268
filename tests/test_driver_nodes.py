"""The driver node against the simulated UR5, each in its own process over DDS: both output modes run a pick
through the keyframes, the stream's period jitter is measured, and every refusal and stop (unknown, stale or
moving robot state, cancel, ~/stop) ends the goal with its code, leaves the arm at rest within its limits and
the node ready for the next goal."""

from __future__ import annotations

import os
import signal
import threading
import time
from contextlib import contextmanager

import numpy as np
import pytest
import rosproc
from geometry_msgs.msg import PoseStamped
from records import object_away_record
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, String
from std_srvs.srv import Trigger

from pg_core.errors import ErrorCode
from pg_core.params import DriverParams, Params
from pg_core.robot import JOINT_NAMES, default_robot
from pg_msgs.action import ExecutePick
from pg_msgs.srv import LoadScene
from pg_ros.action_client import LockedActionClient
from pg_ros.convert import keyframes_msg

# These measure real-time behaviour across processes (stream periods, stops, closest approach) on a
# 2-core machine; a scheduling hiccup of the OS can spoil one run, so each gets up to two reruns
# (pytest-rerunfailures) — a test that fails three times in a row is a real failure.
pytestmark = [pytest.mark.ros, pytest.mark.flaky(reruns=2, reruns_delay=1)]

RATE = 125.0
STALE = 0.5  # s: stale timeout here (0.1 s is the product default; this shared machine has hiccups of ~0.25 s)
LIFT = 0.03  # m: a short lift keeps each pick a few seconds
SIM_ACCELERATION = DriverParams().sim_max_acceleration
ROBOT = default_robot()
HOME = np.array(DriverParams().sim_initial_joints)
GRASP = np.array(Params().scene.grasp_joints)
# Approach from HOME (about 0.4 rad), two insert segments, the grasp last.
KEYFRAMES = GRASP + np.array([[0.05, -0.05, 0.08, 0.3, -0.2, 0.6], [0.02, 0.0, 0.03, 0.1, 0.0, 0.2], np.zeros(6)])
# rad: how close the measured states must come to the grasp keyframe. A trajectory is followed exactly; a
# streamed servo that lags a few samples (its process scheduled late on this shared machine) rounds the
# corner at the keyframe by up to a·(k·period)²/2, so the stream gets the driver's goal tolerance.
TOLERANCE = {"trajectory": 1e-4, "stream": DriverParams().goal_tolerance}
STATUS_SUCCEEDED, STATUS_CANCELED, STATUS_ABORTED = 4, 5, 6


def common_args(*extra: str) -> list[str]:
    return ["--ros-args", "-p", f"driver.control_rate:={RATE}", *extra]


class Rig:
    """The driver process, the sim process (restartable) and a client node recording what crosses the graph."""

    def __init__(self, tmp) -> None:
        self.tmp = tmp
        self.sim = None
        self.driver = rosproc.start(
            [
                str(rosproc.node_executable("pg_pick", "driver_node")),
                *common_args(
                    "-p",
                    f"driver.stale_timeout:={STALE}",
                    "-p",
                    "driver.state_wait:=3.0",
                    "-p",
                    f"driver.lift_height:={LIFT}",
                ),
            ],
            tmp / "driver.log",
        )
        self.lock = threading.Lock()
        self.states: list[tuple[int, np.ndarray, np.ndarray]] = []  # (stamp ns, q, qd) of /joint_states
        self.commands: list[tuple[int, int]] = []  # (source, received) ns of each streamed command
        self.refusals: list[str] = []
        self.object_poses: list[tuple[int, float]] = []  # (stamp ns, z m) of /pg/object_pose

    def attach(self, node) -> None:
        self.node = node
        node.create_subscription(JointState, "/joint_states", self._on_state, 200)
        node.create_subscription(
            Float64MultiArray,
            "/forward_position_controller/commands",
            lambda data, info: self._append(self.commands, (info["source_timestamp"], info["received_timestamp"])),
            1000,
            raw=True,
        )
        node.create_subscription(String, "/sim_ur5/refusals", lambda m: self._append(self.refusals, m.data), 50)
        node.create_subscription(
            PoseStamped,
            "/pg/object_pose",
            lambda m: self._append(
                self.object_poses, (m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m.pose.position.z)
            ),
            100,
        )
        self.load_scene = node.create_client(LoadScene, "/sim_ur5/load_scene")
        self.client = LockedActionClient(node, ExecutePick, "/driver/execute_pick")
        self.stop_client = node.create_client(Trigger, "/driver/stop")
        self.stream_pub = node.create_publisher(Float64MultiArray, "/forward_position_controller/commands", 10)
        assert self.client.wait_for_server(timeout_sec=30), rosproc.log_text(self.driver)

    def _append(self, where: list, item) -> None:
        with self.lock:
            where.append(item)

    def _on_state(self, msg: JointState) -> None:
        idx = [list(msg.name).index(n) for n in JOINT_NAMES]
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        self._append(self.states, (stamp, np.array(msg.position)[idx], np.array(msg.velocity)[idx]))

    # --- the sim ------------------------------------------------------------------------------------------

    def start_sim(self, *extra: str) -> None:
        self.stop_sim()
        self.sim_starts = getattr(self, "sim_starts", 0) + 1
        self.sim = rosproc.start(
            [str(rosproc.node_executable("pg_sim", "sim_ur5_node")), *common_args(*extra)],
            self.tmp / f"sim_{self.sim_starts}.log",
        )
        self.wait_for_states()

    def stop_sim(self) -> None:
        if self.sim is not None:
            rosproc.stop(self.sim)
            self.sim = None

    def wait_for_states(self, timeout: float = 30.0) -> None:
        n = len(self.states)
        deadline = time.monotonic() + timeout
        while len(self.states) < n + 20:
            assert time.monotonic() < deadline, "no joint states from sim_ur5:\n" + rosproc.log_text(self.sim)
            time.sleep(0.02)

    def wait_still(self, timeout: float = 3.0) -> np.ndarray:
        """Wait until the reported velocities are ~0; return the position."""
        deadline = time.monotonic() + timeout
        while True:
            with self.lock:
                recent = self.states[-5:]
            if len(recent) == 5 and max(np.abs(s[2]).max() for s in recent) < 1e-6:
                return recent[-1][1]
            assert time.monotonic() < deadline, f"the arm did not come to rest: {recent[-1][2] if recent else None}"
            time.sleep(0.02)

    # --- goals --------------------------------------------------------------------------------------------

    def send(self, mode: str, keyframes: np.ndarray = KEYFRAMES, during=None, timeout: float = 30.0):
        """Run a goal; ``during(feedback_list)`` is called every 10 ms while it runs (to cancel, stop, …).
        Returns (status, result, feedback list of (monotonic time, phase, progress), states during the goal)."""
        feedback: list[tuple[float, str, float]] = []
        goal = ExecutePick.Goal(keyframes=keyframes_msg(keyframes), mode=mode)
        first_state = len(self.states)
        handle = self.client.send_goal_answered(
            goal, feedback_callback=lambda f: feedback.append((time.monotonic(), f.feedback.phase, f.feedback.progress))
        )
        assert handle.accepted
        future = handle.get_result_async()
        deadline = time.monotonic() + timeout
        while not future.done():
            assert time.monotonic() < deadline, "the goal did not end:\n" + rosproc.log_text(self.driver)[-3000:]
            if during is not None:
                during(handle, feedback)
            time.sleep(0.01)
        response = future.result()
        with self.lock:
            states = self.states[first_state:]
        return response.status, response.result, feedback, states

    def assert_serves_next_goal(self) -> None:
        """A short pick near wherever the arm is now succeeds."""
        q = self.wait_still()
        kf = q + np.array([[0.0, 0.0, 0.0, 0.1, 0.0, 0.2], [0.0, 0.0, 0.0, 0.15, 0.0, 0.25]])
        status, result, _, _ = self.send("trajectory", kf)
        assert status == STATUS_SUCCEEDED and result.success, result.error.message

    def close(self) -> None:
        self.stop_sim()
        assert self.driver.poll() is None, "the driver died:\n" + rosproc.log_text(self.driver)
        rosproc.stop(self.driver)


@pytest.fixture(scope="module")
def rig(tmp_path_factory):
    rosproc.isolate_domain()
    rig = Rig(tmp_path_factory.mktemp("driver"))
    try:
        with rosproc.client_node("driver_test") as node:
            rig.attach(node)
            rig.start_sim()
            rig.assert_serves_next_goal()  # the driver has found the sim
            yield rig
    finally:
        rig.close()


def check_within_limits(states) -> None:
    """Every recorded state inside the position limits and at most the velocity limit (+2 %, the sim's
    tolerance), and the velocity changes within the arm's acceleration limit."""
    states = sorted(states, key=lambda s: s[0])
    q = np.array([s[1] for s in states])
    qd = np.array([s[2] for s in states])
    t = np.array([s[0] for s in states]) * 1e-9
    assert np.all(q >= ROBOT.lower - 1e-9) and np.all(q <= ROBOT.upper + 1e-9)
    assert np.max(np.abs(qd) / ROBOT.velocity_limit) <= 1.02
    dt = np.diff(t)
    ok = dt > 0.5 / RATE  # states at least half a period apart (stamps of the sim's ticks)
    acc = np.abs(np.diff(qd, axis=0)) / np.where(ok, dt, np.inf)[:, None]
    i = int(np.argmax(acc.max(axis=1)))
    assert acc[i].max() <= 1.05 * SIM_ACCELERATION, (
        f"acceleration {acc[i].max():.2f} rad/s² between states {i} and {i + 1} of {len(t)}: dt {dt[i]:.4f} s, "
        f"velocities {qd[i].round(3)} → {qd[i + 1].round(3)}"
    )


def closest_approach(states, target: np.ndarray) -> float:
    return float(min(np.abs(s[1] - target).max() for s in states))


def percentiles_ms(ns: np.ndarray) -> tuple[float, float]:
    periods = np.diff(np.asarray(ns, dtype=np.int64)) * 1e-6
    return float(np.percentile(periods, 50)), float(np.percentile(periods, 99))


def check_feedback(feedback, duration: float) -> None:
    """Feedback at ≥ 1 Hz, the phases in order."""
    times = [f[0] for f in feedback]
    assert len(times) >= max(2, int(duration)), f"{len(times)} feedback messages in {duration:.2f} s"
    assert max(np.diff(times)) < 1.0
    order = ["approach", "insert", "lift", "retreat"]
    seen = [p for _, p, _ in feedback if p in order]
    assert [order.index(p) for p in seen] == sorted(order.index(p) for p in seen)
    assert set(seen) == set(order)


@pytest.mark.parametrize("mode", ["trajectory", "stream"])
def test_a_pick_runs_through_the_keyframes(rig, mode):
    n_cmd, n_ref = len(rig.commands), len(rig.refusals)
    start = rig.wait_still()
    status, result, feedback, states = rig.send(mode)
    assert status == STATUS_SUCCEEDED and result.success, result.error.message
    assert result.error.code == ErrorCode.OK
    gap = closest_approach(states, KEYFRAMES[-1])
    print(
        f"\n{mode}: {result.duration:.2f} s, max tracking error {result.max_tracking_error:.4g} rad, "
        f"closest approach to the grasp keyframe {gap:.2e} rad"
    )
    assert gap < TOLERANCE[mode]
    for kf in KEYFRAMES[:-1]:
        assert closest_approach(states, kf) < TOLERANCE[mode]
    end = rig.wait_still()
    np.testing.assert_allclose(end, start, atol=DriverParams().goal_tolerance)  # the retreat backs up to the start
    check_within_limits(states)
    check_feedback(feedback, result.duration)
    assert rig.refusals[n_ref:] == []
    if mode == "trajectory":
        assert result.max_tracking_error < 1e-3
        assert len(rig.commands) == n_cmd  # nothing streamed
        return
    # Stream: the period of the commands, at the driver (source stamps) and at the receiving process.
    cmds = np.array(rig.commands[n_cmd:])
    assert len(cmds) > result.duration * RATE * 0.5
    sent50, sent99 = percentiles_ms(cmds[:, 0])
    recv50, recv99 = percentiles_ms(cmds[:, 1])
    period = 1e3 / RATE
    print(
        f"stream at {RATE:g} Hz ({period:.1f} ms): sent p50 {sent50:.2f} p99 {sent99:.2f} ms, "
        f"received p50 {recv50:.2f} p99 {recv99:.2f} ms, {len(cmds)} commands"
    )
    assert abs(sent50 - period) < 0.25 * period
    # Loose: on this shared 2-core machine the processes are sometimes not scheduled for tens of ms.
    assert recv99 < 5 * period
    # Against the newest command, a servo scheduled a few periods late is a few samples behind (~0.025 rad
    # each at full speed); a wrong joint order or sample would be off by tenths of a radian or more.
    assert result.max_tracking_error < 0.25


@contextmanager
def other_driver(rig: Rig, name: str, *args: str, listens: bool = True):
    """A second driver process named ``name`` (with extra ROS arguments); yields a goal sender for it once
    it is served and (``listens``) subscribed to ``/joint_states``: a fresh process on a busy machine can take
    longer than a short ``driver.state_wait`` to discover the sim."""
    listeners = rig.node.count_subscribers("/joint_states")
    proc = rosproc.start(
        [str(rosproc.node_executable("pg_pick", "driver_node")), *common_args("-r", f"__node:={name}", *args)],
        rig.tmp / f"{name}.log",
    )
    client = LockedActionClient(rig.node, ExecutePick, f"/{name}/execute_pick")
    try:
        assert client.wait_for_server(timeout_sec=30), rosproc.log_text(proc)
        if listens:  # its state subscription discovered (here, so most likely by the sim as well)
            deadline = time.monotonic() + 10
            while rig.node.count_subscribers("/joint_states") < listeners + 1:
                assert time.monotonic() < deadline, "the new driver never subscribed to /joint_states"
                time.sleep(0.05)

        def send(mode: str = "trajectory"):
            goal = ExecutePick.Goal(keyframes=keyframes_msg(KEYFRAMES), mode=mode)
            handle = client.send_goal_answered(goal)
            return rosproc.wait_future(handle.get_result_async(), 20, "result")

        yield send
    finally:
        client.destroy()
        rosproc.stop(proc)


def test_unknown_robot_state_is_refused(rig):
    rig.stop_sim()
    time.sleep(STALE + 0.1)
    try:
        status, result, _, _ = rig.send("trajectory")
        assert status == STATUS_ABORTED and result.error.code == ErrorCode.ROBOT_STATE_STALE
        # A driver that never saw the robot: a fresh process with the joint states remapped away.
        with other_driver(
            rig, "lonely", "-p", "driver.state_wait:=0.5", "-r", "/joint_states:=/nobody", listens=False
        ) as send:
            response = send()
            assert response.result.error.code == ErrorCode.ROBOT_STATE_UNKNOWN, response.result.error.message
            assert "/joint_states" in response.result.error.message
    finally:
        rig.start_sim()
    # Fresh states but no controller on the stream topic (the UR driver loads it inactive): refused too.
    remap = "/forward_position_controller/commands:=/inactive_controller/commands"
    # As long a wait as the rig's driver has: a new reader reached the sim's states after up to 2.7 s here.
    with other_driver(rig, "no_controller", "-p", "driver.state_wait:=3.0", "-r", remap) as send:
        response = send("stream")
        assert response.result.error.code == ErrorCode.CONTROLLER_INACTIVE, response.result.error.message
        assert "/inactive_controller/commands" in response.result.error.message
    rig.assert_serves_next_goal()


def ramp(rig: Rig, speed: float, seconds: float, moving: threading.Event) -> None:
    """Someone else streams wrist 3 from where it is at ``speed`` rad/s for ``seconds``."""
    q0 = rig.wait_still()
    for k in range(1, int(seconds * RATE)):
        q = q0.copy()
        q[5] += speed * k / RATE
        rig.stream_pub.publish(Float64MultiArray(data=q.tolist()))
        if k == int(0.3 * RATE):
            moving.set()
        time.sleep(1.0 / RATE)


LATENCY, NOISE = 2.0 / RATE, 5e-4  # s, rad: a sim whose states lag two periods and carry noise


@pytest.mark.parametrize("mode", ["trajectory", "stream"])
def test_a_sim_with_latency_and_noise_is_still_picked_through(rig, mode):
    """The sim's states lag the arm by ``LATENCY`` and carry Gaussian noise of ``NOISE`` rad: the pick still
    ends within the goal tolerance; the tracking error shows the lag; the states show the noise."""
    n_ref = len(rig.refusals)
    try:
        rig.start_sim("-p", f"driver.sim_latency:={LATENCY}", "-p", f"driver.sim_noise:={NOISE}")
        n = len(rig.states)  # from here on, only this sim's states (at rest: its velocities carry no noise)
        rig.wait_for_states()
        with rig.lock:
            q = np.array([s[1] for s in rig.states[n:]])
        assert 0.5 * NOISE < (q - q.mean(axis=0)).std() < 2.0 * NOISE  # at rest, what varies is the noise
        status, result, _, states = rig.send(mode)
        assert status == STATUS_SUCCEEDED and result.success, result.error.message
        # At full speed (~1 rad/s here) a lag of two periods is ~0.016 rad; the noise alone stays ~4σ.
        assert 4 * NOISE < result.max_tracking_error < 0.1
        assert closest_approach(states, KEYFRAMES[-1]) < DriverParams().goal_tolerance + 4 * NOISE
        assert rig.refusals[n_ref:] == []
    finally:
        rig.start_sim()
    rig.assert_serves_next_goal()


@pytest.mark.parametrize("case", ["moving at the goal", "moved while planning"])
def test_a_robot_that_moves_is_refused_with_start_state_mismatch(rig, case):
    """The plan begins at the measured position at rest: a robot moving when the goal arrives is refused;
    so is one that (with the speed check relaxed) moved away from the plan's start while it was planned."""
    n_ref = len(rig.refusals)
    moving = threading.Event()
    speed = 0.3 if case == "moving at the goal" else 1.0
    thread = threading.Thread(target=ramp, args=(rig, speed, 1.6, moving))
    thread.start()
    try:
        assert moving.wait(5)
        if case == "moving at the goal":
            status, result, _, _ = rig.send("stream")
            assert status == STATUS_ABORTED
            needle = "moving"
        else:
            # A tight start tolerance: at 1 rad/s the arm leaves it within 2 ms of planning (which takes ~12 ms).
            relaxed = ("-p", "driver.start_velocity_tolerance:=10.0", "-p", "driver.start_tolerance:=0.002")
            with other_driver(rig, "tolerant", *relaxed) as send:
                moving.clear()
                thread.join()  # a fresh ramp, so that the goal arrives while the arm moves
                thread = threading.Thread(target=ramp, args=(rig, speed, 1.6, moving))
                thread.start()
                assert moving.wait(5)
                result = send("stream").result
            needle = "away from where the plan begins"
    finally:
        thread.join()
    assert result.error.code == ErrorCode.START_STATE_MISMATCH, result.error.message
    assert needle in result.error.message
    assert rig.refusals[n_ref:] == []
    rig.assert_serves_next_goal()


def test_stale_joint_states_stop_the_stream(rig):
    """The sim is frozen (SIGSTOP) 0.8 s into a streamed pick: the driver notices within the stale timeout,
    ends the goal with ROBOT_STATE_STALE and stops streaming; resumed, the arm comes to rest within its
    limits, short of the end of the pick."""
    start = rig.wait_still()
    n_cmd = len(rig.commands)
    frozen = {}

    def freeze(handle, feedback):
        if not frozen and feedback and feedback[0][0] + 0.8 < time.monotonic():
            os.kill(rig.sim.pid, signal.SIGSTOP)
            frozen["at"], frozen["index"] = time.time_ns(), len(rig.states)

    try:
        status, result, _, _ = rig.send("stream", during=freeze)
    finally:
        if rig.sim is not None:
            os.kill(rig.sim.pid, signal.SIGCONT)
    assert frozen, "the pick ended before the sim could be frozen"
    assert status == STATUS_ABORTED and result.error.code == ErrorCode.ROBOT_STATE_STALE, result.error.message
    time.sleep(0.3)
    last_sent = max(c[0] for c in rig.commands[n_cmd:])
    # Streaming ends after the stale timeout and a jerk-limited stop (at most ~0.7 s from full speed).
    assert (last_sent - frozen["at"]) * 1e-9 < STALE + 1.0
    end = rig.wait_still()
    check_within_limits(rig.states[frozen["index"] :])
    assert np.abs(end - start).max() > 0.05  # stopped on the way, not back at the start
    rig.assert_serves_next_goal()


def test_stale_joint_states_stop_a_trajectory(rig):
    """The joint states stop arriving (their topic is relayed, and the relay stops) while the arm keeps
    following its trajectory: the driver replaces it by a jerk-limited stop and ends with ROBOT_STATE_STALE;
    the arm, observed on its own topic, stops within its limits before the end of the pick."""
    true_states: list = []
    relay_on = threading.Event()
    relay_on.set()
    relay = rig.node.create_publisher(JointState, "/joint_states", 50)

    def on_true(msg):
        idx = [list(msg.name).index(n) for n in JOINT_NAMES]
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        true_states.append((stamp, np.array(msg.position)[idx], np.array(msg.velocity)[idx]))
        if relay_on.is_set():
            relay.publish(msg)

    sub = rig.node.create_subscription(JointState, "/sim_ur5/joint_states", on_true, 200)
    try:
        rig.start_sim("-r", "/joint_states:=/sim_ur5/joint_states")
        cut = {}

        def cut_relay(handle, feedback):
            if not cut and feedback and feedback[0][0] + 0.8 < time.monotonic():
                relay_on.clear()
                cut["at"] = len(true_states)

        status, result, _, _ = rig.send("trajectory", during=cut_relay)
        assert cut, "the pick ended before the relay was cut"
        assert status == STATUS_ABORTED and result.error.code == ErrorCode.ROBOT_STATE_STALE, result.error.message
        # Half a second of the arm's own states after the goal ended (by their stamps: this process may
        # take them in late).
        until, deadline = time.time_ns() + 500_000_000, time.monotonic() + 10
        while not true_states or true_states[-1][0] < until:
            assert time.monotonic() < deadline, "the sim's states stopped arriving"
            time.sleep(0.02)
        after = true_states[cut["at"] :]
        np.save(
            rig.tmp / "true_states.npy", np.array([np.concatenate([[s[0] * 1e-9], s[1], s[2]]) for s in true_states])
        )
        assert np.abs(after[-1][2]).max() < 1e-6  # at rest
        check_within_limits(true_states)
        assert closest_approach(after, KEYFRAMES[-1]) > 0.05  # never reached the grasp
    finally:
        rig.node.destroy_subscription(sub)
        rig.node.destroy_publisher(relay)
        rig.start_sim()
    rig.assert_serves_next_goal()


@pytest.mark.parametrize(("mode", "how"), [("trajectory", "cancel"), ("stream", "cancel"), ("stream", "stop")])
def test_cancel_and_stop_bring_the_arm_to_rest_within_its_limits(rig, mode, how):
    n_ref = len(rig.refusals)
    asked = {}

    def interrupt(handle, feedback):
        if not asked and any(p == "insert" for _, p, _ in feedback):
            asked["at"] = time.monotonic()
            if how == "cancel":
                handle.cancel_goal_async()
            else:
                asked["future"] = rig.stop_client.call_async(Trigger.Request())

    status, result, feedback, states = rig.send(mode, during=interrupt)
    assert asked, "the pick ended before it could be interrupted"
    assert result.error.code == ErrorCode.CANCELED, result.error.message
    assert status == (STATUS_CANCELED if how == "cancel" else STATUS_ABORTED)
    if how == "stop":
        assert asked["future"].result().success
        assert "~/stop" in result.error.message
    assert any(p == "stopping" for _, p, _ in feedback)
    ended = time.monotonic() - asked["at"]
    assert ended < 1.5, f"the goal ended {ended:.2f} s after the {how}"
    rig.wait_still()
    check_within_limits(states + rig.states[-10:])
    assert closest_approach(states, KEYFRAMES[-1]) > 0.01  # it stopped during the insert
    assert rig.refusals[n_ref:] == []
    rig.assert_serves_next_goal()


def load_scene(rig: Rig, folder: str) -> LoadScene.Response:
    assert rig.load_scene.wait_for_service(timeout_sec=10)
    return rosproc.wait_future(rig.load_scene.call_async(LoadScene.Request(record_dir=folder)), 60, "load_scene")


def test_the_sim_carries_a_loaded_object_and_the_pick_result_says_how_far_it_rose(rig, tmp_path):
    """An object loaded behind the robot, where the pick does not go: its pose comes at about 50 Hz with the
    arm's stamps, the pick says it was tracked and did not rise; unloaded, no pose comes. A folder that is no
    record is refused with its reason and the sim serves on."""
    refused = load_scene(rig, str(tmp_path / "nothing-here"))
    assert not refused.success and "design.json" in refused.message
    object_away_record(tmp_path / "record")
    loaded = load_scene(rig, str(tmp_path / "record"))
    assert loaded.success, loaded.message
    deadline = time.monotonic() + 5.0
    while len(rig.object_poses) < 40 and time.monotonic() < deadline:
        time.sleep(0.05)
    with rig.lock:
        heard = list(rig.object_poses)
    assert len(heard) >= 40, f"{len(heard)} object poses in 5 s"
    stamps = [stamp for stamp, _ in heard[-30:]]
    spacing = (stamps[-1] - stamps[0]) / (len(stamps) - 1) * 1e-9  # the rate; single gaps are whole ticks apart
    assert spacing == pytest.approx(1 / 50, rel=0.2), f"poses {spacing:.4f} s of the arm's time apart"
    assert abs(heard[-1][1]) < 0.002, "the cube does not rest on the floor"  # its frame is its bottom centre
    with rig.lock:
        state_stamps = [s[0] for s in rig.states[-200:]]
    assert min(abs(heard[-1][0] - stamp) for stamp in state_stamps) < 50_000_000, "not stamped as the arm's states"
    status, result, _, _ = rig.send("trajectory")
    assert status == STATUS_SUCCEEDED and result.success, result.error.message
    assert result.object_tracked and abs(result.object_rise) < 0.001, result
    assert load_scene(rig, "").success
    time.sleep(0.3)
    with rig.lock:
        count = len(rig.object_poses)
    time.sleep(0.5)
    assert len(rig.object_poses) == count, "poses still come after the object was unloaded"
    status, result, _, _ = rig.send("trajectory")
    assert status == STATUS_SUCCEEDED and not result.object_tracked
