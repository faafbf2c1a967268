"""A simulated UR5 as a pure model: the robot side of the two command interfaces of the UR ROS 2 driver.

- **Streamed positions** (``/forward_position_controller/commands``, ``std_msgs/Float64MultiArray``): six
  target positions in the controller's joint order; the model follows the latest target with its velocity
  and acceleration limits (a servo that brakes in time to stop on the target).
- **A joint trajectory** (``/scaled_joint_trajectory_controller/joint_trajectory``,
  ``trajectory_msgs/JointTrajectory``): validated and sampled as ros2_control's
  ``joint_trajectory_controller`` does (:mod:`pg_pick.joint_trajectory`). Time runs at ``speed_scaling``
  like the scaled controller.

Commands that would drive a joint past its position or velocity limits are refused with a reason. The
reported state (:meth:`SimulatedUR5.joint_state`) can lag the true state by ``latency`` seconds and carry
Gaussian position noise of ``noise`` rad (seeded). Units: radians, rad/s, rad/s², seconds of model time
(advanced only by :meth:`SimulatedUR5.step`).
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from pg_core.params import DriverParams
from pg_core.robot import JOINT_NAMES, UR5
from pg_pick.joint_trajectory import (
    SplineTrajectory,
    TrajectoryPoint,
    Verdict,
    build_trajectory,
    validate_joint_trajectory,
)


@dataclass(frozen=True)
class JointStateSample:
    """What ``/joint_states`` carries: ``stamp`` (s, model time), ``name``, ``position``, ``velocity``."""

    stamp: float
    name: tuple[str, ...]
    position: np.ndarray
    velocity: np.ndarray


@dataclass
class _Stream:
    target: np.ndarray
    received: float  # model time of reception, s
    moving: bool = False  # the target changed from the command before


@dataclass
class _Active:
    trajectory: SplineTrajectory
    start: float  # model time the trajectory's t = 0 refers to
    elapsed: float = 0.0  # trajectory time run so far (scaled)


@dataclass
class SimulatedUR5:
    """The simulated arm. Build with :meth:`from_params` or give the limits; call :meth:`step` at the control
    rate and :meth:`joint_state` to publish."""

    q: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: np.ndarray
    acceleration_limit: np.ndarray
    rate: float = 125.0  # Hz: the period is the smallest time a streamed step is allowed to take
    latency: float = 0.0  # s the reported state lags the true one
    noise: float = 0.0  # rad, standard deviation of the reported positions' noise
    seed: int = 0
    speed_scaling: float = 1.0  # the scaled controller's time factor
    velocity_tolerance: float = 0.02  # fraction above the velocity limit still accepted
    start_tolerance: float = 1e-3  # rad: largest jump to a first point due at t = 0
    joint_names: tuple[str, ...] = JOINT_NAMES
    time: float = 0.0
    qd: np.ndarray = field(default=None)  # type: ignore[assignment]
    mode: str = "idle"  # "idle" (holding), "stream" or "trajectory"

    def __post_init__(self) -> None:
        self.q = np.asarray(self.q, dtype=float).copy()
        self.qd = np.zeros_like(self.q) if self.qd is None else np.asarray(self.qd, dtype=float).copy()
        for name in ("lower", "upper", "velocity_limit", "acceleration_limit"):
            setattr(self, name, np.broadcast_to(np.asarray(getattr(self, name), dtype=float), self.q.shape).copy())
        self._rng = np.random.default_rng(self.seed)
        self._stream: _Stream | None = None
        self._active: _Active | None = None
        self._history: deque[tuple[float, np.ndarray, np.ndarray]] = deque()
        self._record()

    @classmethod
    def from_params(
        cls,
        driver: DriverParams,
        robot: UR5,
        q0: np.ndarray,
        *,
        latency: float = 0.0,
        noise: float = 0.0,
        seed: int = 0,
    ) -> SimulatedUR5:
        """The UR5 of ``robot`` (URDF position and velocity limits) with ``driver.max_acceleration`` and the
        control rate ``driver.control_rate``."""
        return cls(
            q=np.asarray(q0, dtype=float),
            lower=robot.lower,
            upper=robot.upper,
            velocity_limit=robot.velocity_limit,
            acceleration_limit=np.full(6, driver.max_acceleration),
            rate=driver.control_rate,
            latency=latency,
            noise=noise,
            seed=seed,
            joint_names=robot.joint_names,
        )

    # --- commands ---------------------------------------------------------------------------------------

    def command_positions(self, values: Sequence[float]) -> Verdict:
        """A streamed position command (Float64MultiArray ``data`` in controller joint order)."""
        target = np.asarray(values, dtype=float)
        if target.shape != self.q.shape:
            return Verdict(False, f"command size ({target.size}) does not match number of interfaces ({self.q.size})")
        if not np.all(np.isfinite(target)):
            return Verdict(False, "command holds non-finite values")
        reason = self._position_violation(target[None, :])
        if reason:
            return Verdict(False, reason)
        if self.mode == "stream" and self._stream is not None:
            ref, dt = self._stream.target, max(self.time - self._stream.received, 1.0 / self.rate)
        else:
            ref, dt = self.q, 1.0 / self.rate
        speed = np.abs(target - ref) / dt
        limit = self.velocity_limit * (1.0 + self.velocity_tolerance)
        if np.any(speed > limit):
            j = int(np.argmax(speed / limit))
            return Verdict(
                False,
                f"{self.joint_names[j]} would move at {speed[j]:.3f} rad/s to reach the command, above its "
                f"limit {self.velocity_limit[j]:.3f} rad/s",
            )
        moving = self.mode == "stream" and self._stream is not None and bool(np.any(target != self._stream.target))
        self._stream = _Stream(target, self.time, moving)
        self._active = None
        self.mode = "stream"
        return Verdict(True)

    def command_trajectory(
        self, joint_names: Sequence[str], points: Sequence[TrajectoryPoint], stamp: float = 0.0
    ) -> Verdict:
        """A JointTrajectory: validated like the controller, then checked against the limits. ``stamp``:
        the header stamp in model time (0 = start now)."""
        reason = validate_joint_trajectory(joint_names, points, self.joint_names, stamp=stamp, now=self.time)
        if reason:
            return Verdict(False, reason)
        for i, p in enumerate(points):
            values = np.asarray(list(p.positions) + list(p.velocities) + list(p.accelerations), dtype=float)
            if not np.all(np.isfinite(values)):
                return Verdict(False, f"point #{i} holds non-finite values")
        traj = build_trajectory(joint_names, points, self.q, self.qd, self.joint_names)
        reason = self._trajectory_violation(traj, joint_names, points)
        if reason:
            return Verdict(False, reason)
        self._active = _Active(traj, stamp if stamp != 0.0 else self.time)
        self._stream = None
        self.mode = "trajectory"
        return Verdict(True)

    def hold(self) -> None:
        """Stop following commands: brake to rest within the acceleration limit and hold there."""
        stop = self.q + self.qd * np.abs(self.qd) / (2 * self.acceleration_limit)  # where braking ends
        self._stream = _Stream(np.clip(stop, self.lower, self.upper), self.time)
        self._active = None
        self.mode = "stream"

    def _position_violation(self, q: np.ndarray) -> str:
        bad = (q < self.lower) | (q > self.upper)
        if not np.any(bad):
            return ""
        i, j = np.argwhere(bad)[0]
        return (
            f"{self.joint_names[j]} position {q[i, j]:.4f} rad is outside its limits "
            f"[{self.lower[j]:.4f}, {self.upper[j]:.4f}] rad"
        )

    def _trajectory_violation(
        self, traj: SplineTrajectory, joint_names: Sequence[str], points: Sequence[TrajectoryPoint]
    ) -> str:
        if points[0].time_from_start <= 0.0:
            gap = np.max(np.abs(traj.q[0] - self.q))
            if gap > self.start_tolerance:
                return f"the first point is due at time 0 but lies {gap:.4f} rad from the current position"
        offset = len(traj.q) - len(points)  # 1 when the state before the trajectory leads it
        limit = self.velocity_limit * (1.0 + self.velocity_tolerance)
        order = [self.joint_names.index(j) for j in joint_names]
        for i, p in enumerate(points):
            reason = self._position_violation(traj.q[offset + i : offset + i + 1])
            if reason:
                return f"point #{i}: {reason}"
            over = np.abs(np.asarray(p.velocities, dtype=float)) > limit[order] if len(p.velocities) else []
            if np.any(over):
                j = int(np.argmax(over))
                return (
                    f"point #{i}: {joint_names[j]} velocity {p.velocities[j]:.3f} rad/s exceeds its limit "
                    f"{self.velocity_limit[order[j]]:.3f} rad/s"
                )
        # Between the points: sample the splines at 4× the control rate (overshoot of the polynomials).
        dt = 1.0 / (4.0 * self.rate)
        t = np.append(np.arange(0.0, traj.end_time, dt), traj.end_time)
        q, qd, _ = traj.sample(t)
        reason = self._position_violation(q)
        if reason:
            return f"the interpolated trajectory leaves the limits: {reason}"
        over = np.abs(qd) > limit
        if np.any(over):
            k, j = np.argwhere(over)[0]
            return (
                f"the interpolated trajectory moves {self.joint_names[j]} at {abs(qd[k, j]):.3f} rad/s at "
                f"t = {t[k]:.3f} s, above its limit {self.velocity_limit[j]:.3f} rad/s"
            )
        return ""

    # --- integration ------------------------------------------------------------------------------------

    def step(self, dt: float) -> None:
        """Advance the model by ``dt`` seconds."""
        if dt <= 0:
            raise ValueError(f"step must be positive, got {dt}")
        self.time += dt
        if self.mode == "trajectory" and self._active is not None:
            a = self._active
            if self.time < a.start:  # a stamp in the future: hold until then
                self.qd = np.zeros_like(self.q)
            else:
                a.elapsed = min(a.elapsed + dt * self.speed_scaling, (self.time - a.start) * self.speed_scaling)
                q, qd, _ = a.trajectory.sample(a.elapsed)
                self.q, self.qd = q[0], qd[0]
                if a.elapsed >= a.trajectory.end_time:
                    self.q, self.qd = a.trajectory.q[-1].copy(), np.zeros_like(self.q)
                    self._active = None
                    self.mode = "idle"
        elif self.mode == "stream" and self._stream is not None:
            # A target that moved at the last command (within 1.5 periods) is a stream to follow; one that
            # stays put is a point to stop on.
            st = self._stream
            self._track(st.target, dt, moving=st.moving and self.time - st.received <= 1.5 / self.rate)
        else:
            self.qd = np.zeros_like(self.q)
        self._record()

    def _track(self, target: np.ndarray, dt: float, moving: bool) -> None:
        """One servo step towards ``target`` (semi-implicit Euler: q += qd_new·dt), the velocity change
        within the acceleration limit and the velocity within its limit. A moving target is reached in one
        step where the limits allow; for a still target the speed is the fastest from which braking by
        a·dt per step ends exactly on it: v with dt·Σ_{i=0..m} (v − i·a·dt) = |error|, m whole steps."""
        err = target - self.q
        speed = np.minimum(self.velocity_limit, np.abs(err) / dt)
        if not moving:
            adt = self.acceleration_limit * dt
            m = np.floor(-0.5 + np.sqrt(0.25 + 2.0 * np.abs(err) / (adt * dt)))
            speed = np.minimum(speed, (np.abs(err) / dt + adt * m * (m + 1) / 2) / (m + 1))
        desired = np.sign(err) * speed
        change = np.clip(desired - self.qd, -self.acceleration_limit * dt, self.acceleration_limit * dt)
        self.qd = self.qd + change
        self.q = self.q + self.qd * dt

    def _record(self) -> None:
        self._history.append((self.time, self.q.copy(), self.qd.copy()))
        keep = self.latency + 2.0 / self.rate
        while len(self._history) > 2 and self._history[1][0] <= self.time - keep:
            self._history.popleft()

    # --- state ------------------------------------------------------------------------------------------

    def joint_state(self) -> JointStateSample:
        """The reported state: true state ``latency`` seconds ago (linear between steps) plus noise."""
        when = self.time - self.latency
        q, qd = self._history[0][1], self._history[0][2]
        for (t0, q0, v0), (t1, q1, v1) in zip(list(self._history)[:-1], list(self._history)[1:]):
            if t0 <= when <= t1:
                w = 0.0 if t1 == t0 else (when - t0) / (t1 - t0)
                q, qd = q0 + w * (q1 - q0), v0 + w * (v1 - v0)
                break
            if when > t1:
                q, qd = q1, v1
        if self.noise > 0:
            q = q + self._rng.normal(0.0, self.noise, q.shape)
        return JointStateSample(self.time, tuple(self.joint_names), np.array(q), np.array(qd))

    @property
    def trajectory_done(self) -> bool:
        """True when no trajectory is running."""
        return self._active is None
