"""Time-parameterization of a pick with ruckig: approach → insert → lift → retreat, at the control rate.

All values are joint space, radians (rad/s, rad/s², rad/s³), times in seconds; joint order
``pg_core.robot.JOINT_NAMES``. The phases:

- **approach**: from the robot's current state (position, velocity, acceleration) to the first keyframe.
- **insert**: through the keyframes, rest to rest at each. The insert was collision-checked as straight
  lines in joint space, so each segment is a ruckig profile with *phase synchronization*: all joints share
  one normalised profile and the arm stays on the line (checked on every sample; a segment ruckig could not
  phase-synchronize is re-timed as a one-parameter path along the line instead).
- **lift**: the joint path of :mod:`pg_pick.lift` (a Cartesian line), timed as a one-parameter path.
- **retreat**: rest to rest to a retreat configuration (by default back to where the approach started).

Every segment's duration is a whole number of control periods (ruckig's discrete duration), so segment
ends — the keyframes — are samples and the samples lie on one uniform grid ``t = k / rate``.
"""

from __future__ import annotations

import csv
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import ruckig
from scipy.interpolate import BSpline

from pg_core.errors import ErrorCode, PgError
from pg_core.params import DriverParams, Params
from pg_core.robot import JOINT_NAMES, UR5, default_robot
from pg_pick.lift import joint_spline, lift_path

PHASES = ("approach", "insert", "lift", "retreat")  # the phase names, in order (feedback of the pick action)
LINE_TOLERANCE = 1e-9  # rad: largest allowed deviation of a phase-synchronized segment from its line
_PATH_OVERSAMPLE = 8  # fine samples per control period when checking a path segment's limits
_OK = (ruckig.Result.Working, ruckig.Result.Finished)


@dataclass(frozen=True)
class Limits:
    """Per-joint kinematic limits: velocity (rad/s), acceleration (rad/s²), jerk (rad/s³), each (6,)."""

    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray

    def __post_init__(self) -> None:
        for name in ("velocity", "acceleration", "jerk"):
            value = np.broadcast_to(np.asarray(getattr(self, name), dtype=float), (6,)).copy()
            if not np.all(np.isfinite(value) & (value > 0)):
                raise PgError(ErrorCode.BAD_PARAMETER, f"{name} limits must be positive and finite, got {value}")
            object.__setattr__(self, name, value)

    def scaled(self, speed_scaling: float) -> Limits:
        """Limits of the same motion played ``speed_scaling`` times as fast: v·s, a·s², j·s³ (time scaling)."""
        if not 0.0 < speed_scaling <= 1.0:
            raise PgError(ErrorCode.BAD_PARAMETER, f"speed scaling must lie in (0, 1], got {speed_scaling}")
        s = float(speed_scaling)
        return Limits(self.velocity * s, self.acceleration * s**2, self.jerk * s**3)

    @classmethod
    def from_params(cls, driver: DriverParams, velocity_limit: np.ndarray | None = None) -> Limits:
        """Limits from ``driver.max_*`` (the velocity capped by the URDF's ``velocity_limit`` when given),
        scaled by ``driver.speed_scaling``."""
        v = np.full(6, driver.max_velocity)
        if velocity_limit is not None:
            v = np.minimum(v, np.asarray(velocity_limit, dtype=float))
        return cls(v, np.full(6, driver.max_acceleration), np.full(6, driver.max_jerk)).scaled(driver.speed_scaling)


@dataclass(frozen=True)
class TimedTrajectory:
    """A trajectory sampled at ``rate`` Hz: ``t`` (K,) s from the start, ``q``/``qd``/``qdd`` (K, 6).

    ``phase`` (K,) indexes ``phase_names``; ``durations`` (P,) s per phase; ``segment_ends`` (S+1,) sample
    indices where the rest-to-rest segments start/end (0, …, K−1), with ``segment_phase`` (S,) their phases.
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    phase: np.ndarray
    phase_names: tuple[str, ...]
    durations: np.ndarray
    rate: float
    segment_ends: np.ndarray
    segment_phase: np.ndarray
    joint_names: tuple[str, ...] = field(default=JOINT_NAMES)

    @property
    def duration(self) -> float:
        """Total time, s."""
        return float(self.t[-1])

    def phase_of(self, k: int) -> str:
        """Name of the phase sample ``k`` belongs to."""
        return self.phase_names[int(self.phase[k])]

    def phase_slice(self, name: str) -> slice:
        """Samples of one phase, including the sample where it starts (the previous phase's last)."""
        idx = np.flatnonzero(self.phase == self.phase_names.index(name))
        if idx.size == 0:
            raise KeyError(f"phase '{name}' has no samples")
        return slice(max(int(idx[0]) - 1, 0), int(idx[-1]) + 1)

    def progress(self, k: int) -> float:
        """Fraction 0…1 of sample ``k``'s phase that is done at that sample."""
        name = self.phase_of(k)
        sl = self.phase_slice(name)
        span = self.t[sl.stop - 1] - self.t[sl.start]
        return 1.0 if span <= 0 else float((self.t[k] - self.t[sl.start]) / span)


# --- segments: a duration and vectorized sampling on [0, duration] -----------------------------------------


class _RuckigSegment:
    """A ruckig trajectory of the six joints."""

    def __init__(self, trajectory: ruckig.Trajectory, end: np.ndarray) -> None:
        self.trajectory = trajectory
        self.duration = float(trajectory.duration)
        self.end = np.asarray(end, dtype=float)  # position at rest at the end

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        out = np.array([self.trajectory.at_time(float(ti)) for ti in t])  # (N, 3, 6)
        return out[:, 0], out[:, 1], out[:, 2]


class _PathSegment:
    """A joint path q(u), u ∈ [0, 1], timed by a one-parameter ruckig profile u(t) and stretched in time
    by ``stretch`` ≥ 1 (t → t·stretch divides velocity, acceleration and jerk by stretch¹, ², ³)."""

    def __init__(self, spline: BSpline, profile: ruckig.Trajectory, stretch: float) -> None:
        self.spline = spline
        self.d1, self.d2 = _derivative(spline, 1), _derivative(spline, 2)
        self.profile = profile
        self.stretch = float(stretch)
        self.duration = float(profile.duration) * self.stretch
        self.end = spline(1.0)

    def sample(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        k = self.stretch
        u = np.array([self.profile.at_time(float(ti) / k) for ti in t])[:, :, 0]  # (N, 3): u, u', u''
        uu = np.clip(u[:, 0], 0.0, 1.0)
        ud, udd = u[:, 1] / k, u[:, 2] / k**2
        q1 = self.d1(uu)
        q = self.spline(uu)
        qd = q1 * ud[:, None]
        qdd = self.d2(uu) * (ud**2)[:, None] + q1 * udd[:, None]
        return q, qd, qdd


def _derivative(spline: BSpline, nu: int):
    """``spline``'s nu-th derivative as a callable (zero beyond the spline's degree)."""
    if nu <= spline.k:
        return spline.derivative(nu)
    width = spline.c.shape[1]
    return lambda u: np.zeros((np.size(u), width))


def _otg_input(dofs: int, limits: Limits, idx: slice = slice(None)) -> ruckig.InputParameter:
    inp = ruckig.InputParameter(dofs)
    inp.max_velocity = limits.velocity[idx].tolist()
    inp.max_acceleration = limits.acceleration[idx].tolist()
    inp.max_jerk = limits.jerk[idx].tolist()
    inp.synchronization = ruckig.Synchronization.Phase
    inp.duration_discretization = ruckig.DurationDiscretization.Discrete
    return inp


def _calculate(otg: ruckig.Ruckig, inp: ruckig.InputParameter, what: str) -> ruckig.Trajectory:
    """Run ruckig; on a numerical failure retry with the limits lowered by 1e-6 (relative). Ruckig's
    root finding can fail when a move sits exactly on the boundary between two profile shapes (e.g. a
    distance of exactly 2a³/j²); lowering the limits a hair moves it off that boundary, conservatively."""
    error = ""
    for attempt in range(3):
        traj = ruckig.Trajectory(inp.degrees_of_freedom)
        try:
            result = otg.calculate(inp, traj)
        except ruckig.RuckigError as exc:
            error = str(exc).strip().splitlines()[0] if str(exc).strip() else "RuckigError"
        else:
            if result in _OK:
                return traj
            error = str(result)
        if attempt < 2:
            shrink = 1.0 - 1e-6
            inp.max_velocity = [v * shrink for v in inp.max_velocity]
            inp.max_acceleration = [a * shrink for a in inp.max_acceleration]
            inp.max_jerk = [j * shrink for j in inp.max_jerk]
    raise PgError(ErrorCode.NO_TRAJECTORY, f"ruckig could not time the {what}: {error}")


def _state_segment(
    q0: np.ndarray, qd0: np.ndarray, qdd0: np.ndarray, q1: np.ndarray, limits: Limits, rate: float, what: str
) -> _RuckigSegment:
    """From the state (q0, qd0, qdd0) to rest at q1, phase-synchronized where ruckig can."""
    inp = _otg_input(6, limits)
    inp.current_position, inp.current_velocity, inp.current_acceleration = q0.tolist(), qd0.tolist(), qdd0.tolist()
    inp.target_position, inp.target_velocity, inp.target_acceleration = q1.tolist(), [0.0] * 6, [0.0] * 6
    return _RuckigSegment(_calculate(ruckig.Ruckig(6, 1.0 / rate), inp, what), q1)


def line_deviation(q: np.ndarray, q0: np.ndarray, q1: np.ndarray) -> float:
    """Largest distance (rad, max-norm over joints) of the rows of ``q`` from the joint-space line through
    ``q0`` and ``q1``."""
    d = q1 - q0
    dd = float(d @ d)
    if dd == 0.0:
        return float(np.max(np.abs(q - q0)))
    u = (q - q0) @ d / dd
    return float(np.max(np.abs(q - q0 - np.outer(u, d))))


def _line_segment(q0: np.ndarray, q1: np.ndarray, limits: Limits, rate: float, what: str):
    """Rest to rest along the straight joint-space line q0 → q1."""
    zero = np.zeros(6)
    seg = _state_segment(q0, zero, zero, q1, limits, rate, what)
    n = round(seg.duration * rate)
    q, _, _ = seg.sample(np.arange(n + 1) / rate)
    if line_deviation(q, q0, q1) <= LINE_TOLERANCE:
        return seg
    # Ruckig fell back to time synchronization: time the line as a path instead (exactly straight).
    return _path_segment(np.linspace(q0, q1, 6), limits, rate, what)


def _path_segment(path_q: np.ndarray, limits: Limits, rate: float, what: str) -> _PathSegment:
    """Time a joint path (samples at equal steps of u) within the limits: a one-parameter ruckig profile
    for u with limits from max|dq/du|, then stretched in time until every joint respects velocity,
    acceleration and jerk (checked at ``_PATH_OVERSAMPLE`` points per control period)."""
    spline = joint_spline(path_q)
    u_dense = np.linspace(0.0, 1.0, 16 * len(path_q))
    slope = np.max(np.abs(spline.derivative(1)(u_dense)), axis=0)  # rad per unit u
    moving = slope > 1e-12
    if not np.any(moving):
        raise PgError(ErrorCode.NO_TRAJECTORY, f"the {what} path does not move")
    lim = Limits(
        np.min(limits.velocity[moving] / slope[moving]),
        np.min(limits.acceleration[moving] / slope[moving]),
        np.min(limits.jerk[moving] / slope[moving]),
    )
    inp = _otg_input(1, lim, slice(0, 1))
    inp.current_position, inp.target_position = [0.0], [1.0]
    profile = _calculate(ruckig.Ruckig(1, 1.0 / rate), inp, what)
    seg = _PathSegment(spline, profile, 1.0)
    h = 1.0 / (rate * _PATH_OVERSAMPLE)
    t = np.arange(round(seg.duration / h) + 1) * h
    _, qd, qdd = seg.sample(t)
    jerk = np.diff(qdd, axis=0) / h
    ratio_v = np.max(np.abs(qd) / limits.velocity)
    ratio_a = np.max(np.abs(qdd) / limits.acceleration)
    ratio_j = np.max(np.abs(jerk) / limits.jerk)
    stretch = max(1.0, ratio_v, math.sqrt(ratio_a), ratio_j ** (1.0 / 3.0))
    # Keep the duration a whole number of control periods.
    periods = math.ceil(seg.duration * stretch * rate - 1e-9)
    return _PathSegment(spline, profile, periods / (rate * profile.duration))


# --- the pick ------------------------------------------------------------------------------------------------


def _assemble(phases: list[tuple[str, list]], rate: float, joint_names: Sequence[str]) -> TimedTrajectory:
    """Concatenate the segments of the phases on the grid t = k / rate."""
    names = tuple(name for name, _ in phases)
    qs, qds, qdds, phase_idx = [], [], [], []
    ends, seg_phase = [0], []
    durations = np.zeros(len(phases))
    first = True
    for p, (_, segments) in enumerate(phases):
        for seg in segments:
            n = round(seg.duration * rate)
            if n == 0:
                continue
            k0 = 0 if first else 1  # the segment's first sample is the previous one's last
            t_local = np.arange(k0, n + 1) / rate
            q, qd, qdd = seg.sample(t_local)
            # Every segment ends at rest: make its last sample exactly so (ruckig leaves ~1e-16 round-off),
            # which the trajectory controller's zero-final-velocity check and the next segment's start rely on.
            q[-1], qd[-1], qdd[-1] = seg.end, 0.0, 0.0
            qs.append(q)
            qds.append(qd)
            qdds.append(qdd)
            phase_idx.append(np.full(len(t_local), p))
            ends.append(ends[-1] + n)
            seg_phase.append(p)
            durations[p] += n / rate
            first = False
    if first:
        raise PgError(ErrorCode.NO_TRAJECTORY, "the pick does not move: start, keyframes and retreat coincide")
    q = np.concatenate(qs)
    return TimedTrajectory(
        t=np.arange(len(q)) / rate,
        q=q,
        qd=np.concatenate(qds),
        qdd=np.concatenate(qdds),
        phase=np.concatenate(phase_idx),
        phase_names=names,
        durations=durations,
        rate=float(rate),
        segment_ends=np.array(ends),
        segment_phase=np.array(seg_phase, dtype=int),
        joint_names=tuple(joint_names),
    )


def time_pick(
    q_start: np.ndarray,
    keyframes: np.ndarray,
    limits: Limits,
    rate: float,
    *,
    qd_start: np.ndarray | None = None,
    qdd_start: np.ndarray | None = None,
    lift_q: np.ndarray | None = None,
    q_retreat: np.ndarray | None = None,
    joint_names: Sequence[str] = JOINT_NAMES,
) -> TimedTrajectory:
    """Time the four phases of a pick at ``rate`` Hz.

    ``q_start`` (6,) with optional ``qd_start``/``qdd_start``: the robot's current state. ``keyframes``
    (n, 6): first = approach end, last = grasp. ``lift_q`` (M, 6): the lift's joint path at equal steps,
    starting at the grasp (:func:`pg_pick.lift.lift_path`), or None for no lift. ``q_retreat`` (6,): where
    the retreat ends; None backs up to ``q_start``.
    """
    if not rate > 0:
        raise PgError(ErrorCode.BAD_PARAMETER, f"control rate must be positive, got {rate} Hz")
    q_start = _vector(q_start, "start position")
    qd_start = np.zeros(6) if qd_start is None else _vector(qd_start, "start velocity")
    qdd_start = np.zeros(6) if qdd_start is None else _vector(qdd_start, "start acceleration")
    keyframes = np.atleast_2d(np.asarray(keyframes, dtype=float))
    if keyframes.ndim != 2 or keyframes.shape[1] != 6 or len(keyframes) < 1 or not np.all(np.isfinite(keyframes)):
        raise PgError(ErrorCode.NO_TRAJECTORY, f"keyframes must be a finite (n, 6) array, got shape {keyframes.shape}")
    approach = _state_segment(q_start, qd_start, qdd_start, keyframes[0], limits, rate, "approach")
    insert = [
        _line_segment(a, b, limits, rate, f"insert segment {i}")
        for i, (a, b) in enumerate(itertools.pairwise(keyframes))
        if np.any(a != b)
    ]
    approach_name, insert_name, lift_name, retreat_name = PHASES
    phases: list[tuple[str, list]] = [(approach_name, [approach]), (insert_name, insert)]
    q_end = keyframes[-1]
    lift: list = []
    if lift_q is not None:
        lift_q = np.asarray(lift_q, dtype=float)
        if lift_q.ndim != 2 or lift_q.shape[1] != 6 or np.max(np.abs(lift_q[0] - q_end)) > 1e-9:
            raise PgError(ErrorCode.NO_TRAJECTORY, "the lift path must be (M, 6) and start at the last keyframe")
        lift = [_path_segment(lift_q, limits, rate, "lift")]
        q_end = lift_q[-1]
    phases.append((lift_name, lift))
    target = q_start if q_retreat is None else _vector(q_retreat, "retreat configuration")
    retreat = [_line_segment(q_end, target, limits, rate, "retreat")] if np.any(target != q_end) else []
    phases.append((retreat_name, retreat))
    return _assemble(phases, rate, joint_names)


def plan_pick(
    q_start: np.ndarray,
    keyframes: np.ndarray,
    params: Params | DriverParams | None = None,
    *,
    robot: UR5 | None = None,
    qd_start: np.ndarray | None = None,
    qdd_start: np.ndarray | None = None,
    q_retreat: np.ndarray | None = None,
) -> TimedTrajectory:
    """The pick with the project's parameters: limits and rate from ``driver``, the lift of
    ``driver.lift_height`` metres straight up from the last keyframe (none when the height is 0)."""
    driver = params.driver if isinstance(params, Params) else (params or DriverParams())
    robot = robot or default_robot()
    keyframes = np.atleast_2d(np.asarray(keyframes, dtype=float))
    lift_q = lift_path(robot, keyframes[-1], driver.lift_height).q if driver.lift_height > 0 else None
    return time_pick(
        q_start,
        keyframes,
        Limits.from_params(driver, robot.velocity_limit),
        driver.control_rate,
        qd_start=qd_start,
        qdd_start=qdd_start,
        lift_q=lift_q,
        q_retreat=q_retreat,
        joint_names=robot.joint_names,
    )


def stop_profile(
    q: np.ndarray,
    qd: np.ndarray,
    qdd: np.ndarray,
    limits: Limits,
    rate: float,
    joint_names: Sequence[str] = JOINT_NAMES,
) -> TimedTrajectory:
    """A jerk-limited stop from the state (q, qd, qdd): ruckig's velocity interface to zero velocity and
    acceleration, phase-synchronized (so a stop from a state moving along a line stays on that line).
    One phase, ``"stop"``; from a state above the limits ruckig brakes into them first."""
    q, qd, qdd = _vector(q, "position"), _vector(qd, "velocity"), _vector(qdd, "acceleration")
    qd, qdd = _snap_collinear(qd, qdd)
    inp = _otg_input(6, limits)
    inp.control_interface = ruckig.ControlInterface.Velocity
    inp.current_position, inp.current_velocity, inp.current_acceleration = q.tolist(), qd.tolist(), qdd.tolist()
    inp.target_velocity, inp.target_acceleration = [0.0] * 6, [0.0] * 6
    traj = _calculate(ruckig.Ruckig(6, 1.0 / rate), inp, "stop")
    seg = _RuckigSegment(traj, traj.at_time(traj.duration)[0])
    n = round(seg.duration * rate)
    t = np.arange(n + 1) / rate
    qs, qds, qdds = seg.sample(t)
    qds[-1], qdds[-1] = 0.0, 0.0  # at rest, without ruckig's round-off (the stream's last command holds)
    return TimedTrajectory(
        t=t,
        q=qs,
        qd=qds,
        qdd=qdds,
        phase=np.zeros(n + 1, dtype=int),
        phase_names=("stop",),
        durations=np.array([n / rate]),
        rate=float(rate),
        segment_ends=np.array([0, n]),
        segment_phase=np.array([0]),
        joint_names=tuple(joint_names),
    )


def _snap_collinear(qd: np.ndarray, qdd: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and acceleration that are parallel up to ``tol`` (a state sampled from a straight segment)
    made exactly parallel: ruckig phase-synchronizes only inputs that are collinear to round-off, and the
    samples of a phase-synchronized profile differ from that by a few ulps."""
    ref = qd if np.linalg.norm(qd) >= np.linalg.norm(qdd) else qdd
    norm = np.linalg.norm(ref)
    if norm == 0.0:
        return qd, qdd
    u = ref / norm
    sv, sa = float(qd @ u), float(qdd @ u)
    if max(np.max(np.abs(qd - sv * u)), np.max(np.abs(qdd - sa * u))) > tol * (1.0 + norm):
        return qd, qdd
    return sv * u, sa * u


def _vector(x, what: str) -> np.ndarray:
    v = np.asarray(x, dtype=float)
    if v.shape != (6,) or not np.all(np.isfinite(v)):
        raise PgError(ErrorCode.NO_TRAJECTORY, f"the {what} must be 6 finite joint values, got {x!r}")
    return v


def write_trajectory_csv(traj: TimedTrajectory, path: str | Path) -> Path:
    """``trajectory.csv`` of the design record: ``time`` (s), ``phase``, then ``<joint>_position`` (rad) and
    ``<joint>_velocity`` (rad/s) for each joint, one row per control period."""
    path = Path(path)
    header = ["time", "phase"]
    header += [f"{j}_position" for j in traj.joint_names] + [f"{j}_velocity" for j in traj.joint_names]
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        for k in range(len(traj.t)):
            row = [f"{traj.t[k]:.6f}", traj.phase_of(k)]
            row += [f"{v:.9f}" for v in traj.q[k]] + [f"{v:.9f}" for v in traj.qd[k]]
            writer.writerow(row)
    return path


def read_trajectory_csv(path: str | Path) -> tuple[np.ndarray, list[str], np.ndarray, np.ndarray]:
    """Inverse of :func:`write_trajectory_csv`: (t (K,), phase names (K,), q (K, 6), qd (K, 6))."""
    with Path(path).open(newline="") as f:
        rows = list(csv.reader(f))
    body = rows[1:]
    t = np.array([float(r[0]) for r in body])
    phases = [r[1] for r in body]
    values = np.array([[float(v) for v in r[2:]] for r in body]).reshape(len(body), -1)
    return t, phases, values[:, :6], values[:, 6:12]
