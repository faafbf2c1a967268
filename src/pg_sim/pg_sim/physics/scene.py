"""A MuJoCo scene of three things: the floor, one kinematically driven carrier (the printed gripper on the
flange, or a tray or hook in the validation scenes) and one free body (the object).

Frames and units: the world is the robot's ``base_link`` (Z up, metres, kilograms, seconds, radians); the
carrier's frame is the flange ``tool0`` and the free body's frame is the object's mesh frame, so the parts of
each are given in those frames.

**The carrier is kinematic.** It is a heavy free body (100 kg, gravity compensated) whose position and
velocity are overwritten before every step with the pose the arm's trajectory puts the flange in and the
velocity that takes it to the next pose one step later. The contact solver therefore sees the gripper
moving at the arm's real velocity (friction drags the object along, as on the real arm), and the object's
reaction cannot move it: the UR5 tracks its trajectory within a fraction of a millimetre under a few
newtons, which is what the paper's moveJ experiments relied on. The arm's own links are not in the scene:
the design's verification checks their clearance from the object and the floor along the same
trajectory (``verification.arm_clearance``), so they cannot take part in the contact.

**Collisions**: object–floor and object–carrier only. Carrier–floor contacts are left out: a kinematic
carrier cannot be stopped by the floor, so such a contact would only cost solver time (the verification
checks the gripper's floor clearance).

**Contact model**: elliptic friction cones with sliding friction only (condim 3), ``impratio`` 10 so that
friction is as stiff as the normal direction, and a few no-slip iterations that remove the creep a soft
friction constraint otherwise lets through below the friction limit (without them a box on an incline at
80 % of atan(mu) creeps millimetres per second). The friction of a contact is the carrier's or the floor's
part (they have priority over the free body), so the pads act at their own coefficient whatever the object.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field

import mujoco
import numpy as np

GRAVITY = 9.81  # m/s²
CARRIER_MASS = 100.0  # kg: heavy, so the contact solve barely moves it within one step
CARRIER_INERTIA = 10.0  # kg·m² about each axis
IMPRATIO = 10.0
NOSLIP_ITERATIONS = 4
# Bits of contype/conaffinity: a pair collides when one's contype meets the other's conaffinity.
FLOOR_BIT, OBJECT_BIT, CARRIER_BIT = 1, 2, 4


@dataclass(frozen=True)
class Part:
    """One convex geom: a box (``center``, ``half_size``) or a convex hull (``vertices``), in its body's frame,
    with its sliding friction coefficient ``mu``; ``kind`` names what it is ("body", "pad", ...)."""

    mu: float
    kind: str = "body"
    center: tuple[float, float, float] | None = None
    half_size: tuple[float, float, float] | None = None
    vertices: np.ndarray | None = None


def box(center, half_size, mu: float, kind: str = "body") -> Part:
    """A box part: ``center`` and ``half_size`` (m) in the body frame, axes along the body's."""
    return Part(mu=mu, kind=kind, center=tuple(map(float, center)), half_size=tuple(map(float, half_size)))


def hull(vertices: np.ndarray, mu: float, kind: str = "body") -> Part:
    """A convex part: the hull of ``vertices`` (K, 3) m in the body frame."""
    return Part(mu=mu, kind=kind, vertices=np.asarray(vertices, dtype=float).reshape(-1, 3))


@dataclass
class FreeBody:
    """The object: its parts (their friction is unused, see the module), mass (kg), centre of mass (m) and
    inertia about it ((3, 3) kg·m²), both in the body frame, and its initial pose (4×4, world).

    ``floor_parts``, when given, are what touches the floor instead of ``parts`` (which then touch the carrier
    only): the body's convex hull is exact against a plane, and one hull makes a few contacts where a shell of
    prisms makes one or more per face on it (162 for an orange at rest)."""

    parts: list[Part]
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    pose: np.ndarray = field(default_factory=lambda: np.eye(4))
    floor_parts: list[Part] | None = None


@dataclass
class SceneSpec:
    """What :func:`build_model` puts in the scene. ``floor_z``: height of the floor plane (m), None for no
    floor; ``carrier``: the kinematic parts (carrier frame); ``free``: the object."""

    carrier: list[Part]
    free: FreeBody
    floor_z: float | None = 0.0
    floor_mu: float = 0.4
    timestep: float = 0.002


def _fmt(values) -> str:
    return " ".join(f"{v:.9g}" for v in np.ravel(values))


def _geom_xml(part: Part, name: str, index: int, contype: int, conaffinity: int, priority: int) -> tuple[str, str]:
    """(asset XML, geom XML) of one part."""
    common = (
        f'name="{name}{index}" contype="{contype}" conaffinity="{conaffinity}" condim="3" '
        f'priority="{priority}" friction="{part.mu:.9g} 0.005 0.0001" density="0"'
    )
    if part.vertices is not None:
        mesh = f"{name}_mesh{index}"
        # The geoms have no mass (density 0); "shell" only spares thin prisms MuJoCo's minimum-volume check.
        asset = f'<mesh name="{mesh}" inertia="shell" vertex="{_fmt(part.vertices)}"/>'
        return asset, f'<geom type="mesh" mesh="{mesh}" {common}/>'
    return "", f'<geom type="box" pos="{_fmt(part.center)}" size="{_fmt(part.half_size)}" {common}/>'


def _quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).ravel())
    return quat


def model_xml(spec: SceneSpec) -> str:
    """The MJCF of the scene."""
    assets, carrier_geoms, free_geoms = [], [], []
    for index, part in enumerate(spec.carrier):
        asset, geom = _geom_xml(part, "carrier", index, CARRIER_BIT, 0, 1)
        assets.append(asset)
        carrier_geoms.append(geom)
    floor_parts = spec.free.floor_parts
    touches = CARRIER_BIT if floor_parts is not None else FLOOR_BIT | CARRIER_BIT
    for index, part in enumerate(spec.free.parts):
        asset, geom = _geom_xml(part, "object", index, 0, touches, 0)
        assets.append(asset)
        free_geoms.append(geom)
    for index, part in enumerate(floor_parts or []):
        asset, geom = _geom_xml(part, "object_floor", index, 0, FLOOR_BIT, 0)
        assets.append(asset)
        free_geoms.append(geom)
    inertia = np.asarray(spec.free.inertia, dtype=float)
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    floor = ""
    if spec.floor_z is not None:
        floor = (
            f'<geom name="floor" type="plane" size="0 0 1" pos="0 0 {spec.floor_z:.9g}" contype="{FLOOR_BIT}" '
            f'conaffinity="0" condim="3" priority="1" friction="{spec.floor_mu:.9g} 0.005 0.0001"/>'
        )
    pose = spec.free.pose
    newline = "\n      "
    return f"""<mujoco model="pg_physics">
  <compiler angle="radian" boundmass="1e-6" boundinertia="1e-12"/>
  <option timestep="{spec.timestep:.9g}" gravity="0 0 {-GRAVITY}" cone="elliptic" impratio="{IMPRATIO}"
          noslip_iterations="{NOSLIP_ITERATIONS}" integrator="implicitfast"/>
  <size memory="256M"/>
  <asset>
    {newline.join(a for a in assets if a)}
  </asset>
  <worldbody>
    {floor}
    <body name="carrier" gravcomp="1">
      <freejoint name="carrier"/>
      <inertial pos="0 0 0" mass="{CARRIER_MASS}" diaginertia="{CARRIER_INERTIA} {CARRIER_INERTIA} {CARRIER_INERTIA}"/>
      {newline.join(carrier_geoms)}
    </body>
    <body name="object" pos="{_fmt(pose[:3, 3])}" quat="{_fmt(_quat_wxyz(pose[:3, :3]))}">
      <freejoint name="object"/>
      <inertial pos="{_fmt(spec.free.com)}" mass="{spec.free.mass:.9g}" fullinertia="{_fmt(full)}"/>
      {newline.join(free_geoms)}
    </body>
  </worldbody>
</mujoco>
"""


def pose_matrix(position: np.ndarray, quat_wxyz: np.ndarray) -> np.ndarray:
    """4×4 pose from a position and a MuJoCo (w, x, y, z) quaternion."""
    matrix = np.eye(4)
    rotation = np.empty(9)
    mujoco.mju_quat2Mat(rotation, np.asarray(quat_wxyz, dtype=float))
    matrix[:3, :3] = rotation.reshape(3, 3)
    matrix[:3, 3] = position
    return matrix


def rotation_log(rotation: np.ndarray) -> np.ndarray:
    """Rotation vector (axis × angle, rad) of a 3×3 rotation."""
    quat = _quat_wxyz(rotation)
    velocity = np.empty(3)
    mujoco.mju_quat2Vel(velocity, quat, 1.0)
    return velocity


class Simulation:
    """The compiled scene and its state. Drive it with :meth:`drive` (the carrier's pose now and one step
    later) and :meth:`step`; :meth:`save`/:meth:`restore` copy the whole integration state, so a run
    restored from a saved state repeats bit for bit."""

    def __init__(self, spec: SceneSpec) -> None:
        self.spec = spec
        self.model = mujoco.MjModel.from_xml_string(model_xml(spec))
        self.data = mujoco.MjData(self.model)
        self.timestep = float(self.model.opt.timestep)
        self.carrier_qpos = self.model.jnt_qposadr[self.model.joint("carrier").id]
        self.carrier_qvel = self.model.jnt_dofadr[self.model.joint("carrier").id]
        self.object_qpos = self.model.jnt_qposadr[self.model.joint("object").id]
        self.object_qvel = self.model.jnt_dofadr[self.model.joint("object").id]
        self.carrier_body = self.model.body("carrier").id
        self.object_body = self.model.body("object").id
        self.floor_geom = self.model.geom("floor").id if spec.floor_z is not None else -1
        self._state_kind = mujoco.mjtState.mjSTATE_INTEGRATION
        self._state_size = mujoco.mj_stateSize(self.model, self._state_kind)
        self.initial = self.save()

    def clone(self) -> Simulation:
        """An independent copy (its own model and data) at the initial state: what another thread steps."""
        other = copy.copy(self)
        other.model = copy.deepcopy(self.model)
        other.data = mujoco.MjData(other.model)
        other.restore(self.initial)
        return other

    def save(self) -> np.ndarray:
        """The full integration state (time, positions, velocities, warm start, ...)."""
        state = np.empty(self._state_size)
        mujoco.mj_getState(self.model, self.data, state, self._state_kind)
        return state

    def restore(self, state: np.ndarray) -> None:
        mujoco.mj_setState(self.model, self.data, state, self._state_kind)
        mujoco.mj_forward(self.model, self.data)

    def set_floor(self, enabled: bool) -> None:
        """Turn the floor's contacts on or off (the roll and tilt tests happen in the air)."""
        if self.floor_geom >= 0:
            self.model.geom_contype[self.floor_geom] = FLOOR_BIT if enabled else 0

    def place_object(self, pose: np.ndarray) -> None:
        """Put the object at ``pose`` (4×4, world) at rest."""
        self.data.qpos[self.object_qpos : self.object_qpos + 3] = pose[:3, 3]
        self.data.qpos[self.object_qpos + 3 : self.object_qpos + 7] = _quat_wxyz(pose[:3, :3])
        self.data.qvel[self.object_qvel : self.object_qvel + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def drive(self, pose_now: np.ndarray, pose_next: np.ndarray) -> None:
        """Put the carrier at ``pose_now`` with the velocity that brings it to ``pose_next`` in one step."""
        qpos, qvel = self.carrier_qpos, self.carrier_qvel
        self.data.qpos[qpos : qpos + 3] = pose_now[:3, 3]
        self.data.qpos[qpos + 3 : qpos + 7] = _quat_wxyz(pose_now[:3, :3])
        # A free joint's linear velocity is in world axes and its angular velocity in the body's own axes.
        self.data.qvel[qvel : qvel + 3] = (pose_next[:3, 3] - pose_now[:3, 3]) / self.timestep
        relative = pose_now[:3, :3].T @ pose_next[:3, :3]
        self.data.qvel[qvel + 3 : qvel + 6] = rotation_log(relative) / self.timestep

    def step(self) -> None:
        mujoco.mj_step(self.model, self.data)

    @property
    def time(self) -> float:
        return float(self.data.time)

    def object_pose(self) -> np.ndarray:
        """4×4 pose of the object's frame in the world."""
        qpos = self.object_qpos
        return pose_matrix(self.data.qpos[qpos : qpos + 3], self.data.qpos[qpos + 3 : qpos + 7])

    def carrier_pose(self) -> np.ndarray:
        qpos = self.carrier_qpos
        return pose_matrix(self.data.qpos[qpos : qpos + 3], self.data.qpos[qpos + 3 : qpos + 7])

    def carrier_contacts(self) -> int:
        """Number of active contacts between the object and the carrier."""
        count = 0
        for index in range(self.data.ncon):
            contact = self.data.contact[index]
            bodies = {self.model.geom_bodyid[contact.geom1], self.model.geom_bodyid[contact.geom2]}
            if bodies == {self.carrier_body, self.object_body}:
                count += 1
        return count


def boxes_free_body(boxes: np.ndarray, density: float, pose: np.ndarray, mu: float = 0.5) -> FreeBody:
    """A free body made of disjoint solid boxes, rows (centre xyz, half-size xyz) m in the body frame, of
    uniform ``density`` (kg/m³): its mass, centre of mass and inertia summed exactly over the boxes."""
    boxes = np.asarray(boxes, dtype=float).reshape(-1, 6)
    centres, halves = boxes[:, :3], boxes[:, 3:]
    masses = density * np.prod(2 * halves, axis=1)
    mass = float(masses.sum())
    com = (masses[:, None] * centres).sum(axis=0) / mass
    inertia = np.zeros((3, 3))
    for centre, half, box_mass in zip(centres, halves, masses, strict=True):
        a, b, c = 2 * half
        own = box_mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
        offset = centre - com  # parallel-axis theorem
        inertia += own + box_mass * (offset @ offset * np.eye(3) - np.outer(offset, offset))
    parts = [box(row[:3], row[3:], mu) for row in boxes]
    return FreeBody(parts=parts, mass=mass, com=com, inertia=inertia, pose=pose)


def box_free_body(half_size, mass: float, pose: np.ndarray, mu: float = 0.5) -> FreeBody:
    """A solid box of uniform density and ``mass`` (kg), centred on its frame."""
    half = np.asarray(half_size, dtype=float)
    density = mass / float(np.prod(2 * half))
    return boxes_free_body(np.concatenate([np.zeros(3), half]), density, pose, mu)
