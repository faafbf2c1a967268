"""Rigid transforms: the batched point transform agrees with the single one, pose by pose."""

import numpy as np

from pg_core.transforms import invert, transform_points, transform_points_batch, xyzrpy_to_matrix


def test_batched_points_are_each_pose_applied_in_turn():
    rng = np.random.default_rng(0)
    ts = np.stack([xyzrpy_to_matrix(rng.normal(size=3), rng.uniform(-3, 3, 3)) for _ in range(5)])
    points = rng.normal(size=(7, 3))
    out = transform_points_batch(ts, points)
    assert out.shape == (5, 7, 3)
    for t, p in zip(ts, out):
        np.testing.assert_allclose(p, transform_points(t, points), atol=1e-12)
    np.testing.assert_allclose(transform_points_batch(np.stack([invert(t) for t in ts]), out[0])[0], points, atol=1e-12)
