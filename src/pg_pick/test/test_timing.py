"""Timing of the pick: the insert stays on its joint-space lines, every sample respects the limits, and the
durations are those of the time-optimal (bang-bang, jerk-limited) profile of the slowest joint."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pg_core.errors import PgError
from pg_core.params import DriverParams, Params
from pg_pick.timing import Limits, plan_pick, read_trajectory_csv, stop_profile, time_pick, write_trajectory_csv

GRASP = np.array(Params().scene.grasp_joints)
LIMITS = Limits(np.full(6, math.pi), np.full(6, 5.0), np.full(6, 50.0))


def keyframes(seed: int, n: int = 4) -> np.ndarray:
    """n keyframes ending at the default grasp, spread within the paper's keyframe bounds."""
    rng = np.random.default_rng(seed)
    bounds = np.deg2rad(Params().traj.keyframe_bounds_deg)
    kf = GRASP + rng.uniform(-1, 1, (n, 6)) * bounds
    kf[-1] = GRASP
    return kf


def start_state(seed: int) -> np.ndarray:
    return keyframes(seed)[0] + np.random.default_rng(seed + 100).uniform(-0.4, 0.4, 6)


def min_time_1dof(distance: float, v: float, a: float, j: float) -> float:
    """Time-optimal rest-to-rest time over ``distance`` with velocity, acceleration and jerk limits
    (the bang-bang profile: jerk ±j, acceleration saturating at a, velocity at v)."""
    d = abs(distance)
    if d == 0.0:
        return 0.0

    def t_acc(vp: float) -> float:  # time to reach vp from rest (and back), symmetric profile
        return vp / a + a / j if vp >= a * a / j else 2.0 * math.sqrt(vp / j)

    if v * t_acc(v) <= d:  # cruises at v
        return 2.0 * t_acc(v) + (d - v * t_acc(v)) / v
    lo, hi = 0.0, v  # peak velocity: d = vp · t_acc(vp), monotone in vp
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if mid * t_acc(mid) < d else (lo, mid)
    return 2.0 * t_acc(0.5 * (lo + hi))


def deviation_from_line(q: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """Max over samples and joints of the distance to the segment a→b's line (projection on it)."""
    d = b - a
    u = (q - a) @ d / (d @ d)
    return float(np.max(np.abs(q - (a + np.outer(u, d)))))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_insert_stays_on_the_joint_space_lines(seed):
    kf = keyframes(seed)
    traj = time_pick(start_state(seed), kf, LIMITS, 125.0)
    insert = [i for i, p in enumerate(traj.segment_phase) if traj.phase_names[p] == "insert"]
    assert len(insert) == len(kf) - 1
    for n, i in enumerate(insert):
        a, b = traj.segment_ends[i], traj.segment_ends[i + 1]
        # The keyframes are samples, exactly.
        np.testing.assert_array_equal(traj.q[a], kf[n])
        np.testing.assert_array_equal(traj.q[b], kf[n + 1])
        assert deviation_from_line(traj.q[a : b + 1], kf[n], kf[n + 1]) < 1e-6
        # ... and the arm moves monotonically along the line (no back and forth).
        u = (traj.q[a : b + 1] - kf[n]) @ (kf[n + 1] - kf[n])
        assert np.all(np.diff(u) >= -1e-12)


@pytest.mark.parametrize("scaling", [1.0, 0.4])
def test_every_sample_respects_the_limits(scaling):
    driver = DriverParams(speed_scaling=scaling)
    traj = plan_pick(start_state(5), keyframes(5), driver)
    lim = Limits.from_params(driver)
    assert np.all(np.abs(traj.qd) <= lim.velocity * (1 + 1e-9))
    assert np.all(np.abs(traj.qdd) <= lim.acceleration * (1 + 1e-9))
    jerk = np.diff(traj.qdd, axis=0) * traj.rate
    assert np.all(np.abs(jerk) <= lim.jerk * (1 + 1e-6))
    # Positions, velocities and accelerations are consistent: integrate the samples back.
    dt = 1 / traj.rate
    np.testing.assert_allclose(np.diff(traj.q, axis=0), 0.5 * (traj.qd[1:] + traj.qd[:-1]) * dt, atol=2e-4)
    assert set(traj.phase_names[p] for p in traj.phase) == {"approach", "insert", "lift", "retreat"}


@pytest.mark.parametrize("seed", [0, 7])
def test_durations_match_the_bang_bang_bound_of_the_slowest_joint(seed):
    kf = keyframes(seed)
    rate = 125.0
    traj = time_pick(start_state(seed), kf, LIMITS, rate)
    for i, p in enumerate(traj.segment_phase):
        if traj.phase_names[p] == "lift":
            continue
        a, b = traj.segment_ends[i], traj.segment_ends[i + 1]
        dq = traj.q[b] - traj.q[a]
        bound = max(min_time_1dof(dq[j], LIMITS.velocity[j], LIMITS.acceleration[j], LIMITS.jerk[j]) for j in range(6))
        duration = traj.t[b] - traj.t[a]
        assert bound - 1e-9 <= duration <= bound + 1 / rate + 1e-9


def test_lift_duration_near_its_bound():
    traj = plan_pick(start_state(1), keyframes(1), Params())
    sl = traj.phase_slice("lift")
    dq = traj.q[sl.stop - 1] - traj.q[sl.start]
    lim = Limits.from_params(DriverParams())
    bound = max(
        min_time_1dof(dq[j], lim.velocity[j], lim.acceleration[j], lim.jerk[j]) for j in range(6)
    )  # a straight line in joint space is the shortest the lift could take
    duration = traj.t[sl.stop - 1] - traj.t[sl.start]
    assert bound <= duration <= 1.3 * bound + 1 / traj.rate


@pytest.mark.parametrize("rate", [125.0, 500.0])
def test_samples_lie_on_the_control_grid(rate):
    traj = time_pick(start_state(2), keyframes(2), LIMITS, rate)
    np.testing.assert_allclose(traj.t, np.arange(len(traj.t)) / rate, rtol=0, atol=1e-12)
    assert traj.durations.sum() == pytest.approx(traj.duration)
    # Each phase's duration is a whole number of periods.
    np.testing.assert_allclose(traj.durations * rate, np.round(traj.durations * rate), atol=1e-6)
    # Retreat backs up to the start by default, at rest.
    np.testing.assert_array_equal(traj.q[-1], start_state(2))
    np.testing.assert_array_equal(traj.qd[-1], np.zeros(6))


def test_speed_scaling_stretches_time():
    fast = plan_pick(start_state(3), keyframes(3), DriverParams(speed_scaling=1.0))
    slow = plan_pick(start_state(3), keyframes(3), DriverParams(speed_scaling=0.5))
    segments = len(fast.segment_phase)
    assert slow.duration == pytest.approx(2 * fast.duration, abs=2 * segments / fast.rate)


def test_approach_starts_from_a_moving_state():
    q0 = start_state(4)
    qd0 = np.array([0.5, -0.3, 0.2, 0.0, 0.1, -0.4])
    traj = time_pick(q0, keyframes(4), LIMITS, 125.0, qd_start=qd0)
    np.testing.assert_allclose(traj.q[0], q0)
    np.testing.assert_allclose(traj.qd[0], qd0)
    assert traj.phase_of(0) == "approach"
    np.testing.assert_array_equal(traj.q[traj.segment_ends[1]], keyframes(4)[0])


def test_stop_from_mid_insert_is_jerk_limited_and_stays_on_the_line():
    kf = keyframes(6)
    traj = time_pick(start_state(6), kf, LIMITS, 125.0)
    i = int(np.flatnonzero(traj.segment_phase == traj.phase_names.index("insert"))[0])
    a, b = traj.segment_ends[i], traj.segment_ends[i + 1]
    k = (a + b) // 2 - 3  # moving, still accelerating or cruising
    assert np.abs(traj.qd[k]).max() > 0.05
    stop = stop_profile(traj.q[k], traj.qd[k], traj.qdd[k], LIMITS, 125.0)
    np.testing.assert_allclose(stop.q[0], traj.q[k])
    np.testing.assert_array_equal(stop.qd[-1], np.zeros(6))
    assert np.all(np.abs(stop.qdd) <= LIMITS.acceleration * (1 + 1e-9))
    assert np.all(np.abs(np.diff(stop.qdd, axis=0)) * 125.0 <= LIMITS.jerk * (1 + 1e-6))
    assert deviation_from_line(stop.q, kf[0], kf[1]) < 1e-6
    # The rest of the segment is one way to stop (rest at its end): the stop is no slower than that.
    assert stop.duration <= traj.t[b] - traj.t[k] + 1e-9


def test_stop_from_an_arbitrary_state():
    stop = stop_profile(GRASP, np.array([2.0, -1.0, 0.5, 3.0, 0.0, -2.5]), np.array([3, 0, -2, 0, 1, 0.0]), LIMITS, 500)
    np.testing.assert_array_equal(stop.qd[-1], np.zeros(6))
    assert np.all(np.abs(stop.qd) <= LIMITS.velocity * (1 + 1e-9))
    assert stop.phase_names == ("stop",)


def test_csv_round_trip(tmp_path):
    traj = plan_pick(start_state(0), keyframes(0), Params())
    path = write_trajectory_csv(traj, tmp_path / "trajectory.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[:3] == ["time", "phase", "shoulder_pan_joint_position"]
    assert header[-1] == "wrist_3_joint_velocity"
    t, phases, q, qd = read_trajectory_csv(path)
    np.testing.assert_allclose(t, traj.t, atol=1e-6)
    np.testing.assert_allclose(q, traj.q, atol=1e-9)
    np.testing.assert_allclose(qd, traj.qd, atol=1e-9)
    assert phases[0] == "approach" and phases[-1] == "retreat"


def test_progress_and_phase_slices():
    traj = plan_pick(start_state(2), keyframes(2), Params())
    sl = traj.phase_slice("insert")
    assert traj.progress(sl.stop - 1) == pytest.approx(1.0)
    assert 0.0 < traj.progress((sl.start + sl.stop) // 2) < 1.0
    assert traj.durations[traj.phase_names.index("insert")] == pytest.approx(traj.t[sl.stop - 1] - traj.t[sl.start])


def test_bad_inputs_are_refused():
    with pytest.raises(PgError, match="keyframes"):
        time_pick(GRASP, np.zeros((3, 5)), LIMITS, 125.0)
    with pytest.raises(PgError, match="speed scaling"):
        LIMITS.scaled(0.0)
    with pytest.raises(PgError, match="positive"):
        Limits(np.full(6, -1.0), np.ones(6), np.ones(6))
    with pytest.raises(PgError, match="does not move"):
        time_pick(GRASP, GRASP[None], LIMITS, 125.0)
