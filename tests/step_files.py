"""STEP files written from scratch for the tests (ISO 10303-21, AP214 B-rep): prisms, i.e. a polygon outline
with round through-holes extruded straight, in a chosen length unit.

No CAD kernel writes them, so the reader is checked against files it did not produce itself, and the
geometry is known exactly: a prism's volume is its outline's area less the holes', times its height.
Geometry is given in metres and written in the file's unit.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

# Metres per unit, and the STEP entity that declares it (filled in with the entity ids it refers to).
UNITS = {"m": 1.0, "mm": 0.001, "in": 0.0254}
SI_LENGTH = {"m": "$", "mm": ".MILLI."}
# Local frames (U, V, W) of a prism: the outline lies in U-V and is extruded along W; each is right-handed.
FRAMES = {
    "z": ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    "y": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0), (0.0, -1.0, 0.0)),
}


@dataclass
class Prism:
    """A solid: ``outline`` (counter-clockwise (u, v) points, metres) less round ``holes`` ((u, v, radius),
    metres), extruded ``height`` metres along the frame's W axis from ``origin``."""

    outline: list[tuple[float, float]]
    height: float
    holes: list[tuple[float, float, float]] = field(default_factory=list)
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: str = "z"

    def volume(self) -> float:
        """Exact volume, m³."""
        u, v = np.asarray(self.outline, dtype=float).T
        area = 0.5 * float(np.dot(u, np.roll(v, -1)) - np.dot(v, np.roll(u, -1)))
        return (area - sum(np.pi * r**2 for _, _, r in self.holes)) * self.height

    def point(self, u: float, v: float, w: float) -> np.ndarray:
        frame_u, frame_v, frame_w = (np.asarray(a) for a in FRAMES[self.axis])
        return np.asarray(self.origin) + u * frame_u + v * frame_v + w * frame_w


def block_with_hole(size: tuple[float, float, float], radius: float) -> Prism:
    """A block ``size`` (metres) standing on z = 0, centred on x = y = 0, with a vertical round hole through
    its middle."""
    x, y = size[0] / 2, size[1] / 2
    return Prism([(-x, -y), (x, -y), (x, y), (-x, y)], size[2], holes=[(0.0, 0.0, radius)])


def box(low: tuple[float, float, float], high: tuple[float, float, float]) -> Prism:
    """An axis-aligned box between two corners (metres)."""
    (x0, y0, z0), (x1, y1, z1) = low, high
    return Prism([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], z1 - z0, origin=(0.0, 0.0, z0))


def pallet_profile(
    width: float = 0.12,
    depth: float = 0.10,
    deck: float = 0.015,
    gap: float = 0.035,
    runner: float = 0.02,
) -> Prism:
    """bench/objects/pallet.stl as one prism: a deck on three runners, whose cross-section in X-Z is extruded
    along Y (metres, on z = 0, centred on x = y = 0)."""
    half, top, r = width / 2, gap + deck, runner / 2
    outline = [(-half, 0.0), (-half + runner, 0.0), (-half + runner, gap), (-r, gap), (-r, 0.0), (r, 0.0)]
    outline += [(r, gap), (half - runner, gap), (half - runner, 0.0), (half, 0.0), (half, top), (-half, top)]
    return Prism(outline, depth, origin=(0.0, depth / 2, 0.0), axis="y")


class _Entities:
    """Numbered entity instances of the DATA section."""

    def __init__(self, scale: float) -> None:
        self.lines: list[str] = []
        self.scale = scale  # file units per metre

    def add(self, text: str) -> int:
        self.lines.append(text)
        return len(self.lines)

    def point(self, p: np.ndarray) -> int:
        return self.add(f"CARTESIAN_POINT('',({_coords(np.asarray(p) * self.scale)}))")

    def direction(self, d: np.ndarray) -> int:
        return self.add(f"DIRECTION('',({_coords(d)}))")

    def placement(self, origin: np.ndarray, axis: np.ndarray, ref: np.ndarray) -> int:
        return self.add(f"AXIS2_PLACEMENT_3D('',#{self.point(origin)},#{self.direction(axis)},#{self.direction(ref)})")

    def vertex(self, p: np.ndarray) -> int:
        return self.add(f"VERTEX_POINT('',#{self.point(p)})")

    def line_edge(self, a: np.ndarray, b: np.ndarray, va: int, vb: int) -> int:
        length = float(np.linalg.norm(b - a))
        vector = self.add(f"VECTOR('',#{self.direction((b - a) / length)},{_number(length * self.scale)})")
        line = self.add(f"LINE('',#{self.point(a)},#{vector})")
        return self.add(f"EDGE_CURVE('',#{va},#{vb},#{line},.T.)")

    def face(self, surface: int, loops: list[list[tuple[int, bool]]], same_sense: bool = True) -> int:
        bounds = []
        for i, loop in enumerate(loops):
            edges = ",".join(f"#{self.add(f'ORIENTED_EDGE({_q()},*,*,#{e},{_flag(o)})')}" for e, o in loop)
            kind = "FACE_OUTER_BOUND" if i == 0 else "FACE_BOUND"
            bounds.append(self.add(f"{kind}('',#{self.add(f'EDGE_LOOP({_q()},({edges}))')},.T.)"))
        refs = ",".join(f"#{b}" for b in bounds)
        return self.add(f"ADVANCED_FACE('',({refs}),#{surface},{_flag(same_sense)})")


def _q() -> str:
    return "''"


def _flag(value: bool) -> str:
    return ".T." if value else ".F."


def _number(x: float) -> str:
    text = repr(float(0.0 if abs(x) < 1e-15 else x)).upper()
    return text if "." in text or "E" in text else text + "."


def _coords(values: np.ndarray) -> str:
    return ",".join(_number(x) for x in values)


def _solid(ents: _Entities, prism: Prism) -> int:
    """A MANIFOLD_SOLID_BREP of ``prism``: caps, one planar side per outline edge, one cylinder per hole.

    Every loop runs counter-clockwise seen from outside the material, so each edge is used once in each
    direction by the two faces it bounds."""
    U, _, W = (np.asarray(a) for a in FRAMES[prism.axis])
    h = prism.height
    n = len(prism.outline)
    bottom = [prism.point(u, v, 0.0) for u, v in prism.outline]
    top = [prism.point(u, v, h) for u, v in prism.outline]
    vb = [ents.vertex(p) for p in bottom]
    vt = [ents.vertex(p) for p in top]
    # Edge i runs from corner i to corner i + 1 (counter-clockwise about W); vertical edge i runs up at corner i.
    eb = [ents.line_edge(bottom[i], bottom[(i + 1) % n], vb[i], vb[(i + 1) % n]) for i in range(n)]
    et = [ents.line_edge(top[i], top[(i + 1) % n], vt[i], vt[(i + 1) % n]) for i in range(n)]
    ev = [ents.line_edge(bottom[i], top[i], vb[i], vt[i]) for i in range(n)]
    faces = []
    for i in range(n):
        j = (i + 1) % n
        along = bottom[j] - bottom[i]
        outward = np.cross(along, W)
        plane = ents.add(
            f"PLANE('',#{ents.placement(bottom[i], outward / np.linalg.norm(outward), along / np.linalg.norm(along))})"
        )
        faces.append(ents.face(plane, [[(eb[i], True), (ev[j], True), (et[i], False), (ev[i], False)]]))
    holes_bottom, holes_top = [], []
    for u, v, r in prism.holes:
        centre_b, centre_t = prism.point(u, v, 0.0), prism.point(u, v, h)
        seam_b, seam_t = centre_b + r * U, centre_t + r * U
        hvb, hvt = ents.vertex(seam_b), ents.vertex(seam_t)
        circle_b = ents.add(f"CIRCLE('',#{ents.placement(centre_b, W, U)},{_number(r * ents.scale)})")
        circle_t = ents.add(f"CIRCLE('',#{ents.placement(centre_t, W, U)},{_number(r * ents.scale)})")
        cb = ents.add(f"EDGE_CURVE('',#{hvb},#{hvb},#{circle_b},.T.)")
        ct = ents.add(f"EDGE_CURVE('',#{hvt},#{hvt},#{circle_t},.T.)")
        seam = ents.line_edge(seam_b, seam_t, hvb, hvt)
        cylinder = ents.add(f"CYLINDRICAL_SURFACE('',#{ents.placement(centre_b, W, U)},{_number(r * ents.scale)})")
        # The material lies outside the cylinder: the face's normal points into the hole, against the surface's.
        faces.append(ents.face(cylinder, [[(cb, False), (seam, True), (ct, True), (seam, False)]], same_sense=False))
        holes_bottom.append([(cb, True)])
        holes_top.append([(ct, False)])
    cap_b = ents.add(f"PLANE('',#{ents.placement(bottom[0], -W, U)})")
    faces.append(ents.face(cap_b, [[(e, False) for e in reversed(eb)], *holes_bottom]))
    cap_t = ents.add(f"PLANE('',#{ents.placement(top[0], W, U)})")
    faces.append(ents.face(cap_t, [[(e, True) for e in et], *holes_top]))
    shell = ents.add(f"CLOSED_SHELL('',({','.join(f'#{f}' for f in faces)}))")
    return ents.add(f"MANIFOLD_SOLID_BREP('',#{shell})")


def _length_unit(ents: _Entities, unit: str) -> int:
    if unit in SI_LENGTH:
        return ents.add(f"( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT({SI_LENGTH[unit]},.METRE.) )")
    millimetre = ents.add("( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) )")
    measure = ents.add(f"LENGTH_MEASURE_WITH_UNIT(LENGTH_MEASURE({_number(UNITS[unit] * 1000.0)}),#{millimetre})")
    exponents = ents.add("DIMENSIONAL_EXPONENTS(1.,0.,0.,0.,0.,0.,0.)")
    return ents.add(f"( CONVERSION_BASED_UNIT('INCH',#{measure}) LENGTH_UNIT() NAMED_UNIT(#{exponents}) )")


def step_text(solids: list[Prism], unit: str = "mm", name: str = "part") -> str:
    """The text of a STEP file holding ``solids`` as one product, lengths in ``unit`` (m, mm or in)."""
    if unit not in UNITS:
        raise ValueError(f"unit must be one of {', '.join(UNITS)}, got {unit!r}")
    ents = _Entities(1.0 / UNITS[unit])
    app = ents.add("APPLICATION_CONTEXT('core data for automotive mechanical design processes')")
    ents.add(f"APPLICATION_PROTOCOL_DEFINITION('international standard','automotive_design',2000,#{app})")
    product_context = ents.add(f"PRODUCT_CONTEXT('',#{app},'mechanical')")
    product = ents.add(f"PRODUCT('{name}','{name}','',(#{product_context}))")
    formation = ents.add(f"PRODUCT_DEFINITION_FORMATION('','',#{product})")
    definition_context = ents.add(f"PRODUCT_DEFINITION_CONTEXT('part definition',#{app},'design')")
    definition = ents.add(f"PRODUCT_DEFINITION('design','',#{formation},#{definition_context})")
    shape = ents.add(f"PRODUCT_DEFINITION_SHAPE('','',#{definition})")
    length = _length_unit(ents, unit)
    angle = ents.add("( NAMED_UNIT(*) PLANE_ANGLE_UNIT() SI_UNIT($,.RADIAN.) )")
    solid_angle = ents.add("( NAMED_UNIT(*) SI_UNIT($,.STERADIAN.) SOLID_ANGLE_UNIT() )")
    uncertainty = ents.add(
        f"UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE(1.E-07),#{length},'distance_accuracy_value','confusion')"
    )
    context = ents.add(
        f"( GEOMETRIC_REPRESENTATION_CONTEXT(3) GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#{uncertainty})) "
        f"GLOBAL_UNIT_ASSIGNED_CONTEXT((#{length},#{angle},#{solid_angle})) REPRESENTATION_CONTEXT('','') )"
    )
    origin = ents.placement(np.zeros(3), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]))
    breps = [_solid(ents, prism) for prism in solids]
    items = ",".join(f"#{i}" for i in (origin, *breps))
    representation = ents.add(f"ADVANCED_BREP_SHAPE_REPRESENTATION('',({items}),#{context})")
    ents.add(f"SHAPE_DEFINITION_REPRESENTATION(#{shape},#{representation})")
    data = "\n".join(f"#{i} = {line};" for i, line in enumerate(ents.lines, start=1))
    return (
        "ISO-10303-21;\nHEADER;\n"
        f"FILE_DESCRIPTION(('{name}: passive-gripper test part'),'2;1');\n"
        f"FILE_NAME('{name}.step','2026-01-01T00:00:00',(''),(''),'tests/step_files.py','','');\n"
        "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\n"
        f"DATA;\n{data}\nENDSEC;\nEND-ISO-10303-21;\n"
    )


def write_step(path: Path, solids: list[Prism], unit: str = "mm") -> Path:
    """Write ``solids`` to ``path`` as STEP in ``unit``; return the path."""
    path.write_text(step_text(solids, unit, name=path.stem))
    return path
