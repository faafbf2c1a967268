"""The pickup protocol on a small design built here: a block with a square tunnel, lifted by a peg that the
arm slides into the tunnel. The same design with the gripper replaced by its mount plate alone must fail,
and the same seed must give the same numbers."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import trimesh

from pg_core.params import SimParams, TopoptParams
from pg_sim.physics.design import Design, mount_plate_parts
from pg_sim.physics.protocol import PickupRun, simulate_design
from pg_sim.physics.scene import SceneSpec, box, boxes_free_body

RATE = 125.0  # Hz, the samples of the flange path
HOLE_Z = 0.04  # m: height of the tunnel's axis above the floor
# Tool axis horizontal along +y: columns are tool0's x, y, z in the world.
TOOL_FORWARD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
# The block (object frame: bottom centre): 60 x 60 x 65 mm with a 20 x 20 mm tunnel along y at HOLE_Z.
BLOCK = np.array(
    [
        [0.0, 0.0, 0.015, 0.03, 0.03, 0.015],  # below the tunnel
        [0.0, 0.0, 0.0575, 0.03, 0.03, 0.0075],  # above it
        [-0.02, 0.0, HOLE_Z, 0.01, 0.03, 0.01],  # its walls
        [0.02, 0.0, HOLE_Z, 0.01, 0.03, 0.01],
    ]
)
BLOCK_Y = 0.6  # m: the block's centre in front of the robot


def flange_path() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times, flange poses, phases): approach and insert along +y until the peg spans the tunnel, then a
    10 cm lift, at the control rate."""
    segments = [("approach", (0.40, 0.0), (0.45, 0.0), 0.5), ("insert", (0.45, 0.0), (0.52, 0.0), 1.0)]
    segments.append(("lift", (0.52, 0.0), (0.52, 0.10), 1.0))
    times, poses, phases = [], [], []
    clock = 0.0
    for phase, (y0, z0), (y1, z1), duration in segments:
        count = round(duration * RATE)
        for index in range(count):
            # Smooth start and stop of each segment (cosine blend): no velocity jumps at the phase changes.
            blend = 0.5 - 0.5 * math.cos(math.pi * index / count)
            matrix = np.eye(4)
            matrix[:3, :3] = TOOL_FORWARD
            matrix[:3, 3] = (0.0, y0 + (y1 - y0) * blend, HOLE_Z + z0 + (z1 - z0) * blend)
            times.append(clock + index / RATE)
            poses.append(matrix)
            phases.append(phase)
        clock += duration
    matrix = poses[-1].copy()
    matrix[:3, 3] = (0.0, 0.52, HOLE_Z + 0.10)
    times.append(clock)
    poses.append(matrix)
    phases.append("lift")
    return np.array(times), np.array(poses), np.array(phases)


def tunnel_design() -> Design:
    times, poses, phases = flange_path()
    object_pose = np.eye(4)
    object_pose[1, 3] = BLOCK_Y
    outline = trimesh.creation.box(extents=(0.06, 0.06, 0.065))
    outline.apply_translation((0.0, 0.0, 0.0325))
    return Design(
        object_mesh=outline,
        object_pose=object_pose,
        object_mass=0.0,  # the scene's free body gives it
        floor_z=0.0,
        gripper_mesh=trimesh.Trimesh(),
        pads_mesh=trimesh.Trimesh(),
        voxel=0.002,
        pad_mu=0.5,
        body_mu=0.3,
        floor_mu=0.4,
        times=times,
        flange=poses,
        phases=phases,
    )


def scene(design: Design, with_peg: bool) -> SceneSpec:
    """The tunnel block (PLA, 0.19 kg) and the mount plate, with or without a 12 mm square peg along the
    tool axis, long enough to span the tunnel."""
    topopt = TopoptParams()
    carrier = mount_plate_parts(topopt.mount_diameter, topopt.mount_thickness, design.body_mu)
    if with_peg:
        carrier.append(box((0.0, 0.0, 0.064), (0.006, 0.006, 0.056), design.pad_mu, "pad"))
    block = boxes_free_body(BLOCK, 1240.0, design.object_pose)
    return SceneSpec(carrier=carrier, free=block, floor_z=0.0, floor_mu=design.floor_mu)


def test_the_peg_lifts_the_block_and_the_mount_plate_alone_does_not():
    design = tunnel_design()
    params = SimParams(trials=1)
    lifted = PickupRun(design, params, spec=scene(design, with_peg=True)).trial(0)
    assert lifted.success, lifted
    assert lifted.rise > 0.09 and lifted.drift < 0.001, lifted
    plate = PickupRun(design, params, spec=scene(design, with_peg=False)).trial(0)
    assert not plate.success, plate
    assert plate.reason == "slid out" and abs(plate.rise) < 0.001, plate


def test_trial_zero_keeps_its_moments_for_the_report():
    """Trial 0 records the object and flange at rest, halfway in, grasped, lifting, lifted and settled: the
    object where it was placed until the grasp, 9 cm up and carried with the flange by the end; a later trial
    keeps trial 0's frames."""
    design = tunnel_design()
    run = PickupRun(design, SimParams(trials=2), spec=scene(design, with_peg=True))
    assert run.trial(0).success
    frames = run.frames
    assert [frame.label for frame in frames] == ["at rest", "inserting", "grasped", "lifting", "lifted", "settled"]
    assert all(a.time < b.time for a, b in itertools.pairwise(frames))
    rest, grasped, lifted, settled = frames[0], frames[2], frames[4], frames[5]
    assert np.linalg.norm(rest.object_pose[:3, 3] - design.object_pose[:3, 3]) < 0.001
    assert np.linalg.norm(grasped.object_pose[:3, 3] - design.object_pose[:3, 3]) < 0.003
    assert settled.object_pose[2, 3] - rest.object_pose[2, 3] > 0.09
    carried = [np.linalg.inv(frame.flange) @ frame.object_pose for frame in (lifted, settled)]
    assert np.linalg.norm(carried[0][:3, 3] - carried[1][:3, 3]) < 0.001
    run.trial(1)
    assert run.frames == frames
    stored = simulate_design(design, SimParams(trials=1, tilt_rate=2.0), spec=scene(design, with_peg=True))
    record = stored.to_record()["pickup_frames"]
    assert [frame["label"] for frame in record][-1] == "settled"
    assert all(len(frame["flange_pose"]) == 7 and len(frame["object_pose"]) == 7 for frame in record)


def test_placement_errors_stay_in_their_bounds_and_trial_zero_is_exact():
    design = tunnel_design()
    params = SimParams(trials=1, place_xy=0.003, place_yaw=math.radians(3.0), seed=7)
    run = PickupRun(design, params, spec=scene(design, with_peg=True))
    assert run.placement(0) == (0.0, 0.0, 0.0)
    draws = np.array([run.placement(index) for index in range(1, 200)])
    assert np.all(np.abs(draws[:, :2]) <= 0.003) and np.all(np.abs(draws[:, 2]) <= math.radians(3.0))
    assert np.abs(draws[:, :2]).max() > 0.0025, "the draws do not cover their range"


def test_the_same_seed_gives_the_same_numbers_on_one_thread_or_several():
    """Three trials and the tests on one thread, then on three (each on its own copy of the model, in
    whatever order they finish): the same record, number for number."""
    design = tunnel_design()
    params = SimParams(trials=3, seed=11, tilt_rate=2.0, threads=1)
    first = simulate_design(design, params, spec=scene(design, with_peg=True)).to_record()
    threaded = SimParams(trials=3, seed=11, tilt_rate=2.0, threads=3)
    second = simulate_design(design, threaded, spec=scene(design, with_peg=True)).to_record()
    for result in (first, second):
        result.pop("wall_s")
        result.pop("decompose_s")
        result.pop("params")
    assert first == second
    assert first["pickups"] == 3 and first["roll_cw_deg"] == pytest.approx(360.0)
    other = simulate_design(design, SimParams(trials=3, seed=12, tilt_rate=2.0), spec=scene(design, with_peg=True))
    assert [t["dx"] for t in first["trials"]] != [t.dx for t in other.trials]
