"""The lift keeps the flange on the vertical line through the grasp pose, orientation unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from pg_core.errors import ErrorCode, PgError
from pg_core.params import Params
from pg_core.robot import default_robot
from pg_pick.lift import check_on_line, joint_spline, lift_path
from pg_pick.timing import plan_pick

ROBOT = default_robot()
SCENE = Params().scene


def off_vertical(T: np.ndarray, T0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Horizontal distance of each flange origin from the vertical through T0's origin (m), its height
    above T0 (m), and the rotation angle from T0's orientation (rad), each (N,)."""
    d = T[:, :3, 3] - T0[:3, 3]
    rel = np.einsum("ji,njk->nik", T0[:3, :3], T[:, :3, :3])
    angle = np.array([np.linalg.norm(_rotvec(r)) for r in rel])
    return np.linalg.norm(d[:, :2], axis=1), d[:, 2], angle


def _rotvec(r: np.ndarray) -> np.ndarray:
    """Rotation vector of a 3×3 rotation (robust near zero angle)."""
    w = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]]) / 2
    s, c = np.linalg.norm(w), (np.trace(r) - 1) / 2
    return w if s < 1e-12 else w / s * np.arctan2(s, c)


@pytest.mark.parametrize("grasp", [SCENE.grasp_joints, SCENE.grasp_joints_down])
def test_lift_samples_and_spline_stay_on_the_vertical_line(grasp):
    path = lift_path(ROBOT, np.array(grasp), 0.10)
    assert path.height == pytest.approx(0.10)
    T0 = ROBOT.fk(np.array(grasp))
    # Between the samples too: the spline at 25 points per interval, each through Pinocchio's FK.
    u = np.linspace(0, 1, 25 * (len(path.q) - 1) + 1)
    T = np.array([ROBOT.fk(q) for q in joint_spline(path.q)(u)])
    horizontal, height, angle = off_vertical(T, T0)
    assert horizontal.max() < 1e-3  # the requirement: within 1 mm
    assert horizontal.max() < 1e-6  # what differential IK with Newton corrections achieves
    assert angle.max() < 1e-6
    assert height[-1] == pytest.approx(0.10, abs=1e-9)
    assert np.all(np.diff(height) > 0)
    assert path.max_line_error < 1e-6


def test_timed_lift_keeps_the_line():
    kf = np.array([SCENE.grasp_joints] * 2, dtype=float)
    kf[0, 3] += 0.2
    traj = plan_pick(kf[0], kf, Params())
    sl = traj.phase_slice("lift")
    T0 = ROBOT.fk(traj.q[sl.start])
    T = ROBOT.fk_batch(traj.q[sl])
    horizontal, height, angle = off_vertical(T, T0)
    assert horizontal.max() < 1e-3
    assert angle.max() < 1e-6
    assert height[-1] == pytest.approx(Params().driver.lift_height, abs=1e-9)
    assert np.all(np.diff(height) >= -1e-12)  # straight up, never back down
    np.testing.assert_array_equal(traj.qd[sl.stop - 1], np.zeros(6))


def test_check_on_line_sees_a_path_that_leaves_the_line():
    path = lift_path(ROBOT, np.array(SCENE.grasp_joints), 0.10)
    bent = path.q.copy()
    bent[len(bent) // 2, 0] += 0.01  # shoulder pan: the flange swings sideways by ~5 mm
    line_err, _ = check_on_line(ROBOT, bent, path.T_start, path.direction)
    assert line_err > 1e-3


def test_a_lift_out_of_reach_is_refused():
    with pytest.raises(PgError) as err:
        lift_path(ROBOT, np.array(SCENE.grasp_joints), 1.5)
    assert err.value.code == ErrorCode.NO_TRAJECTORY


def test_height_must_be_positive():
    with pytest.raises(PgError, match="positive"):
        lift_path(ROBOT, np.array(SCENE.grasp_joints), 0.0)
