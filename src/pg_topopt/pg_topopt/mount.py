"""The ISO 9409-1-50-4-M6 mounting plate of the UR5 tool flange, in the flange frame ``tool0`` (metres).

The plate is a disk of ``mount_diameter`` × ``mount_thickness`` on the flange face (z from 0 to the
thickness). Four bolt holes (``bolt_hole_diameter``) sit on ``bolt_circle_diameter`` at 45° + k·90°;
the bolts go in from the gripper side, so each hole has a clearance for the head (``bolt_head_diameter``)
from the plate's top face up through the whole body: the head seats on the plate and a key reaches it.
The dowel hole (``dowel_diameter``) at (0, r) goes through the plate.
"""

from __future__ import annotations

from dataclasses import dataclass

import manifold3d as mf
import numpy as np

from pg_core.flange import bolt_centres

SEGMENTS = 64  # facets around each circle: 0.1 mm chord error on the plate rim
_EPS = 0.001  # m: cutters reach past the faces they cut so that no sliver remains


@dataclass(frozen=True)
class MountSpec:
    """Plate dimensions, metres (from :class:`pg_core.params.TopoptParams`)."""

    diameter: float = 0.063
    thickness: float = 0.008
    bolt_circle: float = 0.050
    bolt_hole: float = 0.0066
    bolt_head: float = 0.011
    dowel: float = 0.006

    @classmethod
    def from_params(cls, p) -> MountSpec:
        return cls(
            p.mount_diameter,
            p.mount_thickness,
            p.bolt_circle_diameter,
            p.bolt_hole_diameter,
            p.bolt_head_diameter,
            p.dowel_diameter,
        )

    def bolt_centres(self) -> np.ndarray:
        """(4, 2) x, y of the bolt holes."""
        return bolt_centres(self.bolt_circle)

    def dowel_centre(self) -> np.ndarray:
        return np.array([0.0, 0.5 * self.bolt_circle])


def _cylinder(x: float, y: float, z0: float, z1: float, radius: float) -> mf.Manifold:
    return mf.Manifold.cylinder(z1 - z0, radius, radius, SEGMENTS).translate((x, y, z0))


def plate(spec: MountSpec) -> mf.Manifold:
    """The solid disk, before the holes."""
    return _cylinder(0.0, 0.0, 0.0, spec.thickness, spec.diameter / 2)


def cutters(spec: MountSpec, top: float) -> mf.Manifold:
    """Everything kept clear: bolt holes, head clearances up to ``top`` (m), the dowel hole."""
    parts = []
    for x, y in spec.bolt_centres():
        parts.append(_cylinder(x, y, -_EPS, spec.thickness + _EPS, spec.bolt_hole / 2))
        parts.append(_cylinder(x, y, spec.thickness, top + _EPS, spec.bolt_head / 2))
    dx, dy = spec.dowel_centre()
    parts.append(_cylinder(dx, dy, -_EPS, spec.thickness, spec.dowel / 2))
    return mf.Manifold.batch_boolean(parts, mf.OpType.Add)


def add_mount(body: mf.Manifold, spec: MountSpec, top: float) -> mf.Manifold:
    """``(body ∪ plate) − cutters``."""
    return (body + plate(spec)) - cutters(spec, top)


def _radial(points: np.ndarray, centre: np.ndarray) -> np.ndarray:
    return np.hypot(points[..., 0] - centre[0], points[..., 1] - centre[1])


def clearance_mask(points: np.ndarray, spec: MountSpec, grow: float = 0.0) -> np.ndarray:
    """Points (…, 3) inside a hole or a head clearance grown by ``grow`` metres (forced void)."""
    z = points[..., 2]
    out = np.zeros(points.shape[:-1], dtype=bool)
    for c in spec.bolt_centres():
        r = _radial(points, c)
        out |= (r < spec.bolt_hole / 2 + grow) & (z < spec.thickness + grow)
        out |= (r < spec.bolt_head / 2 + grow) & (z > spec.thickness - grow)
    out |= (_radial(points, spec.dowel_centre()) < spec.dowel / 2 + grow) & (z < spec.thickness + grow)
    return out


def plate_mask(points: np.ndarray, spec: MountSpec) -> np.ndarray:
    """Points (…, 3) inside the plate and outside its holes (forced solid)."""
    z = points[..., 2]
    inside = (_radial(points, np.zeros(2)) <= spec.diameter / 2) & (z >= 0.0) & (z <= spec.thickness)
    return inside & ~clearance_mask(points, spec)


def support_mask(nodes: np.ndarray, spec: MountSpec, tol: float) -> np.ndarray:
    """Grid nodes (…, 3) on the flange face (|z| ≤ tol) within the plate and off the holes: fixed."""
    on_face = np.abs(nodes[..., 2]) <= tol
    return on_face & (_radial(nodes, np.zeros(2)) <= spec.diameter / 2) & ~clearance_mask(nodes, spec)


def hole_probes(spec: MountSpec) -> np.ndarray:
    """(k, 3) points that must lie outside the finished body: on each hole's axis, inside the plate's
    thickness, and just above each bolt head seat."""
    pts = []
    zs = np.linspace(0.1, 0.9, 5) * spec.thickness
    for x, y in np.vstack([spec.bolt_centres(), spec.dowel_centre()[None]]):
        pts += [[x, y, z] for z in zs]
    for x, y in spec.bolt_centres():
        pts += [[x, y, spec.thickness + 0.002], [x + 0.4 * spec.bolt_head, y, spec.thickness + 0.004]]
    return np.array(pts)
