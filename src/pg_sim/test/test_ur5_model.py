"""The simulated UR5: follows trajectories and streamed positions within its limits, refuses what the UR
driver's trajectory controller refuses (with its messages) and what would break the limits."""

from __future__ import annotations

import numpy as np
import pytest

from pg_core.params import DriverParams, Params
from pg_core.robot import JOINT_NAMES, default_robot
from pg_pick.joint_trajectory import SplineTrajectory, TrajectoryPoint, validate_joint_trajectory
from pg_pick.timing import plan_pick
from pg_sim.ur5_model import SimulatedUR5

ROBOT = default_robot()
DRIVER = DriverParams()
GRASP = np.array(Params().scene.grasp_joints)
RATE = DRIVER.control_rate


def pick():
    offsets = np.array([[0.05, -0.05, 0.08, 0.3, -0.2, 0.6], [0.02, 0.0, 0.03, 0.1, 0.0, 0.2], np.zeros(6)])
    kf = GRASP + offsets
    start = kf[0] + [0.3, -0.2, 0.2, 0.4, 0.3, -0.3]
    return plan_pick(start, kf, DRIVER)


def sim(q0, **kw) -> SimulatedUR5:
    return SimulatedUR5.from_params(DRIVER, ROBOT, q0, **kw)


def points_of(traj, with_velocity=True, stride=1):
    ks = list(range(stride, len(traj.t), stride))
    if ks[-1] != len(traj.t) - 1:
        ks.append(len(traj.t) - 1)
    return [
        TrajectoryPoint(
            traj.q[k],
            traj.qd[k] if with_velocity else (),
            traj.qdd[k] if with_velocity else (),
            time_from_start=traj.t[k],
        )
        for k in ks
    ]


def run(robot: SimulatedUR5, seconds: float) -> None:
    for _ in range(round(seconds * RATE)):
        robot.step(1 / RATE)


@pytest.mark.parametrize("with_velocity", [True, False])
def test_a_trajectory_is_followed_to_its_last_point(with_velocity):
    traj = pick()
    robot = sim(traj.q[0])
    verdict = robot.command_trajectory(JOINT_NAMES, points_of(traj, with_velocity, stride=5))
    assert verdict, verdict.reason
    errors = []
    for k in range(1, len(traj.t)):
        robot.step(1 / RATE)
        errors.append(np.abs(robot.q - traj.q[k]).max())
    run(robot, 0.1)
    np.testing.assert_allclose(robot.q, traj.q[-1], atol=1e-9)
    assert robot.mode == "idle" and robot.trajectory_done
    # Quintic splines through every 5th sample reproduce the plan closely; linear ones less so.
    assert max(errors) < (1e-4 if with_velocity else 5e-3)


def test_joint_order_of_the_message_does_not_matter():
    traj = pick()
    order = [3, 0, 5, 1, 4, 2]
    names = [JOINT_NAMES[i] for i in order]
    points = [
        TrajectoryPoint(
            np.asarray(p.positions)[order], np.asarray(p.velocities)[order], time_from_start=p.time_from_start
        )
        for p in points_of(traj, stride=4)
    ]
    robot = sim(traj.q[0])
    assert robot.command_trajectory(names, points)
    run(robot, traj.duration + 0.1)
    np.testing.assert_allclose(robot.q, traj.q[-1], atol=1e-9)


def test_speed_scaling_slows_the_trajectory_down():
    traj = pick()
    robot = sim(traj.q[0])
    robot.speed_scaling = 0.5
    assert robot.command_trajectory(JOINT_NAMES, points_of(traj, stride=5))
    run(robot, traj.duration)
    assert not robot.trajectory_done  # half way in trajectory time
    run(robot, traj.duration + 0.1)
    np.testing.assert_allclose(robot.q, traj.q[-1], atol=1e-9)


@pytest.mark.parametrize(
    ("names", "times", "last_velocity", "message"),
    [
        (JOINT_NAMES[:5], [0.5, 1.0], 0.0, "Joints on incoming trajectory don't match the controller joints."),
        ((*JOINT_NAMES[:5], "gripper_joint"), [0.5, 1.0], 0.0, "Incoming joint gripper_joint doesn't match"),
        (JOINT_NAMES, [0.5, 0.5], 0.0, "Time between points 0 and 1 is not strictly increasing"),
        (JOINT_NAMES, [0.6, 0.5], 0.0, "is not strictly increasing, it is 0.600000 and 0.500000"),
        (JOINT_NAMES, [0.5, 1.0], 0.01, "Velocity of last trajectory point of joint shoulder_pan_joint is not zero"),
    ],
)
def test_invalid_trajectories_are_refused_with_the_controllers_reason(names, times, last_velocity, message):
    robot = sim(GRASP)
    n = len(names)
    points = [
        TrajectoryPoint(GRASP[:n] + 0.01, [0.0] * n, time_from_start=times[0]),
        TrajectoryPoint(GRASP[:n] + 0.02, [last_velocity] + [0.0] * (n - 1), time_from_start=times[1]),
    ]
    verdict = robot.command_trajectory(names, points)
    assert not verdict
    assert message in verdict.reason
    run(robot, 1.0)
    np.testing.assert_array_equal(robot.q, GRASP)  # nothing moved


def test_other_malformed_trajectories():
    assert validate_joint_trajectory(JOINT_NAMES, []) == "Empty trajectory received."
    assert "Empty joint names" in validate_joint_trajectory([], [TrajectoryPoint([])], allow_partial_joints_goal=True)
    bad_size = [TrajectoryPoint(GRASP[:5], time_from_start=1.0)]
    assert (
        validate_joint_trajectory(JOINT_NAMES, bad_size)
        == "Mismatch between joint_names size (6) and positions (5) at point #0."
    )
    effort = [TrajectoryPoint(GRASP, effort=[0.0] * 6, time_from_start=1.0)]
    assert "effort" in validate_joint_trajectory(JOINT_NAMES, effort)
    past = [TrajectoryPoint(GRASP, time_from_start=1.0)]
    assert "ends in the past" in validate_joint_trajectory(JOINT_NAMES, past, stamp=5.0, now=10.0)
    assert validate_joint_trajectory(JOINT_NAMES, past) == ""


def test_limit_violating_trajectories_are_refused():
    robot = sim(GRASP)
    beyond = GRASP.copy()
    beyond[2] = 3.5  # elbow limit ±π
    verdict = robot.command_trajectory(JOINT_NAMES, [TrajectoryPoint(beyond, time_from_start=5.0)])
    assert not verdict and "elbow_joint position 3.5000 rad is outside its limits" in verdict.reason
    too_fast = GRASP + np.array([0, 0, 0, 1.0, 0, 0])  # 1 rad in 0.1 s
    verdict = robot.command_trajectory(JOINT_NAMES, [TrajectoryPoint(too_fast, time_from_start=0.1)])
    assert not verdict and "wrist_1_joint at" in verdict.reason and "above its limit" in verdict.reason
    fast_point = [
        TrajectoryPoint(GRASP + 0.1, [4.0] * 6, time_from_start=1.0),
        TrajectoryPoint(GRASP, time_from_start=2.0),
    ]
    verdict = robot.command_trajectory(JOINT_NAMES, fast_point)
    assert not verdict and "velocity 4.000 rad/s exceeds" in verdict.reason
    jump = [TrajectoryPoint(GRASP + 0.2, time_from_start=0.0), TrajectoryPoint(GRASP + 0.3, time_from_start=1.0)]
    verdict = robot.command_trajectory(JOINT_NAMES, jump)
    assert not verdict and "due at time 0" in verdict.reason
    assert robot.mode == "idle"


def test_streamed_positions_are_followed_with_bounded_velocity():
    traj = pick()
    robot = sim(traj.q[0])
    peak, lag = 0.0, 0.0
    for k in range(1, len(traj.t)):
        verdict = robot.command_positions(traj.q[k])
        assert verdict, verdict.reason
        robot.step(1 / RATE)
        peak = max(peak, float(np.max(np.abs(robot.qd) / robot.velocity_limit)))
        lag = max(lag, float(np.max(np.abs(robot.q - traj.q[k]))))
    run(robot, 0.5)
    np.testing.assert_allclose(robot.q, traj.q[-1], atol=1e-6)
    np.testing.assert_allclose(robot.qd, 0.0, atol=1e-9)
    assert peak <= 1.0
    assert lag < 0.01


def test_a_still_target_is_reached_without_overshoot_within_the_limits():
    robot = sim(GRASP)
    target = GRASP + np.array([0.02, -0.02, 0.02, 0.02, 0.02, 0.02])
    assert robot.command_positions(target)
    qd = []
    for _ in range(int(RATE)):
        robot.step(1 / RATE)
        qd.append(robot.qd.copy())
    qd = np.array(qd)
    np.testing.assert_allclose(robot.q, target, atol=1e-9)
    assert np.all(np.abs(np.diff(qd, axis=0)) * RATE <= robot.acceleration_limit * (1 + 1e-9))
    assert np.all(qd * np.sign(target - GRASP) >= -1e-12)  # never moves backwards: no overshoot


def test_streamed_commands_that_break_the_limits_are_refused():
    robot = sim(GRASP)
    assert "does not match number of interfaces" in robot.command_positions(GRASP[:5]).reason
    far = GRASP.copy()
    far[0] += 0.5  # 0.5 rad in one 8 ms period: 62.5 rad/s
    verdict = robot.command_positions(far)
    assert not verdict and "shoulder_pan_joint would move at 62.500 rad/s" in verdict.reason
    outside = GRASP.copy()
    outside[2] = -3.2
    assert "outside its limits" in robot.command_positions(outside).reason
    assert "non-finite" in robot.command_positions([np.nan] * 6).reason
    run(robot, 0.2)
    np.testing.assert_array_equal(robot.q, GRASP)


def test_hold_brakes_within_the_acceleration_limit():
    traj = pick()
    robot = sim(traj.q[0])
    assert robot.command_trajectory(JOINT_NAMES, points_of(traj))
    run(robot, traj.durations[0] / 2)  # mid-approach, moving
    assert np.abs(robot.qd).max() > 0.3
    robot.hold()
    qd = [robot.qd.copy()]
    for _ in range(int(RATE)):
        robot.step(1 / RATE)
        qd.append(robot.qd.copy())
    assert np.abs(qd[-1]).max() < 1e-9
    assert np.all(np.abs(np.diff(np.array(qd), axis=0)) * RATE <= robot.acceleration_limit * (1 + 1e-9))


def test_latency_and_noise_of_the_reported_state():
    traj = pick()
    truth = sim(traj.q[0])
    late = sim(traj.q[0], latency=0.04)
    noisy = [sim(traj.q[0], noise=0.01, seed=3) for _ in range(2)]
    history, reported, diffs = [], [], []
    for k in range(1, len(traj.t)):
        for r in (truth, late, *noisy):
            assert r.command_positions(traj.q[k])
            r.step(1 / RATE)
        history.append(truth.q.copy())
        reported.append(late.joint_state().position)
        a, b = noisy[0].joint_state(), noisy[1].joint_state()
        np.testing.assert_array_equal(a.position, b.position)  # same seed, same noise
        diffs.append(a.position - noisy[0].q)
    lag = round(0.04 * RATE)
    np.testing.assert_allclose(np.array(reported[lag:]), np.array(history[:-lag]), atol=1e-12)
    assert np.std(diffs) == pytest.approx(0.01, rel=0.1)
    state = late.joint_state()
    assert state.name == JOINT_NAMES and state.stamp == pytest.approx(late.time)


def test_spline_interpolation_matches_the_controllers_polynomials():
    p0, p1 = np.zeros((1,)), np.ones((1,))
    z = np.zeros(1)
    linear = SplineTrajectory(np.array([0.0, 1.0]), np.array([p0, p1]), [None, None], [None, None])
    cubic = SplineTrajectory(np.array([0.0, 1.0]), np.array([p0, p1]), [z, z], [None, None])
    quintic = SplineTrajectory(np.array([0.0, 1.0]), np.array([p0, p1]), [z, z], [z, z])
    for spline, q_mid, v_mid in ((linear, 0.5, 1.0), (cubic, 0.5, 1.5), (quintic, 0.5, 1.875)):
        q, v, _ = spline.sample(np.array([0.5]))
        assert q[0, 0] == pytest.approx(q_mid) and v[0, 0] == pytest.approx(v_mid)
    q, v, a = quintic.sample(np.array([0.25, 2.0]))
    assert q[0, 0] == pytest.approx(10 * 0.25**3 - 15 * 0.25**4 + 6 * 0.25**5)  # smoothstep
    assert q[1, 0] == 1.0 and v[1, 0] == 0.0 and a[1, 0] == 0.0  # after the end: the last point at rest
