"""The paper's real-world protocol ("Real World Validation", Table 2), run in simulation on one design.

**Pickup trials.** ``sim.trials`` trials. Trial 0 places the object exactly as designed; trial i > 0 moves it
by dx, dy uniform within ±``sim.place_xy`` and turns it about the vertical through its centre of mass by a
yaw uniform within ±``sim.place_yaw``, drawn from ``numpy.random.default_rng([sim.seed, i])`` (the same seed
gives the same placements and, MuJoCo being deterministic on one thread, the same numbers). Each trial lets
the object settle on the floor for :data:`REST_TIME`, then runs the trajectory's approach, insert and lift
and holds the last pose for ``sim.settle_time``. The part of the approach before the gripper first comes
within :data:`NEAR_DISTANCE` plus the largest placement error of the object is not simulated: the object rests
and nothing touches it there.

A trial **succeeds** when, at the end, the object's centre of mass has risen by at least
:data:`RISE_FRACTION` of the flange's rise during the lift (well above the floor), and over the last second
(or the whole settle time, if shorter) no point of its bounding box moved more than ``sim.drift_tolerance``
relative to the flange. A failed trial gives one reason:

- ``dropped``: the object came up that far at some time during the lift or the hold, but not at the end;
- ``tipped``: when the lift began the object had turned more than :data:`TIP_ANGLE` from where it stood;
- ``pushed away``: when the lift began its centre of mass had moved more than :data:`PUSH_DISTANCE`
  horizontally (the insert pushed it instead of sliding under or into it);
- ``slid out``: it stood where it was placed when the lift began and did not come up, or it came up but was
  still moving relative to the gripper.

A trial stops early once the object is :data:`ABANDON_DISTANCE` away or :data:`ABANDON_ANGLE` turned before the
lift (the reason is already known).

**Post-grasp tests**, from the state at the end of trial 0 (the object seated as designed, lifted), floor
contacts off (the tests happen in the air): the flange turns at ``sim.tilt_rate`` about an axis through the
flange origin, up to ``sim.max_angle``, and the test records the angle at which the object left the gripper:
it has touched the gripper nowhere for :data:`LOST_TIME` (the angle is the one at its last contact), or its
centre of mass lies ``sim.leave_distance`` from where it sat in the flange frame (the full ``sim.max_angle``
when neither happens). Contact and the centre of mass rather than the outline, because an object that turns
or swings in its seat without leaving it (a ring on a hook) is still held.

The axes, as in the paper's Fig. "Post-grasp stability test":

- roll CW: about the flange axis ``tool0`` +z, i.e. clockwise seen from the arm looking out along the tool;
  reported positive, as the paper's CW column;
- roll CCW: about ``tool0`` -z; reported negative, as the paper's CCW column;
- forward tilt: about the horizontal axis z_tool × (-Z), which turns the tool's axis downward (``tool0`` +x
  when the tool points straight up or down); reported positive.

Angles in the result are degrees (as in Table 2); every other value is SI.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import Any

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from pg_core.params import SimParams
from pg_core.transforms import matrix_to_pose
from pg_sim.physics.design import Design, design_scene
from pg_sim.physics.scene import Part, SceneSpec, Simulation

REST_TIME = 0.2  # s on the floor before the arm moves: the soft contacts settle
RISE_FRACTION = 0.5
TIP_ANGLE = math.radians(10.0)
PUSH_DISTANCE = 0.005  # m
ABANDON_DISTANCE = 0.05  # m
ABANDON_ANGLE = math.radians(45.0)
CHECK_EVERY = 5  # steps between the checks of a post-grasp test (10 ms at 2 ms steps)
MIN_RISE = 0.01  # m: the rise demanded of the object is half of at least this much flange rise
LOST_TIME = 0.1  # s without any contact with the gripper: the object has left it (it fell 5 cm meanwhile)
NEAR_DISTANCE = 0.01  # m: closer than this (plus the placement error) the gripper's motion is simulated


@dataclass
class Trial:
    """One pickup trial: its placement error (m, m, rad), outcome and the measures behind it (m, rad)."""

    index: int
    dx: float
    dy: float
    dyaw: float
    success: bool
    reason: str  # "" on success
    rise: float  # centre of mass rise at the end
    drift: float  # largest bounding-box point motion relative to the flange over the last second
    moved_before_lift: float  # horizontal centre of mass motion when the lift began
    turned_before_lift: float  # rotation when the lift began
    sim_s: float


@dataclass
class PickupFrame:
    """A moment of trial 0 as the report draws it: its label, the simulated time from the trial's start (s),
    and the flange (tool0) and object poses then (4×4, base frame, m)."""

    label: str
    time: float
    flange: np.ndarray
    object_pose: np.ndarray

    def to_record(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "time_s": self.time,
            "flange_pose": matrix_to_pose(self.flange),
            "object_pose": matrix_to_pose(self.object_pose),
        }


@dataclass
class PhysicsResult:
    """The physics block of a design record (see :meth:`to_record`)."""

    trials: list[Trial]
    roll_cw_deg: float | None
    roll_ccw_deg: float | None
    tilt_deg: float | None
    sim_s: float
    wall_s: float
    decompose_s: float
    params: dict[str, Any]
    model: dict[str, Any] = field(default_factory=dict)
    frames: list[PickupFrame] = field(default_factory=list)

    @property
    def pickups(self) -> int:
        return sum(trial.success for trial in self.trials)

    @property
    def nominal_success(self) -> bool:
        return bool(self.trials) and self.trials[0].success

    def to_record(self) -> dict[str, Any]:
        """Plain JSON data for ``design.json``'s ``physics`` block."""
        return {
            "pickups": self.pickups,
            "trials_run": len(self.trials),
            "nominal_success": self.nominal_success,
            "roll_cw_deg": self.roll_cw_deg,
            "roll_ccw_deg": self.roll_ccw_deg,
            "tilt_deg": self.tilt_deg,
            "trials": [asdict(trial) for trial in self.trials],
            "sim_s": self.sim_s,
            "wall_s": self.wall_s,
            "decompose_s": self.decompose_s,
            "thresholds": {
                "rise_fraction": RISE_FRACTION,
                "tip_angle_rad": TIP_ANGLE,
                "push_distance_m": PUSH_DISTANCE,
                "drift_tolerance_m": self.params.get("drift_tolerance"),
                "leave_distance_m": self.params.get("leave_distance"),
            },
            "params": self.params,
            "model": self.model,
            "pickup_frames": [frame.to_record() for frame in self.frames],
        }


def sample_path(times: np.ndarray, poses: np.ndarray, timestep: float) -> np.ndarray:
    """The flange poses (M, 4, 4) every ``timestep`` from ``times[0]`` to ``times[-1]``: positions
    interpolated linearly and rotations by slerp between the given samples."""
    grid = np.arange(times[0], times[-1] + 0.5 * timestep, timestep)
    grid = np.clip(grid, times[0], times[-1])
    unique_times, first = np.unique(times, return_index=True)
    poses = poses[first]
    out = np.tile(np.eye(4), (len(grid), 1, 1))
    if len(unique_times) == 1:
        out[:] = poses[0]
        return out
    for axis in range(3):
        out[:, axis, 3] = np.interp(grid, unique_times, poses[:, axis, 3])
    out[:, :3, :3] = Slerp(unique_times, Rotation.from_matrix(poses[:, :3, :3]))(grid).as_matrix()
    return out


def rotation_about(axis: np.ndarray, pivot: np.ndarray, angle: float) -> np.ndarray:
    """4×4 rotation by ``angle`` (rad) about the line through ``pivot`` along ``axis`` (world)."""
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_rotvec(np.asarray(axis) / np.linalg.norm(axis) * angle).as_matrix()
    matrix[:3, 3] = pivot - matrix[:3, :3] @ pivot
    return matrix


def box_corners(mesh_bounds: np.ndarray) -> np.ndarray:
    """The 8 corners (8, 4) homogeneous of an axis-aligned box given as (2, 3) bounds."""
    lower, upper = mesh_bounds
    corners = np.array(
        [[x, y, z, 1.0] for x in (lower[0], upper[0]) for y in (lower[1], upper[1]) for z in (lower[2], upper[2])]
    )
    return corners


def corner_motion(corners: np.ndarray, pose_a: np.ndarray, pose_b: np.ndarray) -> float:
    """Largest distance (m) a corner moves between two poses of its body."""
    return float(np.max(np.linalg.norm((corners @ (pose_a - pose_b).T)[:, :3], axis=1)))


def turned_angle(rotation_a: np.ndarray, rotation_b: np.ndarray) -> float:
    """Angle (rad) of the rotation between two orientations."""
    cosine = (np.trace(rotation_a.T @ rotation_b) - 1.0) / 2.0
    return float(math.acos(min(1.0, max(-1.0, cosine))))


def perturbed_pose(pose: np.ndarray, com: np.ndarray, dx: float, dy: float, dyaw: float) -> np.ndarray:
    """``pose`` moved by (dx, dy) and turned by ``dyaw`` about the vertical through its centre of mass
    (``com`` in the object frame)."""
    centre = pose[:3, :3] @ com + pose[:3, 3]
    moved = rotation_about(np.array([0.0, 0.0, 1.0]), centre, dyaw) @ pose
    moved[:2, 3] += (dx, dy)
    return moved


class PickupRun:
    """Simulates one design: the scene compiled once, every trial restarted from the same initial state."""

    def __init__(
        self,
        design: Design,
        params: SimParams | None = None,
        carrier: list[Part] | None = None,
        spec: SceneSpec | None = None,
    ) -> None:
        """``carrier`` replaces the gripper's collision parts; ``spec`` the whole scene (its free body is then
        the object, and ``design.object_mesh`` only gives its bounds)."""
        self.design = design
        self.params = params or SimParams()
        started = time.perf_counter()
        self.spec: SceneSpec = spec if spec is not None else design_scene(design, self.params, carrier)
        self.decompose_s = time.perf_counter() - started
        self.sim = Simulation(self.spec)
        self.path = sample_path(design.times, design.flange, self.sim.timestep)
        self.lift_index = round(float(design.lift_start() - design.times[0]) / self.sim.timestep)
        self.lift_index = min(max(self.lift_index, 0), len(self.path) - 1)
        self.corners = box_corners(design.object_mesh.bounds)
        self.com = np.asarray(self.spec.free.com, dtype=float)
        self.lifted_state: np.ndarray | None = None  # the state at the end of trial 0, when it succeeded
        self.frames: list[PickupFrame] = []  # trial 0 at its moments (see frame_steps)
        self._sim_times: list[float] = []  # simulated seconds of each trial and test, in the order they ended
        self._sim_time_lock = threading.Lock()
        self.start_index = self._first_near_index()

    def _first_near_index(self) -> int:
        """The first sample of the path at which the gripper comes within :data:`NEAR_DISTANCE` plus the
        largest placement error of the object as designed (the trials start their motion there, a few
        checks earlier): before it nothing touches the object, which rests, so simulating it changes
        nothing. Found with MuJoCo's own collision test, the gripper's geoms given that margin."""
        sim = self.sim
        radius = float(np.linalg.norm(self.design.object_mesh.extents)) / 2
        margin = NEAR_DISTANCE + math.sqrt(2) * self.params.place_xy + self.params.place_yaw * radius
        carrier_geoms = self.sim.model.geom_bodyid == sim.carrier_body
        saved = self.sim.model.geom_margin.copy()
        sim.model.geom_margin[carrier_geoms] = margin
        first = self.lift_index
        try:
            sim.restore(sim.initial)
            sim.place_object(self.design.object_pose)
            for index in range(0, self.lift_index, CHECK_EVERY):
                sim.drive(self.path[index], self.path[index])
                mujoco.mj_fwdPosition(sim.model, sim.data)
                if sim.carrier_contacts():
                    first = index
                    break
        finally:
            sim.model.geom_margin[:] = saved
            sim.restore(sim.initial)
        return max(0, first - CHECK_EVERY)

    def placement(self, index: int) -> tuple[float, float, float]:
        """(dx, dy, dyaw) of trial ``index``: zero for trial 0, else seeded uniform draws."""
        if index == 0:
            return 0.0, 0.0, 0.0
        rng = np.random.default_rng([self.params.seed, index])
        xy = rng.uniform(-self.params.place_xy, self.params.place_xy, size=2)
        yaw = rng.uniform(-self.params.place_yaw, self.params.place_yaw)
        return float(xy[0]), float(xy[1]), float(yaw)

    def _com_world(self, pose: np.ndarray) -> np.ndarray:
        return pose[:3, :3] @ self.com + pose[:3, 3]

    def trial(self, index: int, sim: Simulation | None = None) -> Trial:
        """Run pickup trial ``index`` (see the module for the protocol and the verdict) on ``sim`` (by default
        the run's own; another thread passes a :meth:`Simulation.clone`)."""
        sim = sim or self.sim
        path, params = self.path, self.params
        dx, dy, dyaw = self.placement(index)
        sim.restore(sim.initial)
        sim.set_floor(True)
        sim.place_object(perturbed_pose(self.design.object_pose, self.com, dx, dy, dyaw))
        start_time = sim.time
        hold(sim, path[self.start_index], REST_TIME)
        rest = sim.object_pose()
        frame_steps = self.frame_steps() if index == 0 else {}
        frames = [PickupFrame("at rest", sim.time - start_time, path[self.start_index], rest)] if index == 0 else []
        rest_com = self._com_world(rest)
        flange_rise = max(float(path[-1][2, 3] - path[self.lift_index][2, 3]), MIN_RISE)
        need_rise = RISE_FRACTION * flange_rise
        moved = turned = 0.0
        came_up = False
        abandoned = False
        hold_steps = round(params.settle_time / sim.timestep)
        window = round(min(1.0, params.settle_time) / sim.timestep)
        window_start: np.ndarray | None = None
        total = len(path) - 1 + hold_steps
        for step in range(self.start_index, total):
            k = min(step, len(path) - 1)
            sim.drive(path[k], path[min(k + 1, len(path) - 1)])
            sim.step()
            if step in frame_steps:
                frames.append(PickupFrame(frame_steps[step], sim.time - start_time, path[k], sim.object_pose()))
            if step % CHECK_EVERY and step not in (self.lift_index, total - window, total - 1):
                continue
            pose = sim.object_pose()
            com = self._com_world(pose)
            if com[2] - rest_com[2] >= need_rise:
                came_up = True
            if step < self.lift_index:
                moved = float(np.linalg.norm(com[:2] - rest_com[:2]))
                turned = turned_angle(rest[:3, :3], pose[:3, :3])
                if moved > ABANDON_DISTANCE or turned > ABANDON_ANGLE:
                    abandoned = True
                    if index == 0:
                        frames.append(PickupFrame("given up", sim.time - start_time, path[k], pose))
                    break
            elif step == self.lift_index:
                moved = float(np.linalg.norm(com[:2] - rest_com[:2]))
                turned = turned_angle(rest[:3, :3], pose[:3, :3])
            if step == total - window:
                window_start = np.linalg.inv(sim.carrier_pose()) @ pose
        final = sim.object_pose()
        rise = float(self._com_world(final)[2] - rest_com[2])
        drift = math.inf
        if window_start is not None and not abandoned:
            drift = corner_motion(self.corners, window_start, np.linalg.inv(sim.carrier_pose()) @ final)
        success = (not abandoned) and rise >= need_rise and drift <= params.drift_tolerance
        reason = ""
        if not success:
            if rise >= need_rise:
                reason = "slid out"  # up, but still moving relative to the gripper
            elif came_up:
                reason = "dropped"
            elif turned > TIP_ANGLE:
                reason = "tipped"
            elif moved > PUSH_DISTANCE:
                reason = "pushed away"
            else:
                reason = "slid out"
        elapsed = sim.time - start_time
        self._add_sim_time(elapsed)
        if index == 0:
            self.frames = frames
            if success:
                self.lifted_state = sim.save()
        return Trial(
            index=index,
            dx=dx,
            dy=dy,
            dyaw=dyaw,
            success=bool(success),
            reason=reason,
            rise=rise,
            drift=float(drift) if math.isfinite(drift) else -1.0,
            moved_before_lift=moved,
            turned_before_lift=turned,
            sim_s=elapsed,
        )

    def frame_steps(self) -> dict[int, str]:
        """The steps of a trial drawn as pickup frames, by label: halfway in, the grasp (the lift begins), the
        end of the lift and the end of the settle time."""
        last = len(self.path) - 1
        total = last + round(self.params.settle_time / self.sim.timestep)
        return {
            (self.start_index + self.lift_index) // 2: "inserting",
            self.lift_index: "grasped",
            (self.lift_index + last) // 2: "lifting",
            last: "lifted",
            total - 1: "settled",
        }

    def leave_angle(
        self, axis_in_flange: np.ndarray | None = None, forward_tilt: bool = False, sim: Simulation | None = None
    ) -> float:
        """Angle (rad) the flange turned, from the lifted state of trial 0, when the object left the gripper
        (``sim.max_angle`` when it stayed). ``axis_in_flange``: the rotation axis in tool0 axes; or
        ``forward_tilt`` for the axis that turns the tool downward (see the module)."""
        if self.lifted_state is None:
            raise RuntimeError("trial 0 did not lift the object: there is no lifted state to test from")
        return leave_angle(
            sim or self.sim,
            self.lifted_state,
            self.path[-1],
            self.com,
            self.params,
            axis_in_flange=axis_in_flange,
            forward_tilt=forward_tilt,
            on_time=self._add_sim_time,
        )

    def _add_sim_time(self, seconds: float) -> None:
        with self._sim_time_lock:
            self._sim_times.append(seconds)

    @property
    def sim_s(self) -> float:
        """Simulated seconds of the trials and tests run so far (an exactly rounded sum, whatever order the
        threads ended in)."""
        with self._sim_time_lock:
            return math.fsum(self._sim_times)


def hold(sim: Simulation, pose: np.ndarray, seconds: float) -> None:
    """Keep the carrier still at ``pose`` for ``seconds`` of simulated time (the free body settles)."""
    for _ in range(round(seconds / sim.timestep)):
        sim.drive(pose, pose)
        sim.step()


def tilt_axis(flange: np.ndarray) -> np.ndarray:
    """World axis of the forward tilt: z_tool × (-Z), or the tool's x axis when the tool is vertical."""
    axis = np.cross(flange[:3, 2], [0.0, 0.0, -1.0])
    if np.linalg.norm(axis) < 0.1:
        axis = flange[:3, 0]
    return axis / np.linalg.norm(axis)


def leave_angle(
    sim: Simulation,
    state: np.ndarray,
    flange: np.ndarray,
    com: np.ndarray,
    params: SimParams,
    axis_in_flange: np.ndarray | None = None,
    forward_tilt: bool = False,
    on_time=None,
) -> float:
    """Turn the carrier from ``state`` (its pose ``flange`` there) about an axis through the flange origin at
    ``params.tilt_rate`` until the free body has touched the carrier nowhere for :data:`LOST_TIME` (the angle
    of its last contact) or its centre of mass (``com``, its frame) lies ``params.leave_distance`` from where it
    was in the carrier's frame (the angle then); ``params.max_angle`` when neither happens. Floor contacts are
    off meanwhile."""
    sim.restore(state)
    sim.set_floor(False)
    axis = tilt_axis(flange) if forward_tilt else flange[:3, :3] @ np.asarray(axis_in_flange, dtype=float)
    pivot = flange[:3, 3]
    com_point = np.append(np.asarray(com, dtype=float), 1.0)
    reference = np.linalg.inv(sim.carrier_pose()) @ sim.object_pose() @ com_point
    step_angle = params.tilt_rate * sim.timestep
    steps = math.ceil(params.max_angle / step_angle)
    start = sim.time
    angle = params.max_angle
    last_contact_step = 0
    try:
        for step in range(steps):
            pose_now = rotation_about(axis, pivot, step * step_angle) @ flange
            pose_next = rotation_about(axis, pivot, (step + 1) * step_angle) @ flange
            sim.drive(pose_now, pose_next)
            sim.step()
            if step % CHECK_EVERY:
                continue
            if sim.carrier_contacts():
                last_contact_step = step
            elif (step - last_contact_step) * sim.timestep >= LOST_TIME:
                angle = (last_contact_step + 1) * step_angle
                break
            relative = np.linalg.inv(sim.carrier_pose()) @ sim.object_pose() @ com_point
            if np.linalg.norm(relative[:3] - reference[:3]) > params.leave_distance:
                angle = (step + 1) * step_angle
                break
    finally:
        sim.set_floor(True)
        if on_time is not None:
            on_time(sim.time - start)
    return float(angle)


POST_GRASP_TESTS = (  # (axis in tool0 axes or None, forward tilt, sign of the angle as Table 2 gives it)
    (np.array([0.0, 0.0, 1.0]), False, 1.0),
    (np.array([0.0, 0.0, -1.0]), False, -1.0),
    (None, True, 1.0),
)


def run_protocol(run: PickupRun, threads: int) -> tuple[list[Trial], tuple[float | None, ...]]:
    """The trials of ``run`` and its post-grasp angles (roll CW, roll CCW, tilt; degrees, None when trial 0
    failed), on ``threads`` copies of its simulation at once. Every trial and test restarts from a saved
    state and MuJoCo steps deterministically, so the numbers are those of one thread in order."""
    simulations: queue.SimpleQueue[Simulation] = queue.SimpleQueue()
    simulations.put(run.sim)
    for _ in range(max(1, threads) - 1):
        simulations.put(run.sim.clone())

    def on_a_simulation(task):
        simulation = simulations.get()
        try:
            return task(simulation)
        finally:
            simulations.put(simulation)

    def trial_task(index: int):
        return lambda simulation: run.trial(index, simulation)

    def test_task(axis: np.ndarray | None, forward_tilt: bool, sign: float):
        return lambda simulation: sign * math.degrees(run.leave_angle(axis, forward_tilt, simulation))

    threads = max(1, threads)
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="physics") as pool:
        count = run.params.trials
        nominal = pool.submit(on_a_simulation, trial_task(0)) if count else None
        # Beside trial 0 only as many trials as there are other threads: the tests, which wait for trial 0 and
        # take longest, are queued before the remaining trials so that no test runs alone at the end.
        early = min(threads - 1, max(count - 1, 0))
        others = [pool.submit(on_a_simulation, trial_task(index)) for index in range(1, 1 + early)]
        first = [nominal.result()] if nominal is not None else []
        tests = []
        if run.lifted_state is not None:
            tests = [pool.submit(on_a_simulation, test_task(*test)) for test in POST_GRASP_TESTS]
        others += [pool.submit(on_a_simulation, trial_task(index)) for index in range(1 + early, count)]
        trials = first + [future.result() for future in others]
        angles = tuple(future.result() for future in tests) if tests else (None, None, None)
    return trials, angles


def simulate_design(
    design: Design,
    params: SimParams | None = None,
    carrier: list[Part] | None = None,
    spec: SceneSpec | None = None,
) -> PhysicsResult:
    """The whole protocol on ``design``: ``sim.trials`` pickups, then the three post-grasp tests from trial 0's
    lifted state (None when trial 0 failed), ``sim.threads`` of them at once. ``carrier`` and ``spec`` as in
    :class:`PickupRun`."""
    params = params or SimParams()
    started = time.perf_counter()
    run = PickupRun(design, params, carrier, spec)
    trials, (cw, ccw, tilt) = run_protocol(run, params.threads)
    kinds = [part.kind for part in run.spec.carrier]
    return PhysicsResult(
        trials=trials,
        roll_cw_deg=cw,
        roll_ccw_deg=ccw,
        tilt_deg=tilt,
        sim_s=run.sim_s,
        wall_s=time.perf_counter() - started,
        decompose_s=run.decompose_s,
        params=asdict(params),
        model={
            "engine": f"mujoco {mujoco.__version__}",
            "timestep_s": run.sim.timestep,
            "gripper_boxes": kinds.count("body"),
            "pad_hulls": kinds.count("pad"),
            "object_hulls": len(run.spec.free.parts),
            "object_mass_kg": design.object_mass,
            "pad_mu": design.pad_mu,
            "body_mu": design.body_mu,
            "floor_mu": design.floor_mu,
        },
        frames=run.frames,
    )
