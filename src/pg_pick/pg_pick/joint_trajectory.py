"""The joint trajectory controller of ros2_control (``joint_trajectory_controller``, what the UR driver's
``scaled_joint_trajectory_controller`` runs) as a pure model: a ``trajectory_msgs/JointTrajectory`` validated
as the controller validates it (same checks, same messages), reordered from the message's joint order to
the controller's, and sampled as the controller samples it: a segment from the state at reception to the
first point, then between points a quintic (positions, velocities and accelerations given at both ends),
cubic (positions and velocities) or linear (positions only) spline.

The simulated arm (:mod:`pg_sim.ur5_model`) follows it and the tracking error of a recording
(:mod:`pg_pick.tracking`) compares the arm with it. Units: radians, rad/s, rad/s², seconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from pg_core.robot import JOINT_NAMES

FLOAT_EPS = float(np.finfo(np.float32).eps)  # the controller's "zero" for the last point's velocity


@dataclass(frozen=True)
class TrajectoryPoint:
    """One ``trajectory_msgs/JointTrajectoryPoint``: values in the message's joint order (empty = absent),
    ``time_from_start`` in seconds."""

    positions: Sequence[float]
    velocities: Sequence[float] = ()
    accelerations: Sequence[float] = ()
    effort: Sequence[float] = ()
    time_from_start: float = 0.0


@dataclass(frozen=True)
class Verdict:
    """Whether a command was accepted; ``reason`` says why not."""

    accepted: bool
    reason: str = ""

    def __bool__(self) -> bool:
        return self.accepted


def validate_joint_trajectory(
    joint_names: Sequence[str],
    points: Sequence[TrajectoryPoint],
    controller_joints: Sequence[str] = JOINT_NAMES,
    *,
    stamp: float = 0.0,
    now: float = 0.0,
    allow_partial_joints_goal: bool = False,
    allow_nonzero_velocity_at_trajectory_end: bool = False,
) -> str:
    """The checks of ros2_control's ``JointTrajectoryController::validate_trajectory_msg`` (jazzy), with
    its messages; returns "" when the trajectory is valid. ``stamp``/``now``: header stamp and current time
    (s); a stamp of 0 means "start now"."""
    if not allow_partial_joints_goal and len(joint_names) != len(controller_joints):
        return "Joints on incoming trajectory don't match the controller joints."
    if len(joint_names) == 0:
        return "Empty joint names on incoming trajectory."
    if len(points) == 0:
        return "Empty trajectory received."
    for name in joint_names:
        if name not in controller_joints:
            return f"Incoming joint {name} doesn't match the controller's joints."
    if not allow_nonzero_velocity_at_trajectory_end:
        for name, v in zip(joint_names, points[-1].velocities):
            if abs(v) > FLOAT_EPS:
                return f"Velocity of last trajectory point of joint {name} is not zero: {v:.15f}"
    if stamp != 0.0 and stamp + points[-1].time_from_start < now:
        return (
            f"Received trajectory with non-zero start time ({stamp:f}) that ends in the past "
            f"({stamp + points[-1].time_from_start:f})"
        )
    previous = 0.0
    n = len(joint_names)
    for i, p in enumerate(points):
        if i > 0 and p.time_from_start <= previous:
            return (
                f"Time between points {i - 1} and {i} is not strictly increasing, it is {previous:f} and "
                f"{p.time_from_start:f} respectively"
            )
        previous = p.time_from_start
        for field_name, values, allow_empty in (
            ("positions", p.positions, False),
            ("velocities", p.velocities, True),
            ("accelerations", p.accelerations, True),
        ):
            if (allow_empty and len(values) == 0) or len(values) == n:
                continue
            return f"Mismatch between joint_names size ({n}) and {field_name} ({len(values)}) at point #{i}."
        if len(p.effort) > 0:
            return (
                "Trajectories with effort fields are only supported for controllers using the 'effort' "
                "command interface."
            )
    return ""


class SplineTrajectory:
    """A validated trajectory in controller joint order, sampled like the joint_trajectory_controller.

    ``t`` (P+1,) knot times relative to the start (0 = the state before the trajectory), ``q`` (P+1, J),
    ``qd``/``qdd`` (P+1, J) or None where absent. Each segment is a quintic polynomial per joint (lower-order
    cases have zero high coefficients).
    """

    def __init__(
        self,
        t: np.ndarray,
        q: np.ndarray,
        qd: list[np.ndarray | None],
        qdd: list[np.ndarray | None],
    ) -> None:
        self.t = np.asarray(t, dtype=float)
        self.q = np.asarray(q, dtype=float)
        n_seg = len(self.t) - 1
        self.coeffs = np.zeros((max(n_seg, 0), 6, self.q.shape[1]))  # (segment, power, joint)
        for i in range(n_seg):
            self.coeffs[i] = _segment_coefficients(
                self.q[i], self.q[i + 1], qd[i], qd[i + 1], qdd[i], qdd[i + 1], self.t[i + 1] - self.t[i]
            )

    @property
    def end_time(self) -> float:
        return float(self.t[-1])

    def sample(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, velocities, accelerations (N, J) at times ``t`` (s from the start); before 0 the start
        state, after the last point that point at rest."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        J = self.q.shape[1]
        q = np.empty((len(t), J))
        qd = np.zeros((len(t), J))
        qdd = np.zeros((len(t), J))
        after = t >= self.t[-1]
        q[after] = self.q[-1]
        before = t < self.t[0]
        q[before] = self.q[0]
        inside = ~(after | before)
        if np.any(inside):
            seg = np.clip(np.searchsorted(self.t, t[inside], side="right") - 1, 0, len(self.coeffs) - 1)
            tau = (t[inside] - self.t[seg])[:, None]
            c = self.coeffs[seg]  # (N, 6, J)
            q[inside] = c[:, 0] + tau * (c[:, 1] + tau * (c[:, 2] + tau * (c[:, 3] + tau * (c[:, 4] + tau * c[:, 5]))))
            qd[inside] = c[:, 1] + tau * (2 * c[:, 2] + tau * (3 * c[:, 3] + tau * (4 * c[:, 4] + tau * 5 * c[:, 5])))
            qdd[inside] = 2 * c[:, 2] + tau * (6 * c[:, 3] + tau * (12 * c[:, 4] + tau * 20 * c[:, 5]))
        return q, qd, qdd


def _segment_coefficients(p0, p1, v0, v1, a0, a1, T: float) -> np.ndarray:
    """(6, J) polynomial coefficients of one segment as the joint_trajectory_controller interpolates it:
    quintic with velocities and accelerations at both ends, cubic with velocities only, linear otherwise."""
    c = np.zeros((6, len(p0)))
    c[0] = p0
    if v0 is None or v1 is None:
        c[1] = (p1 - p0) / T
        return c
    c[1] = v0
    if a0 is None or a1 is None:
        c[2] = (-3 * p0 + 3 * p1 - 2 * v0 * T - v1 * T) / T**2
        c[3] = (2 * p0 - 2 * p1 + v0 * T + v1 * T) / T**3
        return c
    c[2] = a0 / 2
    c[3] = (-20 * p0 + 20 * p1 - 3 * a0 * T**2 + a1 * T**2 - 12 * v0 * T - 8 * v1 * T) / (2 * T**3)
    c[4] = (30 * p0 - 30 * p1 + 3 * a0 * T**2 - 2 * a1 * T**2 + 16 * v0 * T + 14 * v1 * T) / (2 * T**4)
    c[5] = (-12 * p0 + 12 * p1 - a0 * T**2 + a1 * T**2 - 6 * v0 * T - 6 * v1 * T) / (2 * T**5)
    return c


def build_trajectory(
    joint_names: Sequence[str],
    points: Sequence[TrajectoryPoint],
    q_before: np.ndarray,
    qd_before: np.ndarray | None,
    controller_joints: Sequence[str] = JOINT_NAMES,
) -> SplineTrajectory:
    """A (validated) trajectory reordered to ``controller_joints``, with the state before it at t = 0.
    The state before carries positions and velocities (the UR has no acceleration state interface)."""
    order = [list(joint_names).index(j) for j in controller_joints]

    def pick(values: Sequence[float]) -> np.ndarray | None:
        return np.asarray(values, dtype=float)[order] if len(values) else None

    t = [0.0] + [float(p.time_from_start) for p in points]
    q = [np.asarray(q_before, dtype=float)] + [pick(p.positions) for p in points]
    qd = [None if qd_before is None else np.asarray(qd_before, dtype=float)] + [pick(p.velocities) for p in points]
    qdd: list[np.ndarray | None] = [None] + [pick(p.accelerations) for p in points]
    if t[1] <= 0.0:  # the first point is due at once: the controller jumps to it
        t, q, qd, qdd = t[1:], q[1:], qd[1:], qdd[1:]
    return SplineTrajectory(np.array(t), np.array(q), qd, qdd)
