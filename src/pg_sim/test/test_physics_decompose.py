"""Convex pieces of meshes: the gripper's inner boxes, the object's surface prisms, the pads' pieces, the cache,
and the physics block written into a record."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh

from pg_core.cache import cache_dir
from pg_sim.physics import decompose
from pg_sim.physics.record_io import write_physics_block


@pytest.fixture(autouse=True)
def private_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("PG_CACHE_DIR", str(tmp_path / "cache"))


def notched_block() -> trimesh.Trimesh:
    """A 40 x 30 x 20 mm block with a 10 mm wide, 10 mm deep notch through it along y (non-convex), metres."""
    return trimesh.creation.box(extents=(0.04, 0.03, 0.02)).difference(
        trimesh.creation.box(
            extents=(0.01, 0.04, 0.02), transform=trimesh.transformations.translation_matrix((0, 0, 0.01))
        )
    )


def test_voxel_boxes_lie_inside_the_mesh_and_fill_it_to_within_a_cell():
    mesh = notched_block()
    pitch = 0.002
    boxes = decompose.voxel_boxes(mesh, pitch)
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    points = (boxes[:, None, :3] + corners[None] * boxes[:, None, 3:] * 0.999).reshape(-1, 3)
    assert mesh.contains(points).all(), "a box stands outside the mesh"
    volume = float(np.prod(2 * boxes[:, 3:], axis=1).sum())
    assert mesh.volume * 0.7 < volume <= mesh.volume * (1 + 1e-9)
    assert len(boxes) < 40, "the cells were not merged into boxes"
    # The notch stays open: no box reaches into it.
    in_notch = (np.abs(boxes[:, 0]) + boxes[:, 3] > 0.005 + 1e-9) & (np.abs(boxes[:, 0]) - boxes[:, 3] < 0.005 - 1e-9)
    assert not np.any(in_notch & (boxes[:, 2] + boxes[:, 5] > 1e-9)), "a box fills the notch"


def test_keep_out_leaves_the_cells_next_to_a_pad_empty_and_the_cache_repeats_the_result():
    mesh = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    pad = np.array([[0.015, -0.005, -0.005], [0.02, 0.005, 0.005]])
    first = decompose.voxel_boxes(mesh, 0.004, keep_out=[pad])
    lower, upper = first[:, :3] - first[:, 3:], first[:, :3] + first[:, 3:]
    grown_lower, grown_upper = pad[0] - 0.004, pad[1] + 0.004
    overlap = np.all((upper > grown_lower + 1e-9) & (lower < grown_upper - 1e-9), axis=1)
    assert not overlap.any(), "a body box overlaps the pad's region"
    again = decompose.voxel_boxes(mesh, 0.004, keep_out=[pad])
    np.testing.assert_array_equal(first, again)
    assert list((cache_dir() / "physics").glob("boxes-*.npz")), "nothing was cached"


def test_component_hulls_one_per_pad():
    pads = trimesh.util.concatenate(
        [
            trimesh.creation.box(extents=(0.008, 0.004, 0.008), transform=trimesh.transformations.translation_matrix(t))
            for t in ((0, 0, 0), (0.05, 0, 0))
        ]
    )
    assert len(decompose.component_hulls(pads)) == 2


def wedge(angle_deg: float) -> trimesh.Trimesh:
    """A prism 30 mm long (x) whose cross-section is an isosceles triangle with an apex angle ``angle_deg``
    (sharp edge along x at z = 0), 20 mm tall, metres."""
    half = 0.02 * np.tan(np.radians(angle_deg) / 2)
    section = np.array([[0.0, 0.0], [-half, 0.02], [half, 0.02]])
    vertices = np.array([[x, y, z] for x in (0.0, 0.03) for y, z in section])
    return trimesh.convex.convex_hull(vertices)


@pytest.mark.parametrize("mesh", [notched_block(), wedge(20.0), trimesh.creation.annulus(0.01, 0.02, 0.004)])
def test_surface_prisms_lie_inside_the_mesh_and_their_outer_faces_are_its_faces(mesh):
    prisms = decompose.surface_prisms(mesh)
    assert len(prisms) == len(mesh.faces)
    outer = np.array([prism[:3] for prism in prisms])
    np.testing.assert_allclose(np.sort(outer.reshape(-1, 3), axis=0), np.sort(mesh.triangles.reshape(-1, 3), axis=0))
    inner = np.vstack([prism[3:] for prism in prisms])
    # The inner corners lie inside, or within the minimum depth of the surface at a sharp edge.
    distance = trimesh.proximity.ProximityQuery(mesh).signed_distance(inner)  # positive inside
    assert distance.min() > -1.5 * decompose.PRISM_MIN_DEPTH, "a prism stands out of the mesh"
    depths = np.linalg.norm(np.vstack([prism[3:] - prism[:3] for prism in prisms]), axis=1)
    assert depths.max() <= decompose.PRISM_DEPTH + 1e-12
    # The annulus is 4 mm tall and its wall 10 mm thick: the prisms of its flat faces reach 40 % of the 4 mm
    # behind them, those of its curved walls the full depth.
    if len(mesh.faces) > 200:
        flat = np.abs(mesh.face_normals[:, 2]) > 0.99
        depth_of_face = depths.reshape(-1, 3).max(axis=1)
        np.testing.assert_allclose(depth_of_face[flat], 0.4 * 0.004, rtol=0.02)
        np.testing.assert_allclose(depth_of_face[~flat], decompose.PRISM_DEPTH, rtol=0.02)


def test_convex_pieces_of_a_convex_pad_is_its_hull_and_a_curved_seat_is_cut_until_it_hugs_the_pad():
    box_pad = trimesh.creation.box(extents=(0.008, 0.004, 0.008))
    (only,) = decompose.convex_pieces(box_pad)
    assert len(only) == 8
    # A pad seated on a 20 mm ball: a 10 x 10 x 4 mm block with the ball's cap taken out of its top face.
    seat = ball_seat()
    hull_gap = decompose.concavity(np.asarray(seat.vertices), np.asarray(seat.faces)).depth
    assert hull_gap > 1e-3, "the seat is not hollow enough for the test"
    pieces = decompose.convex_pieces(seat)
    assert 2 <= len(pieces) <= 2**decompose.PIECE_MAX_SPLITS
    ball_centre = np.array([0, 0, 0.002 + 0.01 - 0.0015])
    for piece in pieces:
        samples = trimesh.convex.convex_hull(piece).sample(500, seed=1)
        # No piece's hull reaches into the ball deeper than about the tolerance (what would push the object); it
        # is checked at ten points of each hull face, so a hull may stand a little further out between them.
        assert np.linalg.norm(samples - ball_centre, axis=1).min() > 0.01 - 1.5 * decompose.PIECE_GAP
    assert sum(trimesh.convex.convex_hull(piece).volume for piece in pieces) == pytest.approx(seat.volume, rel=0.1)


def ball_seat() -> trimesh.Trimesh:
    return trimesh.creation.box(extents=(0.01, 0.01, 0.004)).difference(
        trimesh.creation.icosphere(subdivisions=4, radius=0.01).apply_translation((0, 0, 0.002 + 0.01 - 0.0015))
    )


@pytest.mark.parametrize(
    "mesh", [notched_block(), ball_seat(), trimesh.creation.annulus(0.01, 0.02, 0.004), wedge(20.0)]
)
def test_concavity_is_the_deepest_of_all_its_points_measured_one_by_one(mesh):
    """The bounded search measures few points exactly; its answer is the one of measuring every point."""
    vertices, faces = np.asarray(mesh.vertices), np.asarray(mesh.faces)
    found = decompose.concavity(vertices, faces)
    hull = decompose.spatial.ConvexHull(vertices)
    points = np.einsum("pk,fkd->fpd", decompose._FACE_POINTS, vertices[hull.simplices]).reshape(-1, 3)
    nearest, distance, _ = trimesh.proximity.closest_point(trimesh.Trimesh(vertices, faces, process=False), points)
    deepest = int(np.argmax(distance))
    assert found.depth == distance[deepest]
    np.testing.assert_array_equal(found.deepest, nearest[deepest])


def test_the_pad_pieces_are_cached_and_read_back_the_same(monkeypatch):
    first = decompose.convex_pieces(ball_seat())
    assert list((cache_dir() / "physics").glob("pieces-*.npz")), "nothing was cached"
    monkeypatch.setattr(decompose, "_cut_pieces", lambda *args: pytest.fail("cut again despite the cache"))
    again = decompose.convex_pieces(ball_seat())
    assert len(again) == len(first) and all(np.array_equal(a, b) for a, b in zip(first, again, strict=True))


def test_the_physics_block_replaces_one_key_and_leaves_the_rest(tmp_path):
    record = {"success": True, "object": {"mesh": "object.stl"}, "physics": {"old": 1}}
    (tmp_path / "design.json").write_text(json.dumps(record))
    (tmp_path / "object.stl").write_bytes(b"solid")
    write_physics_block(tmp_path, {"pickups": 3})
    written = json.loads((tmp_path / "design.json").read_text())
    assert written == {"success": True, "object": {"mesh": "object.stl"}, "physics": {"pickups": 3}}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["design.json", "object.stl"]


def test_simulate_cli_takes_the_records_sim_parameters_then_the_options_and_refuses_a_missing_record(tmp_path, capsys):
    from pg_bringup.simulate_cli import main, sim_params

    params = sim_params({"parameters": {"sim": {"trials": 4, "floor_mu": 0.6}}}, trials=2, seed=None)
    assert (params.trials, params.floor_mu, params.seed) == (2, 0.6, 0)
    assert main([str(tmp_path / "nothing-here")]) == 2
    assert "pg simulate:" in capsys.readouterr().err
