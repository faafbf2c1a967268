"""Collision of polylines against analytic shapes."""

from itertools import pairwise

import numpy as np
import pytest
import trimesh

import pg_traj.path_collision as path_collision_module
from pg_traj.bvh import mesh_bvh
from pg_traj.path_collision import KernelWorld, collision_world, path_collision
from pg_traj.triangle_grid import MAX_CELLS, grid_scratch, segment_hits_grid, triangle_grid


@pytest.fixture(scope="module")
def cube_world():
    """A unit cube (1 m, centred at the origin), no offset, so the analytic lengths apply exactly."""
    return collision_world(
        trimesh.creation.box((1.0, 1.0, 1.0)), 0.0, max_vertices=2500, grid_step=0.02, use_cache=False
    )


def test_segment_through_cube_inside_one_wrap_shortest_way_round(cube_world):
    # Enters the face x = −0.5 at (y, z) = (0.1, 0.05) and leaves x = +0.5 there: the shortest way round
    # goes over the face y = +0.5: 0.4 + 1 + 0.4 = 1.8.
    inside, wrap = path_collision(cube_world, np.array([[-1.0, 0.1, 0.05], [1.0, 0.1, 0.05]]))
    assert inside[0] == pytest.approx(1.0, abs=1e-9)
    assert wrap[0] == pytest.approx(1.8, rel=0.05)
    # Through the face centres every way round is 0.5 + 1 + 0.5.
    inside, wrap = path_collision(cube_world, np.array([[-2.0, 0.0, 0.0], [2.0, 0.0, 0.0]]))
    assert inside[0] == pytest.approx(1.0, abs=1e-9)
    assert wrap[0] == pytest.approx(2.0, rel=0.05)


def test_miss_gives_zero(cube_world):
    inside, wrap = path_collision(cube_world, np.array([[-1.0, 0.7, 0.0], [1.0, 0.7, 0.0], [1.0, 2.0, 3.0]]))
    assert inside[0] == 0.0 and wrap[0] == 0.0


def test_end_inside_gives_no_wrap_around(cube_world):
    inside, wrap = path_collision(
        cube_world, [np.array([[-1.0, 0.1, 0.05], [0.0, 0.1, 0.05]]), np.array([[0.2, 0.0, 0.0], [2.0, 0.0, 0.0]])]
    )
    np.testing.assert_allclose(inside, [0.5, 0.3], atol=1e-9)
    np.testing.assert_array_equal(wrap, [0.0, 0.0])


def test_polyline_pairs_entry_and_exit_across_segments(cube_world):
    # In through x = −0.5 (at y = z = 0), out through y = +0.5 over two segments: geodesic round the edge
    # at (−0.5, 0.5) is 0.5 + 0.5.
    inside, wrap = path_collision(cube_world, np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 2.0, 0.0]]))
    assert inside[0] == pytest.approx(1.0, abs=1e-9)
    assert wrap[0] == pytest.approx(1.0, rel=0.05)
    # Two separate crossings add up.
    inside, wrap = path_collision(
        cube_world, np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 0.3, 0.0], [-1.0, 0.3, 0.0]])
    )
    assert inside[0] == pytest.approx(2.0, abs=1e-9)
    assert wrap[0] == pytest.approx(2.0 + 1.4, rel=0.05)


def _grid_hits(grid, bvh, a, b):
    """(count, sorted t) of segment a→b through the triangle grid."""
    t, tri, enter = np.empty(16), np.empty(16, np.int64), np.empty(16, bool)
    n = segment_hits_grid(*grid.arrays, bvh.v0, bvh.e1, bvh.e2, grid_scratch(len(bvh.v0)), 1, *a, *b, t, tri, enter)
    return n, t[:n].copy(), enter[:n].copy()


def _embree_hits(mesh, a, b):
    length = np.linalg.norm(b - a)
    u = (b - a) / length
    loc, _, _ = mesh.ray.intersects_location(a[None], u[None], multiple_hits=True)
    s = np.sort((loc - a) @ u)
    return s[(s >= 0) & (s < length)] / length


@pytest.mark.parametrize("cell", [None, 0.004, 0.02, 1e-6])
def test_grid_crossings_match_trimesh(cell):
    # Random segments through and near a sphere, axis-aligned ones, ones lying in the cell boundary planes
    # (ties in the traversal) and ones starting and ending beyond the grid; cell 1e-6 m hits MAX_CELLS.
    sphere = trimesh.creation.icosphere(3, radius=0.05)
    bvh = mesh_bvh(sphere)
    grid = triangle_grid(bvh, cell)
    assert np.prod(grid.shape) <= MAX_CELLS
    rng = np.random.default_rng(1)
    a = rng.uniform(-0.08, 0.08, (300, 3))
    b = rng.uniform(-0.08, 0.08, (300, 3))
    b[:40] = a[:40]
    b[:40, np.arange(40) % 3] += rng.uniform(-0.1, 0.1, 40)  # axis-aligned
    k = rng.integers(0, int(grid.shape.min()), (40, 2))
    for i in range(40):  # in the planes x = and y = a cell boundary
        a[40 + i, :2] = b[40 + i, :2] = grid.origin[:2] + k[i] * grid.cell
    a[80:100] = rng.uniform(-1.0, 1.0, (20, 3)) * 0.3
    b[80:100] = -a[80:100]  # from beyond the grid to beyond it, most through the middle
    for p, q in zip(a, b):
        n, t, enter = _grid_hits(grid, bvh, p, q)
        theirs = _embree_hits(sphere, p, q)
        assert n == len(theirs)
        np.testing.assert_allclose(t, theirs, atol=1e-9)
        # Along a segment through a closed surface the crossings alternate, entering first from outside.
        if n and np.linalg.norm(p) > 0.05:
            assert enter[0] and (n < 2 or not enter[1])


def test_inside_distance_matches_dense_sampling():
    sphere = trimesh.creation.icosphere(3, radius=0.05)
    world = collision_world(sphere, 0.0, max_vertices=800, use_cache=False)
    rng = np.random.default_rng(2)
    polylines = rng.uniform(-0.07, 0.07, (40, 4, 3))
    inside, _ = path_collision(world, polylines)
    mesh = world.surface.mesh
    for p, got in zip(polylines, inside):
        s = np.linspace(0, 1, 401)[:-1] + 1 / 800
        pts = np.concatenate([a + s[:, None] * (b - a) for a, b in pairwise(p)])
        seg = np.repeat(np.linalg.norm(np.diff(p, axis=0), axis=1) / 400, 400)
        assert got == pytest.approx(float(seg[mesh.contains(pts)].sum()), abs=2e-3)


def test_inside_distance_on_the_cube_for_many_segments(cube_world):
    # Segments of every length near, along and through the faces, some ending exactly on a face: the
    # grid culling, the sphere tracing and the partial ray casts must together give the length inside the
    # collision mesh (the remeshed cube, whose edges are slightly rounded), here measured by dense sampling.
    rng = np.random.default_rng(3)
    a = rng.uniform(-0.8, 0.8, (300, 3))
    b = a + rng.normal(0.0, 0.3, (300, 3))
    b[:40, 0] = 0.5  # ends on the face x = 0.5
    a[40:80, 1] = 0.5 + rng.uniform(1e-4, 5e-3, 40)  # parallel to the face y = 0.5, just outside it
    b[40:80, 1] = a[40:80, 1]
    inside, _ = path_collision(cube_world, [np.stack([p, q]) for p, q in zip(a, b)])
    n = 2000
    s = (np.arange(n) + 0.5) / n
    pts = (a[:, None] + s[None, :, None] * (b - a)[:, None]).reshape(-1, 3)
    frac = cube_world.surface.mesh.contains(pts).reshape(len(a), n).mean(axis=1)
    length = np.linalg.norm(b - a, axis=1)
    assert np.all(np.abs(inside - frac * length) <= 2.0 * length / n + 1e-12)
    assert np.all(inside[40:80] == 0.0)


def test_the_kernel_positions_name_the_fields_of_kernel_world():
    """Each position constant the kernels read the world with is the place of the field of its name."""
    for index, name in enumerate(KernelWorld._fields):
        assert getattr(path_collision_module, "WORLD_" + name.upper()) == index, name
