"""The simulator against physics that has a known answer: Coulomb friction on an incline, an object
enclosed by a hook, an object resting on an open tray. Tiny scenes of boxes, a few seconds of simulated time
each, so they run in well under a second."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pg_core.params import SimParams
from pg_sim.physics.protocol import hold, leave_angle
from pg_sim.physics.scene import SceneSpec, Simulation, box, box_free_body, boxes_free_body

CUBE_HALF = 0.025  # m
CUBE_MASS = 0.2  # kg
# Tool axis horizontal along +y (the grasp keyframe's orientation): columns are tool0's x, y, z in the world.
TOOL_FORWARD = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def pose(rotation: np.ndarray | None = None, position=(0.0, 0.0, 0.0)) -> np.ndarray:
    matrix = np.eye(4)
    matrix[:3, :3] = np.eye(3) if rotation is None else rotation
    matrix[:3, 3] = position
    return matrix


def tray_scene(mu: float) -> tuple[Simulation, np.ndarray]:
    """A cube resting on a flat plate carried level at the world origin (top face at z = 0); the state after
    it settled."""
    plate = [box((0.0, 0.0, -0.005), (0.2, 0.2, 0.005), mu)]
    cube = box_free_body((CUBE_HALF,) * 3, CUBE_MASS, pose(position=(0.0, 0.0, CUBE_HALF)))
    sim = Simulation(SceneSpec(carrier=plate, free=cube, floor_z=None))
    hold(sim, np.eye(4), 0.1)
    return sim, sim.save()


def tilt_until_it_leaves(mu: float, **params) -> float:
    """Degrees the tray turned about its x axis when the cube's centre left its place by leave_distance."""
    sim, state = tray_scene(mu)
    settings = SimParams(**params)
    return math.degrees(leave_angle(sim, state, np.eye(4), np.zeros(3), settings, axis_in_flange=np.array([1.0, 0, 0])))


@pytest.mark.parametrize("mu", [0.3, 0.5, 0.8])
def test_a_box_on_a_slowly_tilted_plane_slides_at_atan_mu(mu):
    # 0.1 rad/s and a 0.5 mm slip: a box that starts to slide at atan(mu) has slipped that far within
    # about 0.8 degrees more tilt, so the measured angle lies in [atan(mu), atan(mu) + 1.5].
    angle = tilt_until_it_leaves(mu, tilt_rate=0.1, leave_distance=0.0005, max_angle=math.radians(60))
    expected = math.degrees(math.atan(mu))
    assert expected - 0.5 <= angle <= expected + 1.5, (angle, expected)


def test_a_cube_on_a_flat_tray_survives_a_small_tilt_and_falls_before_atan_mu_plus_a_margin():
    mu = 0.5
    small = tilt_until_it_leaves(mu, tilt_rate=0.1, leave_distance=0.02, max_angle=math.radians(10))
    assert small == pytest.approx(10.0), "the cube left the tray at a 10 degree tilt"
    angle = tilt_until_it_leaves(mu, tilt_rate=0.1, leave_distance=0.02, max_angle=2 * math.pi)
    # Sliding 2 cm from rest takes about 0.5 s (2.7 degrees at this rate) once the tilt passes atan(mu).
    assert math.degrees(math.atan(mu)) <= angle <= math.degrees(math.atan(mu)) + 5.0, angle


def ring_on_peg(end_stop: bool) -> tuple[Simulation, np.ndarray, np.ndarray]:
    """A square ring (20 mm hole, 0.1 kg) hung on an 8 mm square peg along the tool axis, the tool axis
    horizontal; with or without a stop at the peg's end. Returns the simulation, the settled state and the
    flange pose."""
    flange = pose(TOOL_FORWARD, (0.0, 0.0, 0.3))
    peg = [box((0.0, 0.0, 0.045), (0.004, 0.004, 0.035), 0.5), box((0.0, 0.0, 0.004), (0.03, 0.03, 0.004), 0.5)]
    if end_stop:
        peg.append(box((0.0, 0.0, 0.085), (0.015, 0.015, 0.005), 0.5))
    # Ring bars in the world x-z plane (the ring's frame is world-aligned), 8 mm thick along the peg.
    bars = np.array(
        [
            [0.0, 0.0, 0.015, 0.02, 0.004, 0.005],
            [0.0, 0.0, -0.015, 0.02, 0.004, 0.005],
            [-0.015, 0.0, 0.0, 0.005, 0.004, 0.01],
            [0.015, 0.0, 0.0, 0.005, 0.004, 0.01],
        ]
    )
    # The top bar's underside (0.01 above the ring's centre) 0.5 mm above the peg's top (0.004 above its axis).
    ring = boxes_free_body(bars, 1200.0, pose(position=(0.0, 0.045, 0.3 + 0.004 - 0.01 + 0.0005)))
    sim = Simulation(SceneSpec(carrier=peg, free=ring, floor_z=None))
    hold(sim, flange, 0.2)
    return sim, sim.save(), flange


def test_a_ring_hung_on_a_hook_survives_a_full_roll():
    sim, state, flange = ring_on_peg(end_stop=True)
    com = np.asarray(sim.spec.free.com)
    params = SimParams(tilt_rate=1.0, leave_distance=0.02)
    for direction in (1.0, -1.0):
        angle = leave_angle(sim, state, flange, com, params, axis_in_flange=np.array([0.0, 0.0, direction]))
        assert angle == pytest.approx(2 * math.pi), f"the ring left the hook at {math.degrees(angle):.0f} deg"
    # The same ring on the open peg slides off its end when the tool tilts forward: the leave test can fail.
    sim, state, flange = ring_on_peg(end_stop=False)
    angle = leave_angle(sim, state, flange, com, params, forward_tilt=True)
    assert angle < math.radians(90.0), math.degrees(angle)
