"""The floor cut of the refinement: a body that reaches through the floor at some poses of a trajectory
keeps the swept tolerance above the floor at every one of them, and more is not cut than that."""

import manifold3d as mf
import numpy as np

from pg_core.transforms import transform_points
from pg_topopt.refine import cut_floor, to_trimesh


def _poses(n: int = 40) -> np.ndarray:
    """tool0 in the base frame along a descending, turning path: z axis horizontal, 4 cm down to 1 cm."""
    out = []
    for s in np.linspace(0.0, 1.0, n):
        a = 0.3 * s  # rad about the base Z axis
        t = np.eye(4)
        t[:3, :3] = np.array([[np.cos(a), 0, np.sin(a)], [np.sin(a), 0, -np.cos(a)], [0, 1.0, 0]])
        t[:3, 3] = [0.0, 0.1 * s, 0.04 - 0.03 * s]
        out.append(t)
    return np.array(out)


def test_the_body_keeps_the_tolerance_above_the_floor_at_every_pose():
    poses, tol = _poses(), 0.0005
    body = mf.Manifold.cube((0.06, 0.06, 0.08), center=True).translate((0.0, 0.0, 0.04))  # flange frame
    lowest_before = min(transform_points(t, to_trimesh(body).vertices)[:, 2].min() for t in poses)
    assert lowest_before < -0.01  # it does reach through the floor
    cut = to_trimesh(cut_floor(body, poses, 0.0, tol))
    lowest = [transform_points(t, cut.vertices)[:, 2].min() for t in poses]
    assert min(lowest) >= tol - 1e-9
    assert min(lowest) <= tol + 1e-9  # and the cut reaches the floor's margin, not above it
    assert cut.is_watertight and cut.volume < to_trimesh(body).volume


def test_one_cut_by_the_region_above_every_pose_is_the_cut_by_each_pose_in_turn():
    poses, tol = _poses(12), 0.0005
    body = mf.Manifold.sphere(0.05, 48).translate((0.0, 0.0, 0.04))
    one_by_one = body
    for t in poses:
        one_by_one = one_by_one.trim_by_plane(tuple(t[2, :3]), tol - t[2, 3])
    cut = cut_floor(body, poses, 0.0, tol)
    assert one_by_one.volume() < 0.9 * body.volume()
    assert abs(cut.volume() - one_by_one.volume()) < 1e-9 * body.volume() + 1e-12


def test_a_body_below_the_floor_at_some_pose_is_cut_away_whole():
    poses = _poses()
    body = mf.Manifold.cube((0.01, 0.01, 0.01), center=True).translate((0.0, -0.06, 0.04))
    assert min(transform_points(t, to_trimesh(body).vertices)[:, 2].max() for t in poses) < 0
    assert cut_floor(body, poses, 0.0, 0.0005).is_empty()


def test_a_failed_check_names_its_figures():
    from pg_core.params import Params
    from pg_topopt.pipeline import _failed_check_text

    checks = {"contact_distance_m": [0.0, 0.0019, 0.0], "max_intrusion_m": 0.0012}
    tp = Params().topopt
    assert _failed_check_text("touches_contacts", checks, tp) == (
        "touches_contacts (contacts 0.00, 1.90, 0.00 mm from the body, limit 1 mm)"
    )
    assert "1.20 mm into the object, allowed 0.50 mm" in _failed_check_text("within_tolerance", checks, tp)
    assert _failed_check_text("watertight", checks, tp) == "watertight"


def test_export_simplification_reaches_a_fixed_point():
    # A sphere cut by many posed boxes (as the swept volume cuts the body): what to_trimesh returns, read back,
    # has nothing left to simplify, so no sliver stays for the STL's float32 to fold.
    rng = np.random.default_rng(3)
    body = mf.Manifold.sphere(0.03, 96)
    for _ in range(40):
        angles = rng.uniform(0, 360, 3)
        box = mf.Manifold.cube((0.02, 0.02, 0.02), True).rotate(tuple(angles)).translate(tuple(rng.normal(0, 0.02, 3)))
        body = body - box
    once = to_trimesh(body)
    again = to_trimesh(
        mf.Manifold(mf.Mesh64(vert_properties=np.array(once.vertices), tri_verts=np.array(once.faces, dtype=np.uint64)))
    )
    assert len(again.faces) == len(once.faces)
    assert once.is_watertight and abs(once.volume - body.volume()) < 1e-9
