"""The contact filter judged with pg_traj's finger: tips on the offset surface, paths of the skeleton's clearance.

Analytic case: a bar on a stem (a table) whose underside is 12 mm or 30 mm above the floor. A finger tip under
the low bar (2 mm below it, 10 mm up) has no free room that a skeleton path can run in (it keeps 3.7 mm from
the object and 10.5 mm from the floor, as pg_traj's does): pg_traj finds no initial finger to it, though the
former filter (10 mm floor clearance, paths 1 mm from the object) took it. Under the high bar there is room.
"""

import dataclasses

import numpy as np
import pytest
import trimesh
from grasp_shapes import table

from pg_core.errors import ErrorCode, PgError
from pg_core.freespace import FreeSpace
from pg_core.params import Params, TopoptParams, TrajParams
from pg_core.scene import make_scene
from pg_core.transforms import invert, transform_points
from pg_grasp.pipeline import PATH_MARGIN, generate_candidates
from pg_grasp.sampling import (
    FingerModel,
    contact_filter,
    finger_tips,
    joined,
    sample_surface,
)

SMALL = dataclasses.replace(Params().grasp, n_points=400, n_candidates=3000, path_voxel=0.003, min_stable=0)
VOXEL = 0.002


@pytest.fixture(scope="module")
def low():
    return make_scene(table(0.012), Params().scene)


@pytest.fixture(scope="module")
def high():
    return make_scene(table(0.030), Params().scene)


def _underside(scene, points, normals):
    """Mask of the points (base frame) on the bar's underside."""
    z = transform_points(invert(scene.T_base_object), points)[:, 2]
    return (normals[:, 2] < -0.99) & (z > 0.011) & (z < 0.031)


def test_defaults_follow_the_trajectory_parameters():
    traj = TrajParams()
    assert FingerModel().offset == traj.offset and FingerModel().floor_clearance == traj.skeleton_floor_clearance
    topopt = TopoptParams()
    other = FingerModel.from_params(
        dataclasses.replace(traj, offset=0.004, skeleton_floor_clearance=0.02), dataclasses.replace(topopt, voxel=0.003)
    )
    assert (other.offset, other.floor_clearance) == (0.004, 0.02)
    assert FingerModel().bolt_keep_out == pytest.approx(topopt.bolt_head_diameter / 2 + topopt.voxel)
    assert other.bolt_keep_out == pytest.approx(topopt.bolt_head_diameter / 2 + 0.003)
    assert other.clearance == FingerModel().clearance
    # pg_traj's 2 mm grid: sqrt(3) mm clearance, lowest free layer 3 mm up.
    assert FingerModel().clearance == pytest.approx(np.sqrt(3) * 1e-3)
    assert FingerModel().floor_gap == pytest.approx(0.003)
    # On a grid of pg_traj's 2 mm voxels the end reaches as far as pg_traj joins a tip, 7.96 mm: its band
    # (sqrt(3) mm + half a diagonal + a quarter voxel from its offset surface) + 2 voxels; finer grids block
    # less deep and reach less far.
    box = trimesh.creation.box((0.02, 0.02, 0.02))
    reach = [
        FingerModel().end_reach(FingerModel().free_space(box, -0.05, voxel, 0.01, np.zeros((1, 3))))
        for voxel in (0.001, 0.002, 0.003)
    ]
    assert reach[1] == pytest.approx(2 * np.sqrt(3) * 1e-3 + 0.0005 + 0.004, abs=1e-6)
    assert reach[0] < reach[1] < reach[2]


def test_tips_lie_one_offset_out_or_walk_out_of_a_crease():
    box = trimesh.creation.box(bounds=[(0.0, 0.0, 0.0), (0.04, 0.04, 0.02)])
    wall = trimesh.creation.box(bounds=[(0.0, 0.0, 0.02), (0.005, 0.04, 0.04)])
    mesh = trimesh.boolean.union([box, wall], engine="manifold")
    up = np.array([[0.0, 0.0, 1.0]] * 3)
    # On the top face: far from the wall, 1 mm from it (the normal runs along the wall: no tip), and 2.5 mm from
    # it, where one offset out is 2.5 mm from the wall too.
    points = np.array([[0.03, 0.02, 0.02], [0.006, 0.02, 0.02], [0.0075, 0.02, 0.02]])
    tips, found = finger_tips(mesh, points, up, 0.002)
    np.testing.assert_array_equal(found, [True, False, True])
    np.testing.assert_allclose(tips[[0, 2]], points[[0, 2]] + 0.002 * up[[0, 2]])
    # A point on a side of a 3 mm wide notch: every step of the walk (1, 0.5 mm from the facing side) lies
    # nearer to it than 2 mm, and the walk stops at it rather than cross it: no tip. With a 1 mm offset there is.
    notch = trimesh.boolean.difference([box, trimesh.creation.box(bounds=[(0.01, -0.01, 0.01), (0.013, 0.05, 0.03)])])
    side = np.array([[0.013, 0.02, 0.015]])
    _, found = finger_tips(notch, side, np.array([[-1.0, 0.0, 0.0]]), 0.002)
    assert not found[0]
    _, found = finger_tips(notch, side, np.array([[-1.0, 0.0, 0.0]]), 0.001)
    assert found[0]
    # At a 135° crease (a 45° ramp rising from the top face) a point 0.3 mm from it lies (0.3 + h) / sqrt(2) from
    # the ramp at height h: 1.63 mm at one offset, 1.98 mm at 1.25 offsets, where its tip is.
    ramp = trimesh.convex.convex_hull(
        [(x, y, z) for x, z in ((0.0, 0.02), (0.005, 0.02), (0.0, 0.025)) for y in (0.0, 0.04)]
    )
    crease = trimesh.boolean.union([box, ramp], engine="manifold")
    point = np.array([[0.0053, 0.02, 0.02]])
    tips, found = finger_tips(crease, point, up[:1], 0.002)
    assert found[0]
    np.testing.assert_allclose(tips, point + 0.0025 * up[:1])


def test_the_end_of_a_path_must_leave_the_tip_outward():
    # A tip 2 mm under a slab, 10 mm in from its edge; the source above the slab sees it only around the edge.
    # The free room within reach lies below the tip's plane: it joins a tip facing down, not one facing up (whose
    # end segment would run through the 2 mm the offset surface fills).
    slab = trimesh.creation.box(bounds=[(0.0, 0.0, 0.02), (0.04, 0.04, 0.03)])
    source = np.array([0.02, 0.02, 0.045])
    space = FreeSpace(slab, floor_z=0.0, voxel=VOXEL, margin=0.02, clearance=0.001, include=source[None])
    field = space.from_source(source)
    tip = np.array([[0.03, 0.02, 0.018]])
    assert not space.visible(source[None], tip)[0]
    assert joined(field, tip, 0.008)[0] and field.connected(tip)[0]
    assert joined(field, tip, 0.008, np.array([[0.0, 0.0, -1.0]]))[0]
    assert not joined(field, tip, 0.008, np.array([[0.0, 0.0, 1.0]]))[0]
    assert not joined(field, tip, 1e-4)[0]  # no free voxel centre that close to the slab


def _masks(scene, samples, finger=None):
    finger = finger or FingerModel()
    field = finger.free_space(scene.mesh, scene.floor_z, VOXEL, PATH_MARGIN, scene.ffo[None]).from_source(scene.ffo)
    return contact_filter(samples, scene.mesh, scene.floor_z, 0.01, finger, field)


def test_filter_drops_the_low_slot_and_keeps_the_high_one(low, high):
    samples = sample_surface(low.mesh, 2000, np.random.default_rng(0))
    under = _underside(low, samples.points, samples.normals)
    assert under.sum() > 100
    # The former filter (paths 1 mm from the object, the floor itself as the limit) joins the low slot.
    ffo = low.ffo
    old = FreeSpace(low.mesh, low.floor_z, VOXEL, PATH_MARGIN, 0.001, include=ffo[None]).from_source(ffo)
    assert old.connected(samples.points[under]).mean() > 0.9
    masks = _masks(low, samples)
    # The tips, 10 mm up, clear the 7.5 mm floor clearance (all but those within 2 mm of the stem, which the
    # stem's offset surface covers), but no path reaches them.
    assert masks.tipped[under].mean() > 0.85 and not masks.connected[under].any()
    # Everything above the contact floor clearance that faces the flange stays.
    toward = (ffo - low.mesh.centroid) * [1.0, 1.0, 0.0]
    front = (samples.normals @ toward / np.linalg.norm(toward) > 0.99) & masks.above_floor
    assert front.sum() > 50 and masks.connected[front].all()

    samples = sample_surface(high.mesh, 2000, np.random.default_rng(0))
    under = _underside(high, samples.points, samples.normals)
    masks = _masks(high, samples)
    assert masks.connected[under].mean() > 0.85
    flat = under & masks.tipped
    np.testing.assert_allclose(masks.tips[flat], samples.points[flat] + 0.002 * samples.normals[flat])
    # A skeleton floor clearance above the tips (28 mm) drops the slot too.
    masks = _masks(high, samples, dataclasses.replace(FingerModel(), floor_clearance=0.029))
    assert not masks.tipped[under].any()


def test_candidates_only_hold_the_table_where_a_finger_gets_in(low, high):
    # Under the low bar there is nothing to hold the table by, and the message says which check dropped what.
    with pytest.raises(PgError) as err:
        generate_candidates(low, SMALL)
    assert err.value.code == ErrorCode.NO_STABLE_CANDIDATE
    assert "points_with_tip" in err.value.message and "points_connected" in err.value.message
    res = generate_candidates(high, SMALL)
    c = res.counts
    assert c["points"] >= c["points_above_floor"] >= c["points_with_tip"] >= c["points_connected"] > 3
    assert res.info["finger"] == dataclasses.asdict(FingerModel())
    contacts = np.concatenate([x.contacts for x in res.candidates])
    normals = np.concatenate([x.normals for x in res.candidates])
    assert _underside(high, contacts, normals).any()
    # The finger length runs to the tips: at least the straight distance to the farthest of them.
    for cand in res.candidates:
        tips = cand.contacts + FingerModel().offset * cand.normals
        assert cand.finger_length >= np.linalg.norm(tips - high.ffo, axis=1).max() - 1e-9


def test_a_finger_model_out_of_range_is_refused(high):
    for bad in ({"offset": -0.001}, {"floor_clearance": 2.0}, {"floor_gap": float("nan")}, {"clearance": -1.0}):
        with pytest.raises(PgError) as err:
            generate_candidates(high, SMALL, dataclasses.replace(FingerModel(), **bad))
        assert err.value.code == ErrorCode.BAD_PARAMETER
    with pytest.raises(PgError) as err:
        generate_candidates(high, SMALL, finger=TrajParams())
    assert err.value.code == ErrorCode.BAD_PARAMETER


def test_no_contact_left_names_the_finger_checks(high):
    # A skeleton floor clearance above the object (4.5 cm) leaves no tip.
    with pytest.raises(PgError) as err:
        generate_candidates(high, SMALL, dataclasses.replace(FingerModel(), floor_clearance=0.05))
    assert err.value.code == ErrorCode.NO_STABLE_CANDIDATE
    assert "points_with_tip 0" in err.value.message and "finger tip" in err.value.message


def test_no_contact_is_kept_in_a_bolt_column():
    """A wall standing across the tool axis in front of the flange: the points in front of the bolt heads (within
    a voxel of the head's radius, where pg_topopt keeps the body clear) are dropped, the rest of the wall kept."""
    from pg_core.flange import bolt_centres

    scene = make_scene(trimesh.creation.box((0.12, 0.01, 0.12)), Params().scene)
    samples = sample_surface(scene.mesh, 4000, np.random.default_rng(3))
    finger = FingerModel()
    masks = contact_filter(samples, scene.mesh, scene.floor_z, 0.01, finger, None, scene.T_base_flange)
    local = transform_points(invert(scene.T_base_flange), samples.points)
    axis = np.linalg.norm(local[:, None, :2] - bolt_centres(finger.bolt_circle)[None], axis=2).min(axis=1)
    assert not masks.off_bolts[axis < finger.bolt_keep_out].any()
    assert (axis < finger.bolt_keep_out).sum() > 20
    assert masks.off_bolts[masks.above_floor & (axis >= finger.bolt_keep_out)].all()
    assert not (masks.tipped & ~masks.off_bolts).any()
    # pg_topopt's column (its design grid's forced void, grown by half a voxel) holds every dropped point's voxel
    # centre within half a voxel: none of the points kept is in it.
    from pg_topopt.mount import MountSpec, clearance_mask

    voxel = Params().topopt.voxel
    spec = MountSpec.from_params(Params().topopt)
    kept = local[masks.off_bolts]
    near_kept = kept[None] + voxel / 2 * np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0]])[:, None]
    assert not clearance_mask(near_kept.reshape(-1, 3), spec, grow=voxel / 2).any()


@pytest.mark.parametrize("voxel", [0.0016, 0.0018, 0.002])
def test_a_tip_under_the_ceiling_of_a_tunnel_is_joined_whatever_the_grid(voxel):
    # A 25 mm tall, 30 mm wide tunnel into a block (the front key's); the source in front of it, above the
    # ceiling. pg_traj joins these tips; the free room under the ceiling begins up to 1.5 voxels past the grid's
    # band (7.8 mm down at 1.8 mm voxels), which the former end reach (1.1 voxels past it) missed.
    block = trimesh.creation.box(bounds=[(-0.045, 0.0, 0.0), (0.045, 0.08, 0.12)])
    tunnel = trimesh.creation.box(bounds=[(-0.015, -0.001, 0.055), (0.015, 0.055, 0.08)])
    mesh = trimesh.boolean.difference([block, tunnel], engine="manifold")
    source = np.array([0.0, -0.07, 0.084])
    finger = FingerModel()
    field = finger.free_space(mesh, 0.0, voxel, PATH_MARGIN, source[None]).from_source(source)
    xs, ys = np.meshgrid(np.linspace(-0.008, 0.008, 5), np.linspace(0.012, 0.045, 6))
    contacts = np.stack([xs.ravel(), ys.ravel(), np.full(xs.size, 0.08)], axis=1)
    down = np.tile([0.0, 0.0, -1.0], (len(contacts), 1))
    tips = contacts + finger.offset * down
    assert joined(field, tips, finger.end_reach(field.space), down).all()
