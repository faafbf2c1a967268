"""Tracking error of a recorded pick: how far the measured joint positions were from what was commanded.

Commands and states are matched by log time (ns). A streamed position is the target the controller holds
until the next one; a joint trajectory is sampled as the joint trajectory controller samples it
(:mod:`pg_pick.joint_trajectory`), from the state at its start. Units: radians, nanoseconds.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from pg_pick.joint_trajectory import build_trajectory
from pg_pick.ur_interface import stamp_ns, trajectory_points


@dataclass(frozen=True)
class TrackingError:
    """Largest |commanded − measured| joint position (rad) over the joint states while a command was
    active: overall, per joint, the number of state samples compared, and the command topic."""

    max_error: float
    per_joint: dict[str, float]
    samples: int
    command_topic: str


def tracking_errors(
    states: Sequence[tuple[int, Any]],
    stream: Sequence[tuple[int, Any]],
    trajectories: Sequence[tuple[int, Any]],
    joint_names: Sequence[str],
    stream_topic: str,
    trajectory_topic: str,
) -> list[TrackingError]:
    """The tracking error of each command topic that has messages, against the (log time, JointState)
    ``states``; ``stream`` holds (log time, Float64MultiArray), ``trajectories`` (log time, JointTrajectory)."""
    if not states:
        return []
    tracking = []
    state_t, state_q, state_v = _joint_state_arrays(states, joint_names)
    if stream:
        cmd_t = np.array([t for t, _ in stream], dtype=np.int64)
        cmd_q = np.array([np.asarray(m.data, dtype=float)[: len(joint_names)] for _, m in stream])
        err = stream_tracking_error(cmd_t, cmd_q, state_t, state_q)
        if err is not None:
            tracking.append(_tracking(err, joint_names, stream_topic))
    if trajectories:
        err = trajectory_tracking_error(trajectories, state_t, state_q, state_v, joint_names)
        if err is not None:
            tracking.append(_tracking(err, joint_names, trajectory_topic))
    return tracking


def _tracking(err: np.ndarray, joint_names: Sequence[str], topic: str) -> TrackingError:
    """``err`` (N, J) absolute errors, NaN where a joint was not measured."""
    per_joint = np.nanmax(err, axis=0)
    return TrackingError(
        float(np.nanmax(per_joint)), {j: float(v) for j, v in zip(joint_names, per_joint)}, len(err), topic
    )


def _joint_state_arrays(states: Sequence[tuple[int, Any]], joint_names: Sequence[str]):
    """(t (N,) ns, q (N, J), qd (N, J)) from JointState messages, columns by joint name (NaN when absent)."""
    t = np.array([s[0] for s in states], dtype=np.int64)
    q = np.full((len(states), len(joint_names)), np.nan)
    qd = np.full_like(q, np.nan)
    col = {name: j for j, name in enumerate(joint_names)}
    for i, (_, msg) in enumerate(states):
        for k, name in enumerate(msg.name):
            j = col.get(name)
            if j is None:
                continue
            if k < len(msg.position):
                q[i, j] = msg.position[k]
            if k < len(msg.velocity):
                qd[i, j] = msg.velocity[k]
    return t, q, qd


def stream_tracking_error(
    cmd_t: np.ndarray, cmd_q: np.ndarray, state_t: np.ndarray, state_q: np.ndarray
) -> np.ndarray | None:
    """|q_state − q_cmd| (N, J) for the states logged between the first and the last command, each against
    the latest command at that time (the position the controller was holding as its target)."""
    inside = (state_t >= cmd_t[0]) & (state_t <= cmd_t[-1])
    if not np.any(inside):
        return None
    idx = np.searchsorted(cmd_t, state_t[inside], side="right") - 1
    return np.abs(state_q[inside] - cmd_q[idx])


def trajectory_tracking_error(
    trajectories: Sequence[tuple[int, Any]],
    state_t: np.ndarray,
    state_q: np.ndarray,
    state_v: np.ndarray,
    joint_names: Sequence[str],
) -> np.ndarray | None:
    """|q_state − q_ref| (N, J) for the states logged while a JointTrajectory ran; the reference is sampled
    as the joint_trajectory_controller samples it (from the state at the start, header stamp or else log
    time); a newer trajectory replaces the running one from its start."""
    starts = []
    for log_t, msg in trajectories:
        stamp = stamp_ns(msg.header.stamp)
        starts.append(stamp if stamp != 0 else log_t)
    errors = []
    for i, (_, msg) in enumerate(trajectories):
        if not msg.points or sorted(msg.joint_names) != sorted(joint_names):
            continue
        start = starts[i]
        before = np.flatnonzero(state_t <= start)
        if before.size == 0:
            continue
        k0 = int(before[-1])
        points = trajectory_points(msg)
        qd0 = None if np.any(np.isnan(state_v[k0])) else state_v[k0]
        ref = build_trajectory(list(msg.joint_names), points, state_q[k0], qd0, list(joint_names))
        stop = start + int(ref.end_time * 1e9)
        if i + 1 < len(trajectories):
            stop = min(stop, starts[i + 1])
        inside = (state_t >= start) & (state_t <= stop)
        if np.any(inside):
            q_ref, _, _ = ref.sample((state_t[inside] - start) * 1e-9)
            errors.append(np.abs(state_q[inside] - q_ref))
    return np.concatenate(errors) if errors else None
