"""The digital twin of the picked object: the tunnel block of the pickup tests, its flange poses handed over
at the simulated arm's control rate as the arm's node hands them."""

from __future__ import annotations

import numpy as np
import pytest
from test_physics_pickup import RATE, flange_path, scene, tunnel_design

from pg_core.params import SimParams
from pg_sim.physics.twin import ObjectTwin, interpolated_poses


def follow_path(twin: ObjectTwin, times: np.ndarray, poses: np.ndarray, start: float) -> list[float]:
    rises = []
    for time, pose in zip(times, poses, strict=True):
        twin.follow(pose, start + time)
        rises.append(twin.rise())
    return rises


def test_the_peg_lifts_the_twin_block_and_the_mount_plate_alone_leaves_it():
    design = tunnel_design()
    times, poses, _ = flange_path()
    start = 1000.0  # the caller's clock: any that moves forward
    twin = ObjectTwin(design, poses[0], start, SimParams(), spec=scene(design, with_peg=True))
    rises = follow_path(twin, times, poses, start)
    assert twin.time > start + times[-1] - 2 / RATE
    assert rises[round(1.5 * RATE)] < 0.002, "the block rose before the lift"
    assert rises[-1] > 0.09 and twin.touching()
    lifted = twin.object_pose()
    assert abs(lifted[1, 3] - design.object_pose[1, 3]) < 0.01, "the block moved along the insert"
    plate = ObjectTwin(design, poses[0], start, SimParams(), spec=scene(design, with_peg=False))
    assert abs(follow_path(plate, times, poses, start)[-1]) < 0.001


def test_a_time_that_does_not_move_forward_integrates_nothing():
    design = tunnel_design()
    _, poses, _ = flange_path()
    twin = ObjectTwin(design, poses[0], 5.0, SimParams(), spec=scene(design, with_peg=True))
    before = twin.object_pose()
    twin.follow(poses[10], 4.0)
    assert twin.time == 5.0
    np.testing.assert_array_equal(twin.object_pose(), before)


def test_interpolated_poses_end_at_both_poses_and_halve_a_turn():
    start = np.eye(4)
    end = np.eye(4)
    end[:3, :3] = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]  # 90 degrees about z
    end[:3, 3] = (0.2, 0.0, 0.1)
    first, half, last = interpolated_poses(start, end, np.array([0.0, 0.5, 1.0]))
    np.testing.assert_allclose(first, start, atol=1e-12)
    np.testing.assert_allclose(last, end, atol=1e-12)
    np.testing.assert_allclose(half[:3, 3], (0.1, 0.0, 0.05))
    assert np.degrees(np.arctan2(half[1, 0], half[0, 0])) == pytest.approx(45.0)
