"""Generated families of test parts that the evaluation set does not cover: ``bench/families/``.

Run from the repository root, with the project's venv (``./pg exec -- python bench/families.py``)::

    python bench/families.py              # (re)write bench/families/*.stl and bench/families/manifest.json
    python bench/families.py --out DIR    # somewhere else

Five families, each with its dimensions swept and at least one part held out of tuning (``held_out``):

- ``keyhole``: a 10 × 10 × 18 cm block whose only hold is a slot in its front face, its floor 0-7 cm above
  the flange axis, 3-8 cm deep, 1.5-3 cm tall, with or without an upward leg at its far end, facing the
  flange or turned 90° about Z (slot opening to the side);
- ``narrow_holes``: a 5 × 5 × 8 cm block with three through holes of one diameter (1-6 mm), and a small
  figurine of genus > 1 whose gaps are a few millimetres wide;
- ``low_holds``: plates 3-10 mm thick with undercut edges, and blocks whose only down-facing holds lie
  1-3 cm above the floor, with and without a through hole;
- ``ring_from_above``: rings 9 cm across and 8 cm tall with windows (and a split) in the wall, grasped with
  the tool pointing down;
- ``debris``: solids whose STL also holds tiny shells inside them, inverted (0.3 mm slivers) or of no
  volume (1 µm thick), as scans and CAD exports leave them.

Parts are modelled with exact CSG (manifold3d); metres; object frame as in the evaluation set: Z up, the
floor is z = 0, the bounding box centred on x = y = 0, the flange (default placement) looks along +Y at the
front face (the face at the smallest y) with its axis ``flange_axis_height()`` above the floor. Output is
binary STL (< 300 KB a file) and deterministic: the same code gives byte-identical files. The manifest has the
evaluation set's fields (``bench/objects/evaluation_set.py`` reads it) plus ``family``, ``held_out``,
``dimensions`` (the swept values, metres, object frame) and ``shells`` (closed shells in the file).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import manifold3d as m3d
import numpy as np
import trimesh

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
OUT = HERE / "families"
sys.path.insert(0, str(HERE / "objects"))
sys.path.insert(0, str(ROOT / "src" / "pg_core"))

# After the path set-up above: the script runs without colcon, and shares the evaluation set's CSG helpers.
import make_objects as mo  # noqa: E402

from pg_core.params import Params  # noqa: E402
from pg_core.robot import default_robot  # noqa: E402
from pg_core.scene import grasp_configuration  # noqa: E402

DENSITY = mo.PRINTED  # kg/m³: printed PLA, as the evaluation set's engineered parts
MATERIAL = "printed PLA"
MIN_TOP_WALL = 0.01  # m: material kept above a keyhole's highest cut, so that the slot ceiling is a real part
HOLE_SEGMENTS = 16  # polygon sides of a narrow hole: its inscribed radius is r·cos(π/16) = 0.98 r
FAMILIES = ("keyhole", "narrow_holes", "low_holds", "ring_from_above", "debris")


def flange_axis_height() -> float:
    """Height (m, above the floor) of the flange axis at the default forward grasp pose: where the paper's
    tool looks at a part placed by default."""
    scene = Params().scene
    return float(default_robot().fk(grasp_configuration(scene, down=False))[2, 3] - scene.floor_z)


@dataclass
class Built:
    """A part as built: its solid, the debris shells written into the same file, and the dimensions its
    manifest entry states (metres, the build frame: :func:`stored` moves points and heights into the stored one)."""

    solid: m3d.Manifold
    dimensions: dict[str, Any]
    debris: list[trimesh.Trimesh] = field(default_factory=list)


# ---------------------------------------------------------------------------------------------------------
# keyhole: a slot in the front face, above the flange axis
# ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Keyhole:
    """A block with a blind slot entering its front face (−Y), its floor ``above_axis`` over the flange axis,
    optionally turning up at its far end into a leg whose ceiling is a second down-facing hold. Metres."""

    above_axis: float
    slot_depth: float  # y, from the front face
    slot_height: float  # z
    leg: bool
    block: tuple[float, float, float] = (0.10, 0.10, 0.18)  # x, y, z
    slot_width: float = 0.05  # x
    leg_length: float = 0.025  # y, at the slot's far end (at most half the slot's depth)
    leg_rise: float = 0.015  # z of the leg's ceiling above the slot's ceiling

    @property
    def name(self) -> str:
        # Centimetres above the axis and deep, millimetres tall: keyhole_a4_d6_h24_leg.
        base = f"keyhole_a{round(100 * self.above_axis)}_d{round(100 * self.slot_depth)}"
        return base + f"_h{round(1000 * self.slot_height)}" + ("_leg" if self.leg else "")

    def build(self) -> Built:
        width, depth, height = self.block
        # The axis height rounded to 0.1 mm: the last bits of the arm's forward kinematics must not change the file.
        floor = round(flange_axis_height(), 4) + self.above_axis
        ceiling = floor + self.slot_height
        leg_length = min(self.leg_length, self.slot_depth / 2)
        top = ceiling + (self.leg_rise if self.leg else 0.0)
        if top > height - MIN_TOP_WALL:
            raise ValueError(f"{self.name}: cut up to z = {top:.4f} m leaves under {MIN_TOP_WALL} m of top wall")
        front = -depth / 2
        solid = mo.box((-width / 2, front, 0.0), (width / 2, depth / 2, height))
        # The cut starts 1 mm in front of the face so that the boolean leaves no sliver face.
        cut = mo.box(
            (-self.slot_width / 2, front - 0.001, floor), (self.slot_width / 2, front + self.slot_depth, ceiling)
        )
        if self.leg:
            back = front + self.slot_depth
            cut += mo.box((-self.slot_width / 2, back - leg_length, floor), (self.slot_width / 2, back, top))
        dims = {
            "block_m": list(self.block),
            "slot_width_m": self.slot_width,
            "slot_depth_m": self.slot_depth,
            "slot_height_m": self.slot_height,
            "slot_floor_z_m": round(floor, 6),
            "slot_floor_above_flange_axis_m": self.above_axis,
            "leg": self.leg,
        }
        if self.leg:
            dims |= {"leg_length_m": leg_length, "leg_top_z_m": round(top, 6)}
        return Built(solid - cut, dims)


# ---------------------------------------------------------------------------------------------------------
# narrow_holes: through holes of 1-6 mm, a figurine with small gaps
# ---------------------------------------------------------------------------------------------------------


def hole(axis: str, centre: tuple[float, float, float], diameter: float, segments: int) -> dict[str, Any]:
    """A through hole as the manifest states it: its axis (x, y or z), a point on it (m, object frame), its
    diameter (m, of the polygon's corners) and its number of sides."""
    return {"axis": axis, "centre_m": list(centre), "diameter_m": diameter, "segments": segments}


@dataclass(frozen=True)
class HoledBlock:
    """An upright block with three through holes of one ``diameter``: two side to side (along X) and one
    front to back (along Y, toward the flange), at different heights so that they do not meet. Metres."""

    diameter: float
    block: tuple[float, float, float] = (0.05, 0.05, 0.08)
    holes: tuple[tuple[str, float], ...] = (("x", 0.03), ("y", 0.045), ("x", 0.06))  # (axis, centre z)

    @property
    def name(self) -> str:
        return f"holes_{round(self.diameter * 1e4):02d}"  # tenths of a millimetre: holes_10 is 1.0 mm

    def build(self) -> Built:
        width, depth, height = self.block
        solid = mo.box((-width / 2, -depth / 2, 0.0), (width / 2, depth / 2, height))
        length = 2 * max(width, depth)
        cuts = []
        for axis, z in self.holes:
            rod = m3d.Manifold.cylinder(length, self.diameter / 2, circular_segments=HOLE_SEGMENTS, center=True)
            # The cylinder runs along Z: turn it onto its axis.
            rod = rod.rotate((0.0, 90.0, 0.0) if axis == "x" else (90.0, 0.0, 0.0))
            cuts.append(rod.translate((0.0, 0.0, z)))
        solid -= m3d.Manifold.batch_boolean(cuts, m3d.OpType.Add)
        dims = {
            "block_m": list(self.block),
            "hole_diameter_m": self.diameter,
            "holes": [hole(axis, (0.0, 0.0, z), self.diameter, HOLE_SEGMENTS) for axis, z in self.holes],
        }
        return Built(solid, dims)


@dataclass(frozen=True)
class Figurine:
    """A 5 cm figurine: a base disc, two legs with a gap between them, a torso with two small holes through
    it, arms that are loops against its sides and a head. Each leg gap, arm loop and torso hole adds one to
    the genus; the gaps are a few millimetres wide. Metres."""

    base_radius: float = 0.018
    base_height: float = 0.005
    leg_radius: float = 0.005
    leg_gap: float = 0.004  # between the legs
    torso: tuple[float, float, float] = (0.026, 0.018, 0.022)  # x, y, z of the ellipsoid's diameters
    torso_z: float = 0.027  # centre
    torso_hole: float = 0.003  # diameter of the two holes through the torso, along Y
    arm_major: float = 0.008  # loop radius, centre line
    arm_minor: float = 0.0022  # loop thickness (radius)
    head_radius: float = 0.0075
    segments: int = 20

    name = "figurine"

    def build(self) -> Built:
        n = self.segments
        parts = [m3d.Manifold.cylinder(self.base_height, self.base_radius, circular_segments=2 * n)]
        leg_x = self.leg_gap / 2 + self.leg_radius
        leg_height = self.torso_z - self.base_height
        for sign in (-1.0, 1.0):
            leg = m3d.Manifold.cylinder(leg_height, self.leg_radius, circular_segments=n)
            parts.append(leg.translate((sign * leg_x, 0.0, self.base_height - 0.001)))
        torso = m3d.Manifold.sphere(0.5, circular_segments=2 * n).scale(self.torso)
        parts.append(torso.translate((0.0, 0.0, self.torso_z)))
        half_width = self.torso[0] / 2
        for sign in (-1.0, 1.0):
            # The loop stands in the XZ plane beside the torso; its inner edge dips into the torso, so the arm
            # meets the body along one arc and leaves a hole between them.
            ring = m3d.CrossSection.circle(self.arm_minor, n // 2).translate((self.arm_major, 0.0))
            loop = m3d.Manifold.revolve(ring, n).rotate((90.0, 0.0, 0.0))
            parts.append(loop.translate((sign * (half_width + 0.5 * self.arm_major), 0.0, self.torso_z)))
        head_z = self.torso_z + self.torso[2] / 2 + self.head_radius * 0.7
        parts.append(m3d.Manifold.sphere(self.head_radius, circular_segments=2 * n).translate((0.0, 0.0, head_z)))
        solid = m3d.Manifold.batch_boolean(parts, m3d.OpType.Add)
        holes = []
        for x in (-0.0045, 0.0045):
            rod = m3d.Manifold.cylinder(0.05, self.torso_hole / 2, circular_segments=HOLE_SEGMENTS, center=True)
            holes.append(rod.rotate((90.0, 0.0, 0.0)).translate((x, 0.0, self.torso_z + 0.002)))
        solid -= m3d.Manifold.batch_boolean(holes, m3d.OpType.Add)
        dims = {
            "height_m": round(head_z + self.head_radius, 6),
            "leg_gap_m": self.leg_gap,
            "torso_hole_diameter_m": self.torso_hole,
            "holes": [
                hole("y", (x, 0.0, self.torso_z + 0.002), self.torso_hole, HOLE_SEGMENTS) for x in (-0.0045, 0.0045)
            ],
        }
        return Built(solid, dims)


# ---------------------------------------------------------------------------------------------------------
# low_holds: flat plates, blocks held only near the floor
# ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Plate:
    """A plate lying flat, its edges undercut at 45° (the top ``thickness`` wider on every side than the
    footprint): the undercut is its only down-facing hold, 0 to ``thickness`` above the floor. Optionally
    a vertical through hole in its middle. Metres."""

    thickness: float
    top: tuple[float, float] = (0.085, 0.064)  # x, y of the top face
    hole: float = 0.0  # diameter, 0: none

    @property
    def name(self) -> str:
        return f"flat_t{round(self.thickness * 1000)}" + ("_hole" if self.hole else "")

    def build(self) -> Built:
        a, b = self.top
        inset = self.thickness  # 45°: as far in as the plate is thick
        foot = m3d.CrossSection.square((a - 2 * inset, b - 2 * inset), center=True)
        solid = m3d.Manifold.extrude(foot, self.thickness, scale_top=(a / (a - 2 * inset), b / (b - 2 * inset)))
        if self.hole:
            rod = m3d.Manifold.cylinder(3 * self.thickness, self.hole / 2, circular_segments=32, center=True)
            solid -= rod
        dims = {
            "thickness_m": self.thickness,
            "top_m": list(self.top),
            "undercut_m": inset,
            "hold_top_z_m": self.thickness,
        }
        if self.hole:
            dims["holes"] = [hole("z", (0.0, 0.0, self.thickness / 2), self.hole, 32)]
        return Built(solid, dims)


@dataclass(frozen=True)
class Pedestal:
    """A 10 × 10 cm block standing on a narrower pedestal: the overhang's underside, ``hold_z`` above the
    floor, is its only down-facing hold, unless a through hole (along Y, toward the flange) adds its ceiling,
    also within 3 cm of the floor. Metres."""

    hold_z: float
    block: tuple[float, float, float] = (0.10, 0.10, 0.087)
    pedestal: tuple[float, float] = (0.07, 0.07)
    hole: float = 0.0  # diameter, 0: none
    hole_z: float = 0.022  # centre

    @property
    def name(self) -> str:
        return f"low_z{round(self.hold_z * 1000)}" + ("_hole" if self.hole else "")

    def build(self) -> Built:
        width, depth, height = self.block
        pw, pd = self.pedestal
        solid = mo.box((-width / 2, -depth / 2, self.hold_z), (width / 2, depth / 2, height))
        solid += mo.box((-pw / 2, -pd / 2, 0.0), (pw / 2, pd / 2, self.hold_z + 0.001))
        dims: dict[str, Any] = {"block_m": list(self.block), "pedestal_m": list(self.pedestal), "hold_z_m": self.hold_z}
        highest = self.hold_z
        if self.hole:
            rod = m3d.Manifold.cylinder(2 * depth, self.hole / 2, circular_segments=32, center=True)
            solid -= rod.rotate((90.0, 0.0, 0.0)).translate((0.0, 0.0, self.hole_z))
            dims["holes"] = [hole("y", (0.0, 0.0, self.hole_z), self.hole, 32)]
            highest = self.hole_z + self.hole / 2
        dims["hold_top_z_m"] = round(highest, 6)
        return Built(solid, dims)


# ---------------------------------------------------------------------------------------------------------
# ring_from_above: rings with windows, the tool pointing down
# ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Ring:
    """An upright ring (tube) with rectangular windows through its wall, their tops down-facing holds for a
    finger that reaches in from above and out through a window; optionally split by a full-height vertical
    slit (a C-ring). Metres; window angles in degrees about Z from +X."""

    windows: tuple[float, ...]  # angles
    window_size: tuple[float, float]  # width (along the wall), height
    window_bottom: float
    split: float = 0.0  # width of the slit at 0°, 0: none
    outer_diameter: float = 0.09
    height: float = 0.08
    wall: float = 0.006
    segments: int = 64

    @property
    def name(self) -> str:
        return f"ring_{len(self.windows)}w" + ("_split" if self.split else "")

    def build(self) -> Built:
        outer = self.outer_diameter / 2
        inner = outer - self.wall
        n = self.segments
        solid = m3d.Manifold.cylinder(self.height, outer, circular_segments=n)
        solid -= m3d.Manifold.cylinder(self.height + 0.002, inner, circular_segments=n).translate((0, 0, -0.001))
        width, tall = self.window_size
        cuts = []
        for angle in self.windows:
            window = mo.box(
                (inner - 0.003, -width / 2, self.window_bottom), (outer + 0.003, width / 2, self.window_bottom + tall)
            )
            cuts.append(window.rotate((0.0, 0.0, angle)))
        if self.split:
            cuts.append(
                mo.box((inner - 0.003, -self.split / 2, -0.001), (outer + 0.003, self.split / 2, self.height + 0.001))
            )
        solid -= m3d.Manifold.batch_boolean(cuts, m3d.OpType.Add)
        dims = {
            "outer_diameter_m": self.outer_diameter,
            "height_m": self.height,
            "wall_m": self.wall,
            "window_angles_deg": list(self.windows),
            "window_size_m": list(self.window_size),
            "window_bottom_z_m": self.window_bottom,
            "split_m": self.split,
        }
        return Built(solid, dims)


# ---------------------------------------------------------------------------------------------------------
# debris: extra shells inside a solid
# ---------------------------------------------------------------------------------------------------------


def sliver(centre: tuple[float, float, float], size: tuple[float, float, float], inverted: bool) -> trimesh.Trimesh:
    """A closed 12-face box shell (metres) centred at ``centre``; ``inverted``: wound inside out."""
    shell = trimesh.creation.box(extents=size)
    shell.apply_translation(centre)
    if inverted:
        shell.invert()
    return trimesh.Trimesh(shell.vertices.copy(), shell.faces.copy(), process=False)


@dataclass(frozen=True)
class Debris:
    """A solid with a hold (``base``: a fork slot, an overhang or a front key) whose STL also carries tiny
    shells lying wholly inside its material: inverted 0.3 mm slivers, boxes 1 µm thick (no volume to speak
    of) or a small box wound outward. Shell centres and sizes are in metres, object frame of the base."""

    label: str
    base: str  # "slot", "overhang" or "key"
    shells: tuple[tuple[tuple[float, float, float], tuple[float, float, float], bool], ...]  # (centre, size, inverted)

    @property
    def name(self) -> str:
        return f"debris_{self.label}"

    def base_solid(self) -> m3d.Manifold:
        """The main body: 4 × 8 × 4.5 cm with a through fork slot, a 6 × 6 cap on a 4 × 4 stem, or a
        6 × 6 × 8 cm block with an L-shaped key hole under the flange axis."""
        if self.base == "slot":
            block = mo.box((-0.02, -0.04, 0.0), (0.02, 0.04, 0.045))
            return block - mo.box((-0.01, -0.041, 0.012), (0.01, 0.041, 0.027))
        if self.base == "overhang":
            return mo.box((-0.03, -0.03, 0.025), (0.03, 0.03, 0.05)) + mo.box((-0.02, -0.02, 0.0), (0.02, 0.02, 0.026))
        key = mo.KeyBlock(
            width=0.06,
            depth=0.06,
            height=0.08,
            hole_width=0.02,
            tunnel_bottom=0.045,
            tunnel_top=0.062,
            tunnel_depth=0.04,
            leg_depth=0.015,
            leg_top=0.07,
        )
        return mo.front_key(key)

    def build(self) -> Built:
        shells = [sliver(c, s, inv) for c, s, inv in self.shells]
        dims = {
            "base": self.base,
            "shells": [{"centre_m": list(c), "size_m": list(s), "inverted": inv} for c, s, inv in self.shells],
        }
        return Built(self.base_solid(), dims, shells)


SLIVER = (0.008, 0.0003, 0.0003)  # m: a 0.3 mm sliver, as CAD exports leave them
FLAT = (0.005, 0.005, 1e-6)  # m: a box 1 µm thick, of no volume to speak of


# ---------------------------------------------------------------------------------------------------------
# The parts
# ---------------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Part:
    """One experiment: a shape, the family it belongs to, whether it is held out of tuning and how it is
    placed (``yaw_deg`` about Z before the default placement; ``grasp`` as in the evaluation set)."""

    shape: Keyhole | HoledBlock | Figurine | Plate | Pedestal | Ring | Debris
    family: str
    note: str
    held_out: bool = False
    yaw_deg: float = 0.0
    grasp: str = "forward"

    @property
    def name(self) -> str:
        return self.shape.name + ("_side" if self.yaw_deg else "")

    @property
    def placement(self) -> Any:
        return {"rpy": [0.0, 0.0, math.radians(self.yaw_deg)]} if self.yaw_deg else "default"


KEY_NOTE = "slot in the front face, its floor {a} cm above the flange axis, {d} cm deep, {h} cm tall{leg}{turn}"


def keyhole(
    above_cm: float, depth_cm: float, height_cm: float, leg: bool, yaw: float = 0.0, held_out: bool = False
) -> Part:
    """A keyhole part from its dimensions in centimetres (the note's unit), yaw in degrees."""
    shape = Keyhole(above_cm / 100, depth_cm / 100, height_cm / 100, leg)
    note = KEY_NOTE.format(
        a=f"{above_cm:g}",
        d=f"{depth_cm:g}",
        h=f"{height_cm:g}",
        leg=", turning up into a leg at its far end" if leg else ", no leg",
        turn="; turned 90° about Z: the slot opens to the side (+X)" if yaw else "",
    )
    return Part(shape, "keyhole", note, held_out, yaw)


PARTS: list[Part] = [
    keyhole(0, 6, 2.0, True),
    keyhole(2, 3, 3.0, False),
    keyhole(4, 6, 2.4, True),  # as reported failing: floor 4 cm over the axis, ceilings 2.4 and 3.9 cm higher
    keyhole(4, 6, 2.4, True, yaw=90.0),
    keyhole(6, 8, 1.5, False),
    keyhole(1, 8, 3.0, True, yaw=90.0),
    keyhole(3, 4, 2.0, True, held_out=True),
    keyhole(7, 5, 1.5, False, yaw=90.0, held_out=True),  # 7 cm: the most an 18 cm block allows (1 cm top wall)
    *[
        Part(
            HoledBlock(d / 1000),
            "narrow_holes",
            f"5 × 5 × 8 cm block with three {d:g} mm through holes (genus 3)",
            held_out=d == 3.0,
        )
        for d in (1.0, 2.0, 3.0, 4.5, 6.0)
    ],
    Part(Figurine(), "narrow_holes", "5 cm figurine: leg gap 4 mm, arm loops, two 3 mm torso holes (genus 5)"),
    Part(Plate(0.003), "low_holds", "flat plate 8.5 × 6.4 cm, 3 mm thick, edges undercut 45°"),
    Part(Plate(0.006, hole=0.012), "low_holds", "flat plate 6 mm thick, undercut 45°, 12 mm hole", held_out=True),
    Part(Plate(0.010), "low_holds", "flat plate 10 mm thick, edges undercut 45°"),
    Part(Pedestal(0.01), "low_holds", "10 × 10 × 8.7 cm block on a 7 × 7 cm pedestal: overhang 1 cm up"),
    Part(Pedestal(0.03), "low_holds", "10 × 10 × 8.7 cm block on a 7 × 7 cm pedestal: overhang 3 cm up", held_out=True),
    Part(Pedestal(0.01, hole=0.016), "low_holds", "the 1 cm pedestal block with a 16 mm hole along Y, ceiling 3 cm up"),
    Part(
        Ring((90.0, 270.0), (0.025, 0.02), 0.04),
        "ring_from_above",
        "ring 9 cm across, 8 cm tall, two 2.5 × 2 cm windows 4 cm up, from above",
        grasp="down",
    ),
    Part(
        Ring((30.0, 150.0, 270.0), (0.02, 0.015), 0.025),
        "ring_from_above",
        "ring with three 2 × 1.5 cm windows 2.5 cm up, from above",
        held_out=True,
        grasp="down",
    ),
    Part(
        Ring((180.0,), (0.025, 0.02), 0.05, split=0.012),
        "ring_from_above",
        "C-ring (12 mm split) with one 2.5 × 2 cm window 5 cm up, opposite the split, from above",
        grasp="down",
    ),
    Part(
        Debris("slivers", "slot", (((0.0, 0.0, 0.036), SLIVER, True), ((0.015, 0.01, 0.02), SLIVER[::-1], True))),
        "debris",
        "4 × 8 × 4.5 cm block with a fork slot; two inverted 0.3 mm slivers inside",
    ),
    Part(
        Debris("flat", "overhang", (((0.0, 0.0, 0.04), FLAT, False), ((0.0, 0.0, 0.01), FLAT, False))),
        "debris",
        "6 × 6 cm cap on a 4 × 4 cm stem; two 1 µm thick shells inside",
    ),
    Part(
        Debris(
            "mixed",
            "key",
            (
                ((0.0, 0.02, 0.02), SLIVER, True),
                ((0.02, 0.0, 0.075), FLAT, False),
                ((-0.02, 0.0, 0.02), (0.001, 0.001, 0.001), False),
            ),
        ),
        "debris",
        "small front key; an inverted sliver, a 1 µm shell and a 1 mm cube inside",
        held_out=True,
    ),
]


# ---------------------------------------------------------------------------------------------------------
# Output
# ---------------------------------------------------------------------------------------------------------


def header(name: str) -> bytes:
    """80-byte STL header naming the part (fixed, so that the files are reproducible)."""
    text = f"{name} (metres): passive-gripper test families, bench/families.py"
    return text[:80].encode().ljust(80, b" ")


def stored(built: Built) -> tuple[trimesh.Trimesh, trimesh.Trimesh, np.ndarray]:
    """The file's mesh (main body and debris shells), its main body alone, both in the stored frame (lowest
    point on z = 0, box centred on x = y = 0), and the translation (m) from the build frame to it."""
    bodies = len(built.solid.decompose())
    if bodies != 1:
        raise SystemExit(f"the solid has {bodies} bodies, expected one")
    main = mo.to_trimesh(built.solid)
    lo, hi = main.bounds
    shift = np.array([-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]])
    main.apply_translation(shift)
    shells = [s.copy().apply_translation(shift) for s in built.debris]
    whole = trimesh.util.concatenate([main, *shells]) if shells else main
    return trimesh.Trimesh(whole.vertices, whole.faces, process=False), main, shift


def shifted_dimensions(dims: dict[str, Any], shift: np.ndarray) -> dict[str, Any]:
    """The dimensions with every point (``centre_m``) and height (``*_z_m``) moved into the stored frame."""
    out: dict[str, Any] = {}
    for key, value in dims.items():
        if key == "centre_m":
            out[key] = [round(float(v + s), 6) for v, s in zip(value, shift)]
        elif key.endswith("_z_m") and isinstance(value, float):
            out[key] = round(value + float(shift[2]), 6)
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            out[key] = [shifted_dimensions(item, shift) for item in value]
        else:
            out[key] = value
    return out


def check(name: str, path: Path, main: trimesh.Trimesh, shells: int) -> None:
    """Refuse a part that breaks the family rules: open or several-body main solid, wrong shell count, too
    big a file, tipping over, outside the 3–25 cm a UR5 picks."""
    problems = []
    if not (main.is_watertight and main.is_winding_consistent and main.volume > 0):
        problems.append("the main body is not a closed, outward solid")
    if len(trimesh.load(path, file_type="stl", process=True).split(only_watertight=False)) != shells:
        problems.append(f"the file does not hold {shells} closed shells")
    if path.stat().st_size > mo.MAX_BYTES:
        problems.append(f"{path.stat().st_size} bytes > {mo.MAX_BYTES}")
    if not 0.03 <= main.extents.max() <= 0.25:
        problems.append(f"largest side {main.extents.max():.3f} m outside 3–25 cm")
    if mo.support_margin(main) < 0.002:
        problems.append("its centre of mass is not over its support polygon: it would tip")
    if problems:
        raise SystemExit(f"{name}: " + "; ".join(problems))


def write_file(shape: Any, out: Path) -> dict[str, Any]:
    """Build ``shape``, write ``out/<name>.stl`` and return the facts every entry using it shares."""
    built = shape.build()
    whole, main, shift = stored(built)
    path = out / f"{shape.name}.stl"
    mo.write_stl(whole, path, header(shape.name))
    shells = 1 + len(built.debris)
    check(shape.name, path, main, shells)
    mass = round(DENSITY * main.volume, 3)
    return {
        "file": path.name,
        "source": {"generated": "bench/families.py", "builder": type(shape).__name__},
        "license": "ours",
        "faces": len(whole.faces),
        "extent_m": [round(float(e), 4) for e in main.extents],
        "volume_m3": float(f"{main.volume:.4e}"),
        "genus": int(built.solid.genus()),
        "shells": shells,
        "support_margin_m": round(mo.support_margin(main), 4),
        "file_sha256": mo.sha256(path.read_bytes()),
        "params": {"topopt.object_mass": mass},
        "material": MATERIAL,
        "dimensions": shifted_dimensions(built.dimensions, shift),
    }


def entry(part: Part, facts: dict[str, Any]) -> dict[str, Any]:
    """The manifest entry of ``part`` (the evaluation set's fields, then the family's)."""
    return {
        "name": part.name,
        "family": part.family,
        "held_out": part.held_out,
        "category": "engineered",
        **facts,
        "placement": part.placement,
        "grasp": part.grasp,
        "note": part.note,
        "demo": False,
    }


def manifest(entries: list[dict[str, Any]], axis_z: float) -> dict[str, Any]:
    """The manifest document: conventions (the evaluation set's, plus the family fields), then the entries."""
    conventions = json.loads((HERE / "objects" / "manifest.json").read_text())["conventions"]
    conventions = {k: v for k, v in conventions.items() if k != "demo"}
    conventions |= {
        "mass": "topopt.object_mass = volume of the main body × 400 kg/m³ (printed PLA)",
        "family": f"one of {', '.join(FAMILIES)} (bench/families.py)",
        "held_out": "true: kept out of tuning; report it apart",
        "dimensions": "the swept values (metres, the stored object frame; *_z_m are heights above the floor)",
        "shells": "closed shells in the file: 1, or more for the debris family (tiny shells inside the part)",
        "faces, extent_m, volume_m3, genus": "faces of the whole file; extent, volume and genus of the main body",
        "flange_axis_z_m": "height of the flange axis above the floor at the default forward grasp pose",
    }
    return {"version": 1, "conventions": conventions, "flange_axis_z_m": round(axis_z, 6), "objects": entries}


def generate(out: Path = OUT) -> dict[str, Any]:
    """Write every part's STL and ``manifest.json`` into ``out``; return the manifest document."""
    out.mkdir(parents=True, exist_ok=True)
    files: dict[str, dict[str, Any]] = {}
    entries = []
    for part in PARTS:
        if part.shape.name not in files:
            files[part.shape.name] = write_file(part.shape, out)
        entries.append(entry(part, files[part.shape.name]))
    names = [e["name"] for e in entries]
    if len(set(names)) != len(names):
        raise SystemExit("part names must be unique")
    doc = manifest(entries, flange_axis_height())
    (out / "manifest.json").write_text(json.dumps(doc, indent=2, ensure_ascii=False) + "\n")
    return doc


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUT, help="where the STL files and manifest.json go")
    args = parser.parse_args(argv)
    doc = generate(args.out)
    for e in doc["objects"]:
        flag = "held out" if e["held_out"] else ""
        print(
            f"{e['name']:28s} {e['family']:16s} {e['faces']:5d} faces  extent {e['extent_m']}  "
            f"genus {e['genus']}  {flag}"
        )
    total = sum((args.out / f).stat().st_size for f in {e["file"] for e in doc["objects"]})
    print(f"{len(doc['objects'])} parts, {total} bytes")


if __name__ == "__main__":
    main()
