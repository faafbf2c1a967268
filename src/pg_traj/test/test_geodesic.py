"""The offset collision surface and its geodesic table."""

import numpy as np
import pytest
import trimesh

from pg_core.cache import cache_dir
from pg_traj.geodesic import graph_edges, offset_surface

R = 0.05
OFFSET = 0.002


@pytest.fixture(scope="module")
def sphere_surface():
    return offset_surface(
        trimesh.creation.icosphere(4, radius=R), OFFSET, max_vertices=1500, mc_voxel=0.001, use_cache=False
    )


def test_offset_surface_is_a_closed_shell_at_the_offset(sphere_surface):
    radii = np.linalg.norm(sphere_surface.vertices, axis=1)
    # The icosphere's faces lie up to ~0.1 mm inside the ideal sphere; marching cubes adds ~0.1 mm.
    np.testing.assert_allclose(radii, R + OFFSET, atol=3e-4)
    assert sphere_surface.mesh.is_watertight
    # Isotropic: 90 % of the edges within a factor 1.6 of each other.
    edges = sphere_surface.mesh.edges_unique_length
    assert np.percentile(edges, 95) < 1.6 * np.percentile(edges, 5)


def test_table_matches_great_circle_within_5_percent(sphere_surface):
    v = sphere_surface.vertices
    u = v / np.linalg.norm(v, axis=1, keepdims=True)
    great = (R + OFFSET) * np.arccos(np.clip(u @ u.T, -1.0, 1.0))
    # Beyond a few edges the graph path's zig-zag is a small fraction of its length.
    far = great > 5 * sphere_surface.edge_length
    rel = (sphere_surface.table[far] - great[far]) / great[far]
    assert np.abs(rel).max() < 0.05
    assert rel.mean() < 0.02
    assert sphere_surface.table.dtype == np.float32


def test_point_query_is_vectorised_and_close(sphere_surface):
    rng = np.random.default_rng(0)
    a = rng.normal(size=(500, 3))
    b = rng.normal(size=(500, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    great = (R + OFFSET) * np.arccos(np.clip((a * b).sum(axis=1), -1, 1))
    got = sphere_surface.distance(a * (R + OFFSET), b * (R + OFFSET))
    # The detours to and from the vertices cost up to about an edge: relative error falls with distance.
    far = great > 10 * sphere_surface.edge_length
    rel = (got[far] - great[far]) / great[far]
    assert rel.max() < 0.08 and rel.mean() < 0.03
    assert rel.min() > -0.01  # chords of the graph are barely shorter than arcs


def test_graph_has_edges_and_flip_diagonals():
    tet = trimesh.creation.box()
    e = graph_edges(tet.faces)
    # A cube's 8 corners: 18 mesh edges; the diagonals add the space diagonals' neighbours.
    assert len(e) > len(tet.edges_unique)
    assert np.all(e[:, 0] < e[:, 1])


def test_cache_round_trip(tmp_path, monkeypatch):
    monkeypatch.setenv("PG_CACHE_DIR", str(tmp_path))
    mesh = trimesh.creation.box((0.04, 0.05, 0.06))
    first = offset_surface(mesh, OFFSET, max_vertices=600, mc_voxel=0.002)
    assert first.build_s > 0 and list(tmp_path.glob("surface-*.npz"))
    second = offset_surface(mesh, OFFSET, max_vertices=600, mc_voxel=0.002)
    assert second.build_s == 0.0
    np.testing.assert_array_equal(first.table, second.table)
    np.testing.assert_array_equal(first.faces, second.faces)
    # Another offset is another entry.
    third = offset_surface(mesh, 0.003, max_vertices=600, mc_voxel=0.002)
    assert third.build_s > 0
    assert cache_dir() == tmp_path


def test_a_cavity_whose_narrow_mouth_the_offset_closes_is_not_part_of_the_surface():
    """A block with a spherical cavity (radius 8 mm) reached through a 2 mm channel: the 2 mm offset closes
    the channel and the cavity would stay as an inner shell no path from outside can reach."""
    block = trimesh.creation.box([0.04, 0.04, 0.04])
    cavity = trimesh.creation.icosphere(subdivisions=3, radius=0.008)
    channel = trimesh.creation.cylinder(radius=0.001, height=0.03, sections=24)
    channel.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    channel.apply_translation([0.015, 0, 0])
    part = trimesh.boolean.difference(
        [block, trimesh.boolean.union([cavity, channel], engine="manifold")], engine="manifold"
    )
    assert len(part.split(only_watertight=False)) == 1 and part.volume < 0.04**3 - 2e-6  # one solid, hollow
    surface = offset_surface(part, 0.002, max_vertices=1500, use_cache=False)
    assert np.all(np.isfinite(surface.table))
    assert len(surface.mesh.split(only_watertight=False)) == 1
    assert np.linalg.norm(surface.vertices, axis=1).min() > 0.02  # only the outside, 2 mm off the faces
