"""The designed gripper as a robot description: a URDF of the printed body, and a xacro macro that mounts
it on any UR ``tool0``, with the body's mass and inertia and a TCP frame at the grasp.

Frames and units: SI inside (metres, kilograms). The gripper mesh is in the flange frame ``tool0``, so the
gripper link has the axes and origin of ``tool0`` (the mount joint is the identity). The inertia is taken
about the centre of mass, axes of the link frame: the URDF ``<inertial><origin>`` sits at the centre of mass
with ``rpy="0 0 0"``. The mesh files referenced are the design record's, written in MILLIMETRES by
:mod:`pg_topopt.export`, hence ``scale="0.001 0.001 0.001"`` on every gripper mesh; the object's mesh
(``object.stl``) is in metres.

The TCP link (``gripper_tcp``) sits at the centroid of the three contact points with the axes of
``tool0``: at the grasp pose that is where the held object is, so planning for the TCP plans for the
object. The held object can ride along as a link on the TCP: commented out in the URDF, the macro's
``attach_object`` argument in the xacro, for planning with it attached.

Everything here is text generation: no ROS import; xacro only has to read the result.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from pg_core.robot import FLANGE_FRAME
from pg_core.transforms import invert, transform_points

MILLIMETRE = 0.001  # metres per millimetre: the scale of the record's gripper meshes
XACRO_NS = "http://www.ros.org/wiki/xacro"
XML_DECLARATION = '<?xml version="1.0"?>\n'
MACRO_NAME = "passive_gripper"
BODY_LINK = "gripper"
TCP_LINK = "gripper_tcp"
OBJECT_LINK = "gripper_object"
BODY_COLOUR = "0.75 0.75 0.78 1"
PADS_COLOUR = "0.15 0.15 0.15 1"
OBJECT_COLOUR = "0.85 0.55 0.2 1"


@dataclass(frozen=True)
class Inertial:
    """Rigid-body mass properties in a link frame."""

    mass: float  # kg
    com: np.ndarray  # (3,) m, centre of mass in the link frame
    inertia: np.ndarray  # (3, 3) kg·m², about the centre of mass, axes of the link frame


@dataclass(frozen=True)
class MeshFile:
    """A mesh file as the description references it."""

    filename: str  # written as given: a name relative to the description, or a URI
    scale: float = 1.0  # metres per unit of the file


@dataclass(frozen=True)
class HeldObject:
    """The grasped object as a link fixed to the TCP."""

    mesh: MeshFile
    T_tcp_object: np.ndarray  # 4×4: the object frame in the TCP frame at the grasp
    inertial: Inertial  # in the object frame


@dataclass(frozen=True)
class GripperDescription:
    """What the URDF and the xacro say about one gripper."""

    body: MeshFile
    pads: MeshFile | None
    inertial: Inertial  # of the printed body, tool0 frame
    T_flange_tcp: np.ndarray  # 4×4: the TCP in the tool0 frame
    held_object: HeldObject | None = None
    name: str = MACRO_NAME


def mesh_inertial(mesh_m: trimesh.Trimesh, density: float) -> Inertial:
    """Mass (kg) and inertia of a closed mesh in metres filled with ``density`` kg/m³, in the mesh's frame.

    Raises ValueError when the mesh does not enclose a volume (not watertight, or inside out)."""
    if not mesh_m.is_watertight:
        raise ValueError("the mesh is not watertight: its volume, mass and inertia are undefined")
    props = trimesh.triangles.mass_properties(mesh_m.triangles, density=density)
    if not props.volume > 0.0:
        raise ValueError(f"the mesh encloses no positive volume ({props.volume:g} m³): faces inside out?")
    inertia = np.asarray(props.inertia, dtype=float)
    return Inertial(float(props.mass), np.asarray(props.center_mass, dtype=float), (inertia + inertia.T) / 2)


def read_stl_mm(path: str | Path) -> trimesh.Trimesh:
    """An STL file in millimetres (the record's gripper files) as a mesh in metres, its vertices merged by
    position as a slicer merges them (so the printed body is what closes the volume)."""
    mesh = trimesh.load_mesh(str(path), file_type="stl")
    mesh.apply_scale(MILLIMETRE)
    return mesh


def box_inertia(size: np.ndarray, mass: float) -> np.ndarray:
    """(3, 3) inertia (kg·m²) of a solid box of edge lengths ``size`` (m) about its centre, box axes."""
    x, y, z = np.asarray(size, dtype=float) ** 2
    return mass / 12.0 * np.diag([y + z, x + z, x + y])


def object_inertial(mesh_m: trimesh.Trimesh, mass: float) -> Inertial:
    """The object's mass properties for a known ``mass`` (kg), uniform density, object frame. A mesh that
    does not close a volume counts as its axis-aligned bounding box."""
    try:
        unit = mesh_inertial(mesh_m, 1.0)
    except ValueError:
        lo, hi = np.asarray(mesh_m.bounds, dtype=float)
        return Inertial(float(mass), (lo + hi) / 2, box_inertia(hi - lo, mass))
    return Inertial(float(mass), unit.com, unit.inertia * (mass / unit.mass))


def grasp_tcp(contacts_base: np.ndarray, T_base_flange: np.ndarray) -> np.ndarray:
    """4×4 TCP in the tool0 frame: at the centroid of the contacts (base frame, m) with tool0's axes, for
    tool0 at ``T_base_flange`` at the grasp."""
    out = np.eye(4)
    out[:3, 3] = transform_points(invert(T_base_flange), np.asarray(contacts_base, dtype=float)).mean(axis=0)
    return out


def held_object(
    mesh_m: trimesh.Trimesh,
    mass: float,
    T_base_object: np.ndarray,
    T_base_flange: np.ndarray,
    T_flange_tcp: np.ndarray,
    filename: str = "object.stl",
    scale: float = 1.0,
) -> HeldObject:
    """The object (mesh in its own frame, metres) as held at the grasp: tool0 at ``T_base_flange``, the
    object at ``T_base_object`` (both base frame)."""
    T_tcp_object = invert(T_flange_tcp) @ invert(T_base_flange) @ T_base_object
    return HeldObject(MeshFile(filename, scale), T_tcp_object, object_inertial(mesh_m, mass))


def describe_gripper(
    gripper_mesh_m: trimesh.Trimesh,
    T_flange_tcp: np.ndarray,
    density: float,
    body_file: MeshFile = MeshFile("gripper.stl", MILLIMETRE),
    pads_file: MeshFile | None = MeshFile("gripper_pads.stl", MILLIMETRE),
    obj: HeldObject | None = None,
) -> GripperDescription:
    """The description of a gripper body (tool0 frame, metres; the pads are part of it) printed in a
    material of ``density`` kg/m³. The files name the meshes the description shows, the record's by
    default (millimetres)."""
    return GripperDescription(body_file, pads_file, mesh_inertial(gripper_mesh_m, density), T_flange_tcp, obj)


def gripper_urdf(desc: GripperDescription) -> str:
    """A standalone URDF: root link ``tool0`` → ``gripper`` → ``gripper_tcp``, and the held object as a
    commented-out link on the TCP. Mesh file names are written as given (relative to the URDF for the
    record's)."""
    robot = ElementTree.Element("robot", name=desc.name)
    robot.append(ElementTree.Comment(_header(desc, "URDF")))
    ElementTree.SubElement(robot, "link", name=FLANGE_FRAME)
    robot.extend(_gripper_elements(desc, prefix="", parent=FLANGE_FRAME, mesh_dir=""))
    if desc.held_object is not None:
        block = "".join(_text(e) for e in _object_elements(desc.held_object, prefix="", mesh_dir=""))
        robot.append(ElementTree.Comment(f" the held object, for planning with it attached: uncomment\n{block}\n"))
    return XML_DECLARATION + _text(robot)


def gripper_xacro(desc: GripperDescription) -> str:
    """A xacro file with the macro ``passive_gripper(prefix, parent, mesh_dir, attach_object)``.

    ``prefix`` goes before every link and joint name, ``parent`` is the link to mount on (a UR ``tool0``,
    e.g. ``${prefix}tool0``), ``mesh_dir`` goes before every mesh file name (default: the folder of the
    xacro file, as a ``file://`` URI when xacro opened the file by an absolute path, as ``ros2 launch`` and
    ``$(find ...)`` do), ``attach_object`` (default false) adds the held object on the TCP."""
    ElementTree.register_namespace("xacro", XACRO_NS)
    robot = ElementTree.Element("robot", name=desc.name)
    robot.append(ElementTree.Comment(_header(desc, "xacro") + _XACRO_USAGE))
    here = "xacro.abs_filename('')"
    ElementTree.SubElement(
        robot,
        f"{{{XACRO_NS}}}property",
        name=f"{MACRO_NAME}_mesh_dir",
        value=f"${{('file://' if {here}.startswith('/') else '') + {here}}}",
        lazy_eval="false",  # now, while this file is the one xacro reads, not when the macro is called
    )
    params = f"prefix parent mesh_dir:=${{{MACRO_NAME}_mesh_dir}} attach_object:=false"
    macro = ElementTree.SubElement(robot, f"{{{XACRO_NS}}}macro", name=MACRO_NAME, params=params)
    macro.extend(_gripper_elements(desc, prefix="${prefix}", parent="${parent}", mesh_dir="${mesh_dir}"))
    if desc.held_object is not None:
        attach = ElementTree.SubElement(macro, f"{{{XACRO_NS}}}if", value="${attach_object}")
        attach.extend(_object_elements(desc.held_object, prefix="${prefix}", mesh_dir="${mesh_dir}"))
    return XML_DECLARATION + _text(robot)


_XACRO_USAGE = """
Use (in a robot's xacro, after the UR macro):
  <xacro:include filename="$(find my_description)/urdf/gripper.urdf.xacro"/>
  <xacro:passive_gripper prefix="" parent="tool0"/>
Arguments: prefix (before every link and joint name), parent (the link to mount on), mesh_dir (before every
mesh file name; default this file's folder; e.g. package://my_description/meshes/), attach_object (true adds
the held object on the TCP, for planning with it attached).
"""


def _header(desc: GripperDescription, kind: str) -> str:
    i = desc.inertial
    return (
        f"\n{desc.name} ({kind}), written by pg_topopt.robot_description.\n"
        f"Frames: the gripper link is {FLANGE_FRAME} (UR flange, Z out of the flange face); {TCP_LINK} is at\n"
        f"the centroid of the three contacts, axes of {FLANGE_FRAME}. Units: metres, kilograms; the gripper\n"
        f"meshes are in {_unit_name(desc.body.scale)} (scale {desc.body.scale:g}).\n"
        f"Printed body: {1000 * i.mass:.1f} g, centre of mass {_vector(i.com * 1000, '.2f')} mm in {FLANGE_FRAME}.\n"
    )


def _unit_name(scale: float) -> str:
    return {MILLIMETRE: "millimetres", 1.0: "metres"}.get(scale, f"units of {scale:g} m")


def _gripper_elements(desc: GripperDescription, prefix: str, parent: str, mesh_dir: str) -> list:
    """Mount joint, gripper link, TCP joint and TCP link; names and file names prefixed as given."""
    body = ElementTree.Element("link", name=f"{prefix}{BODY_LINK}")
    body.append(_inertial(desc.inertial))
    body.append(_visual(desc.body, mesh_dir, f"{prefix}{BODY_LINK}_body", BODY_COLOUR))
    if desc.pads is not None:  # the pads are part of the body: shown in their own colour, not collided twice
        body.append(_visual(desc.pads, mesh_dir, f"{prefix}{BODY_LINK}_pads", PADS_COLOUR))
    body.append(_collision(desc.body, mesh_dir))
    tcp = ElementTree.Element("link", name=f"{prefix}{TCP_LINK}")
    return [
        _fixed_joint(f"{prefix}{BODY_LINK}_mount", parent, f"{prefix}{BODY_LINK}", np.eye(4)),
        body,
        _fixed_joint(f"{prefix}{TCP_LINK}_joint", f"{prefix}{BODY_LINK}", f"{prefix}{TCP_LINK}", desc.T_flange_tcp),
        tcp,
    ]


def _object_elements(obj: HeldObject, prefix: str, mesh_dir: str) -> list:
    link = ElementTree.Element("link", name=f"{prefix}{OBJECT_LINK}")
    link.append(_inertial(obj.inertial))
    link.append(_visual(obj.mesh, mesh_dir, f"{prefix}{OBJECT_LINK}", OBJECT_COLOUR))
    link.append(_collision(obj.mesh, mesh_dir))
    joint = _fixed_joint(
        f"{prefix}{OBJECT_LINK}_joint", f"{prefix}{TCP_LINK}", f"{prefix}{OBJECT_LINK}", obj.T_tcp_object
    )
    return [joint, link]


def _fixed_joint(name: str, parent: str, child: str, T_parent_child: np.ndarray) -> ElementTree.Element:
    joint = ElementTree.Element("joint", name=name, type="fixed")
    ElementTree.SubElement(joint, "parent", link=parent)
    ElementTree.SubElement(joint, "child", link=child)
    joint.append(_origin(T_parent_child))
    return joint


def _inertial(i: Inertial) -> ElementTree.Element:
    out = ElementTree.Element("inertial")
    T = np.eye(4)
    T[:3, 3] = i.com
    out.append(_origin(T))
    ElementTree.SubElement(out, "mass", value=_number(i.mass))
    m = i.inertia
    ElementTree.SubElement(
        out,
        "inertia",
        ixx=_number(m[0, 0]),
        ixy=_number(m[0, 1]),
        ixz=_number(m[0, 2]),
        iyy=_number(m[1, 1]),
        iyz=_number(m[1, 2]),
        izz=_number(m[2, 2]),
    )
    return out


def _visual(mesh: MeshFile, mesh_dir: str, material: str, colour: str) -> ElementTree.Element:
    out = ElementTree.Element("visual")
    out.append(_geometry(mesh, mesh_dir))
    ElementTree.SubElement(ElementTree.SubElement(out, "material", name=material), "color", rgba=colour)
    return out


def _collision(mesh: MeshFile, mesh_dir: str) -> ElementTree.Element:
    out = ElementTree.Element("collision")
    out.append(_geometry(mesh, mesh_dir))
    return out


def _geometry(mesh: MeshFile, mesh_dir: str) -> ElementTree.Element:
    out = ElementTree.Element("geometry")
    ElementTree.SubElement(out, "mesh", filename=f"{mesh_dir}{mesh.filename}", scale=_vector([mesh.scale] * 3))
    return out


def _origin(T: np.ndarray) -> ElementTree.Element:
    """URDF origin of a 4×4: xyz (m) and rpy (rad; fixed axes x, y, z, as URDF composes them)."""
    rpy = Rotation.from_matrix(np.asarray(T)[:3, :3]).as_euler("xyz")
    return ElementTree.Element("origin", xyz=_vector(np.asarray(T)[:3, 3]), rpy=_vector(rpy))


def _number(x: float, spec: str = ".12g") -> str:
    return format(float(x) + 0.0, spec)  # + 0.0 turns -0.0 into 0.0


def _vector(v, spec: str = ".12g") -> str:
    return " ".join(_number(x, spec) for x in v)


def _text(element: ElementTree.Element) -> str:
    ElementTree.indent(element, space="  ")
    return ElementTree.tostring(element, encoding="unicode") + "\n"
