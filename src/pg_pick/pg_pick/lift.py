"""The lift after the grasp: the flange (``tool0``) raised straight up with the object held.

The path is a Cartesian line in the base frame (``base_link``, Z up): the flange origin moves from its
grasp position ``p0`` to ``p0 + h·d`` (``d`` = +Z by default, ``h`` = ``driver.lift_height`` metres) while
its orientation stays that of the grasp. Joint values along it come from differential inverse kinematics
with Pinocchio's ``LOCAL_WORLD_ALIGNED`` Jacobian (rows vx, vy, vz, wx, wy, wz in base axes, at the
flange): each step predicts with ``J⁻¹·(Δp, 0)`` and corrects with Newton iterations on the pose error,
so the samples sit on the line to ~1e-12 m. The joint path handed to the timing is a quintic spline through
the samples; :func:`check_on_line` evaluates that spline densely (not only at the samples) and the path
is refused when the flange leaves the line by more than ``line_tolerance`` or turns by more than
``angle_tolerance``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.interpolate import BSpline, make_interp_spline

from pg_core.errors import ErrorCode, PgError
from pg_core.robot import UR5

UP = np.array([0.0, 0.0, 1.0])  # base frame, against gravity


@dataclass(frozen=True)
class LiftPath:
    """Joint path of the lift, sampled at equal flange displacements.

    ``s``: (M,) flange displacement along ``direction`` from the grasp pose, metres, 0 … height.
    ``q``: (M, 6) joint values, radians (``q[0]`` is the grasp configuration).
    ``T_start``: 4×4 flange pose at the grasp (base frame). ``direction``: unit vector, base frame.
    ``max_line_error`` (m) and ``max_angle_error`` (rad): largest deviation of the flange from the line and
    from the start orientation, over the densely evaluated spline.
    """

    s: np.ndarray
    q: np.ndarray
    T_start: np.ndarray
    direction: np.ndarray
    max_line_error: float
    max_angle_error: float

    @property
    def height(self) -> float:
        """Length of the lift, metres."""
        return float(self.s[-1])

    def spline(self) -> BSpline:
        """Quintic joint spline over the normalised parameter u = s / height ∈ [0, 1] (rad per unit u)."""
        return joint_spline(self.q)


def joint_spline(q: np.ndarray) -> BSpline:
    """Interpolating spline through (M, 6) joint samples at u = 0, 1/(M−1), …, 1; quintic when M ≥ 6,
    of the highest order the samples allow otherwise (linear for 2)."""
    q = np.asarray(q, dtype=float)
    m = q.shape[0]
    if m < 2:
        raise ValueError("a joint path needs at least 2 samples")
    k = min(5, m - 1)
    if k % 2 == 0:  # interpolating B-splines of even order need extra conditions; use the odd one below
        k -= 1
    return make_interp_spline(np.linspace(0.0, 1.0, m), q, k=k)


def _pose_error(robot: UR5, q: np.ndarray, p_target: np.ndarray, R_target: np.ndarray) -> np.ndarray:
    """(6,) error (Δp, Δθ) in base axes that takes the flange at ``q`` to the target pose."""
    T = robot.fk(q)
    dp = p_target - T[:3, 3]
    dtheta = pin.log3(R_target @ T[:3, :3].T)  # rotation vector in base axes
    return np.concatenate([dp, dtheta])


def _solve_step(
    robot: UR5, q: np.ndarray, p_target: np.ndarray, R_target: np.ndarray, tol: float, iters: int, min_sigma: float
) -> np.ndarray:
    """Newton iterations ``q += J⁻¹ e`` until the pose error is below ``tol``; raises PgError near a
    singularity (smallest singular value of J below ``min_sigma``) or when it does not converge."""
    for _ in range(iters):
        err = _pose_error(robot, q, p_target, R_target)
        if np.linalg.norm(err) < tol:
            return q
        jac = robot.jacobian(q)
        sigma = np.linalg.svd(jac, compute_uv=False)
        if sigma[-1] < min_sigma:
            raise PgError(
                ErrorCode.NO_TRAJECTORY,
                f"the lift passes near a singularity of the arm (smallest singular value {sigma[-1]:.2e})",
            )
        q = q + np.linalg.solve(jac, err)
    raise PgError(
        ErrorCode.NO_TRAJECTORY, f"differential IK of the lift did not converge (error {np.linalg.norm(err):.2e})"
    )


def check_on_line(
    robot: UR5, q: np.ndarray, T_start: np.ndarray, direction: np.ndarray, samples_per_step: int = 8
) -> tuple[float, float]:
    """Largest distance (m) of the flange origin from the line ``T_start.p + t·direction`` and largest
    rotation (rad) away from ``T_start``'s orientation, over the spline through ``q`` evaluated at
    ``samples_per_step`` points per sample interval (so between the samples too)."""
    spline = joint_spline(q)
    u = np.linspace(0.0, 1.0, (len(q) - 1) * samples_per_step + 1)
    T = robot.fk_batch(spline(u))
    rel = T[:, :3, 3] - T_start[:3, 3]
    off_line = rel - np.outer(rel @ direction, direction)
    line_err = float(np.max(np.linalg.norm(off_line, axis=1)))
    # Angle of R_start^T R: from the trace, clipped against round-off.
    cos = (np.einsum("ij,nij->n", T_start[:3, :3], T[:, :3, :3]) - 1.0) / 2.0
    angle_err = float(np.max(np.arccos(np.clip(cos, -1.0, 1.0))))
    return line_err, angle_err


def lift_path(
    robot: UR5,
    q_grasp: np.ndarray,
    height: float,
    *,
    direction: np.ndarray = UP,
    step: float = 0.002,
    line_tolerance: float = 1e-3,
    angle_tolerance: float = 1e-3,
    tol: float = 1e-12,
    iters: int = 20,
    min_sigma: float = 1e-3,
) -> LiftPath:
    """Joint path that moves the flange ``height`` metres along ``direction`` (base frame, unit) from its
    pose at ``q_grasp``, orientation fixed, sampled every ``step`` metres or finer.

    Raises PgError (NO_TRAJECTORY) when the line leaves the joint limits, passes near a singularity, or
    the interpolated path strays from the line by more than ``line_tolerance`` m / ``angle_tolerance`` rad.
    """
    q0 = np.asarray(q_grasp, dtype=float)
    direction = np.asarray(direction, dtype=float)
    direction = direction / np.linalg.norm(direction)
    if not height > 0.0:
        raise PgError(ErrorCode.BAD_PARAMETER, f"lift height must be positive, got {height} m")
    T_start = robot.fk(q0)
    R0, p0 = T_start[:3, :3], T_start[:3, 3]
    n = max(2, int(np.ceil(height / step)) + 1)
    s = np.linspace(0.0, height, n)
    q = np.empty((n, 6))
    q[0] = q0
    twist = np.concatenate([direction * (s[1] - s[0]), np.zeros(3)])
    for i in range(1, n):
        # Predict along the line with the Jacobian, then correct onto the exact pose.
        guess = q[i - 1] + np.linalg.solve(robot.jacobian(q[i - 1]), twist)
        q[i] = _solve_step(robot, guess, p0 + s[i] * direction, R0, tol, iters, min_sigma)
    inside = robot.in_limits(q)
    if not np.all(inside):
        first = int(np.argmin(inside))
        raise PgError(
            ErrorCode.NO_TRAJECTORY, f"the lift leaves the joint limits {s[first] * 1000:.1f} mm above the grasp"
        )
    line_err, angle_err = check_on_line(robot, q, T_start, direction)
    if line_err > line_tolerance or angle_err > angle_tolerance:
        raise PgError(
            ErrorCode.NO_TRAJECTORY,
            f"the lift strays from the vertical line by {line_err * 1000:.3f} mm / {angle_err:.2e} rad "
            f"(allowed {line_tolerance * 1000:.3f} mm / {angle_tolerance:.2e} rad)",
        )
    return LiftPath(s=s, q=q, T_start=T_start, direction=direction, max_line_error=line_err, max_angle_error=angle_err)
