"""One design record as a physics scene: what :mod:`pg_sim.physics.protocol` simulates.

Read from a record folder (``design.json``, ``object.stl``, ``gripper.stl``, ``gripper_pads.stl``,
``trajectory.csv``), as written by the pipeline, including records written before the physics check existed:

- the **object**: ``object.stl`` (metres, object frame) placed at ``object.pose_in_base`` on the floor at
  ``parameters.scene.floor_z``; its mass is ``parameters.topopt.object_mass`` (what the gripper was designed
  to carry; the bench's manifest sets it from the object's volume and material), or its volume ×
  ``sim.object_density`` when the record has none; its centre of mass and inertia are those of the mesh at
  uniform density. Collision: :func:`pg_sim.physics.decompose.surface_prisms`.
- the **gripper**: ``gripper.stl`` and ``gripper_pads.stl`` (millimetres, ``tool0`` frame) fixed to the flange.
  The body collides as boxes inside it on a grid of half its design voxel (``gripper.voxel_mm``), the pads as
  convex pieces that hug them (:func:`pg_sim.physics.decompose.convex_pieces`), and the body's cells next to a
  pad are left to the pad.
- **friction**: the pads at ``grasp.mu``, the coefficient the grasp's stability was designed for (the paper
  prints them in a rubber-like material, TangoBlackPlus, for that reason); the printed body at ``sim.body_mu``
  (0.3: ABS or PLA on a plastic or painted part is 0.2-0.4); the floor at ``sim.floor_mu`` (0.4: a plastic
  part on a laminate or wooden table top, 0.3-0.5).
- the **motion**: ``trajectory.csv``'s joint positions (what the driver streams) through the UR5's forward
  kinematics (:class:`pg_core.robot.UR5`) give the flange pose at every sample; the phases approach, insert
  and lift are kept (the retreat carries the object away and is not part of the pickup).
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from pg_core.params import SimParams
from pg_core.robot import JOINT_NAMES, UR5
from pg_core.transforms import pose_to_matrix
from pg_sim.physics.decompose import component_hulls, convex_pieces, surface_prisms, voxel_boxes
from pg_sim.physics.scene import FreeBody, Part, SceneSpec, box, hull

PICKUP_PHASES = ("approach", "insert", "lift")
MM = 1e-3
# Collision cells per voxel edge of the body's design grid: inner boxes (see decompose.inside_cells) lose up to a
# cell of the surface, so the cells are finer than the design's voxels.
CELLS_PER_VOXEL = 2


class DesignError(ValueError):
    """A record folder that the physics check cannot read; the message says what is missing."""


@dataclass
class Design:
    """A design ready to simulate. Poses are 4×4 in the robot base frame; ``times`` (s) and ``flange`` (N, 4, 4)
    sample the pickup; ``phases`` (N,) names each sample's phase."""

    object_mesh: trimesh.Trimesh  # metres, object frame
    object_pose: np.ndarray
    object_mass: float  # kg
    floor_z: float  # m
    gripper_mesh: trimesh.Trimesh  # metres, tool0 frame
    pads_mesh: trimesh.Trimesh  # metres, tool0 frame
    voxel: float  # m: the body's grid
    pad_mu: float
    body_mu: float
    floor_mu: float
    times: np.ndarray
    flange: np.ndarray
    phases: np.ndarray

    def lift_start(self) -> float:
        """Time (s) at which the lift begins (the end of the motion when there is no lift phase)."""
        lifting = np.flatnonzero(self.phases == "lift")
        return float(self.times[lifting[0]] if len(lifting) else self.times[-1])


def _mesh(path: Path, scale: float) -> trimesh.Trimesh:
    if not path.is_file():
        raise DesignError(f"{path.name} is missing from {path.parent}")
    mesh = trimesh.load_mesh(path, process=True)
    mesh.apply_scale(scale)
    return mesh


def read_trajectory(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(times (N,) s, joint positions (N, 6) rad, phases (N,)) of a ``trajectory.csv``."""
    if not path.is_file():
        raise DesignError(f"{path.name} is missing from {path.parent}")
    with path.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    columns = [f"{name}_position" for name in JOINT_NAMES]
    if not rows or any(column not in rows[0] for column in ("time", "phase", *columns)):
        raise DesignError(f"{path} has no time, phase and joint position columns")
    times = np.array([float(row["time"]) for row in rows])
    joints = np.array([[float(row[column]) for column in columns] for row in rows])
    phases = np.array([row["phase"] for row in rows])
    return times, joints, phases


def _section(record: dict[str, Any], name: str) -> dict[str, Any]:
    value = record.get("parameters", {}).get(name, {})
    return value if isinstance(value, dict) else {}


def load_design(folder: str | Path, params: SimParams | None = None, robot: UR5 | None = None) -> Design:
    """The design of the record in ``folder`` (see the module for what is read and why)."""
    folder = Path(folder)
    params = params or SimParams()
    try:
        record = json.loads((folder / "design.json").read_text())
    except (OSError, ValueError) as exc:
        raise DesignError(f"cannot read {folder / 'design.json'}: {exc}") from exc
    try:
        pose = pose_to_matrix(np.asarray(record["object"]["pose_in_base"], dtype=float))
    except (KeyError, TypeError, ValueError) as exc:
        raise DesignError(f"{folder / 'design.json'} has no object.pose_in_base") from exc
    gripper = record.get("gripper") or {}
    object_mesh = _mesh(folder / "object.stl", 1.0)
    mass = _section(record, "topopt").get("object_mass")
    if not isinstance(mass, (int, float)) or mass <= 0:
        mass = abs(object_mesh.volume) * params.object_density
    times, joints, phases = read_trajectory(folder / "trajectory.csv")
    keep = np.isin(phases, PICKUP_PHASES)
    if not keep.any():
        raise DesignError(f"{folder / 'trajectory.csv'} has no approach, insert or lift samples")
    last = int(np.flatnonzero(keep)[-1]) + 1
    robot = robot or UR5()
    flange = robot.fk_batch(joints[:last])
    return Design(
        object_mesh=object_mesh,
        object_pose=pose,
        object_mass=float(mass),
        floor_z=float(_section(record, "scene").get("floor_z", 0.0)),
        gripper_mesh=_mesh(folder / str(gripper.get("mesh", "gripper.stl")), MM),
        pads_mesh=_mesh(folder / str(gripper.get("pads", "gripper_pads.stl")), MM),
        voxel=float(gripper.get("voxel_mm", 2.0)) * MM,
        pad_mu=float(_section(record, "grasp").get("mu", 0.5)),
        body_mu=params.body_mu,
        floor_mu=params.floor_mu,
        times=times[:last] - times[0],
        flange=flange,
        phases=phases[:last],
    )


def mesh_free_body(mesh: trimesh.Trimesh, mass: float, pose: np.ndarray) -> FreeBody:
    """The object as a free body: its surface prisms against the gripper and its hull against the floor,
    ``mass`` (kg) and the centre of mass and inertia of the mesh at the uniform density that gives that mass
    (object frame)."""
    volume = abs(float(mesh.volume))
    if volume <= 0:
        raise DesignError("the object mesh encloses no volume")
    properties = mesh.mass_properties  # at density 1: mass = volume
    inertia = np.asarray(properties["inertia"], dtype=float) * (mass / volume)
    parts = [hull(vertices, 0.0, "object") for vertices in surface_prisms(mesh)]
    return FreeBody(
        parts=parts,
        mass=mass,
        com=np.asarray(properties["center_mass"], dtype=float),
        inertia=inertia,
        pose=pose,
        floor_parts=[hull(np.asarray(mesh.convex_hull.vertices), 0.0, "object")],
    )


def gripper_parts(design: Design) -> list[Part]:
    """The gripper's collision parts in the tool0 frame: the pads' convex pieces and the body's voxel boxes."""
    pads = component_hulls(design.pads_mesh)
    boxes = voxel_boxes(design.gripper_mesh, design.voxel / CELLS_PER_VOXEL, keep_out=pads)
    parts = [hull(vertices, design.pad_mu, "pad") for vertices in convex_pieces(design.pads_mesh)]
    parts += [box(row[:3], row[3:], design.body_mu, "body") for row in boxes]
    return parts


def mount_plate_parts(diameter: float, thickness: float, mu: float, sides: int = 32) -> list[Part]:
    """The gripper's mount plate alone (the ISO 9409 disc on the flange, ``topopt.mount_diameter`` ×
    ``topopt.mount_thickness``, m), tool0 frame: the flange face at z = 0, the disc from z = 0 to ``thickness``."""
    angles = np.linspace(0.0, 2 * np.pi, sides, endpoint=False)
    ring = np.column_stack([np.cos(angles), np.sin(angles)]) * diameter / 2
    vertices = np.vstack([np.column_stack([ring, np.zeros(sides)]), np.column_stack([ring, np.full(sides, thickness)])])
    return [hull(vertices, mu, "body")]


def design_scene(design: Design, params: SimParams | None = None, carrier: list[Part] | None = None) -> SceneSpec:
    """The scene of ``design``; ``carrier`` replaces the gripper's parts (e.g. by the mount plate alone)."""
    params = params or SimParams()
    return SceneSpec(
        carrier=gripper_parts(design) if carrier is None else carrier,
        free=mesh_free_body(design.object_mesh, design.object_mass, design.object_pose),
        floor_z=design.floor_z,
        floor_mu=design.floor_mu,
        timestep=params.timestep,
    )
