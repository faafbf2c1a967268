"""The gripper's robot description: mass and inertia against a box's closed form and trimesh, the URDF read
by Pinocchio and by urdfdom's ``check_urdf``, the TCP at the contacts' centroid by forward kinematics, the
held object where the scene has it, and the xacro macro expanded onto the UR5 description.

The ``xacro`` package is not a dependency, so :func:`expand_macro` expands the macro here with the subset
of xacro the generated file uses (eager properties, macro parameters with defaults, ``${...}``
expressions, ``xacro:if``) and fails on anything else left over.
"""

from __future__ import annotations

import itertools
import os
import re
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
import pytest
import trimesh

from pg_core.robot import default_robot
from pg_core.transforms import invert, transform_points, xyzrpy_to_matrix
from pg_topopt import export
from pg_topopt import robot_description as rd

DENSITY = 1040.0  # kg/m³, the default print material (pg_core.params TopoptParams.density)
XACRO = f"{{{rd.XACRO_NS}}}"


def box_at(size, T: np.ndarray) -> trimesh.Trimesh:
    return trimesh.creation.box(size, T)


def gripper_like() -> tuple[trimesh.Trimesh, np.ndarray]:
    """A mount plate on the flange face and three prongs to three contacts (tool0 frame, metres): the body
    and the contacts (3, 3)."""
    contacts = np.array([[0.03, 0.0, 0.09], [-0.015, 0.026, 0.1], [-0.015, -0.026, 0.085]])
    parts = [
        trimesh.creation.cylinder(
            radius=0.0315, height=0.008, transform=trimesh.transformations.translation_matrix([0, 0, 0.004])
        )
    ]
    for c in contacts:
        for a, b in itertools.pairwise([np.array([0.0, 0.0, 0.008]), c * [0.5, 0.5, 0.6], c]):
            parts.append(trimesh.creation.cylinder(radius=0.004, segment=[a, b], sections=24))
            parts.append(trimesh.creation.icosphere(subdivisions=2, radius=0.004).apply_translation(b))
    return trimesh.boolean.union(parts, engine="manifold"), contacts


def grasp_pose() -> np.ndarray:
    """tool0 at the grasp, base frame: a UR5 configuration's flange."""
    return default_robot().fk(np.array([0.3, -1.2, 1.6, -1.9, -1.5, 0.2]))


def check_urdf(path: Path) -> str:
    """urdfdom's ``check_urdf`` on ``path`` (the cmeel-urdfdom wheel's launcher beside this Python)."""
    exe = Path(sys.executable).with_name("check_urdf")
    assert exe.is_file(), f"check_urdf not found at {exe}: is the cmeel-urdfdom wheel installed?"
    done = subprocess.run([str(exe), str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def frame_in_root(model: pin.Model, name: str, q: np.ndarray | None = None) -> np.ndarray:
    """4×4 of frame ``name`` in the model's root frame (forward kinematics at ``q``, neutral by default)."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model) if q is None else q)
    return data.oMf[model.getFrameId(name)].homogeneous


def uncommented(urdf: str) -> str:
    """The URDF with its commented-out held object put back in."""
    return re.sub(r"<!-- the held object[^\n]*\n(.*?)-->", r"\1", urdf, flags=re.S)


def test_box_inertial_is_the_closed_form():
    size = np.array([0.04, 0.06, 0.02])
    T = xyzrpy_to_matrix([0.01, -0.02, 0.05], [0.4, -0.3, 1.1])
    inertial = rd.mesh_inertial(box_at(size, T), DENSITY)
    mass = DENSITY * np.prod(size)
    assert inertial.mass == pytest.approx(mass, rel=1e-9)
    np.testing.assert_allclose(inertial.com, T[:3, 3], atol=1e-12)
    expected = T[:3, :3] @ rd.box_inertia(size, mass) @ T[:3, :3].T
    np.testing.assert_allclose(inertial.inertia, expected, rtol=1e-9, atol=1e-15)
    assert rd.box_inertia(size, mass)[0, 0] == pytest.approx(mass * (0.06**2 + 0.02**2) / 12)


def test_urdf_inertia_of_a_turned_box_is_the_closed_form():
    """Every product of inertia is large here, so each URDF attribute's sign and place are checked."""
    size = np.array([0.03, 0.08, 0.015])
    T = xyzrpy_to_matrix([0.02, 0.01, 0.06], [0.7, 0.5, -0.9])
    desc = rd.describe_gripper(box_at(size, T), np.eye(4), DENSITY)
    model = pin.buildModelFromXML(rd.gripper_urdf(desc), pin.JointModelFreeFlyer())
    mass = DENSITY * np.prod(size)
    expected = T[:3, :3] @ rd.box_inertia(size, mass) @ T[:3, :3].T
    assert np.abs(expected[np.triu_indices(3, 1)]).min() > 0.1 * np.abs(expected).max()
    assert model.inertias[1].mass == pytest.approx(mass, rel=1e-9)
    np.testing.assert_allclose(model.inertias[1].lever, T[:3, 3], atol=1e-12)
    np.testing.assert_allclose(model.inertias[1].inertia, expected, rtol=1e-9, atol=1e-15)


def test_open_mesh_has_no_mass_and_the_object_falls_back_to_its_box():
    open_box = box_at([0.02, 0.02, 0.02], np.eye(4))
    open_box.update_faces(np.arange(len(open_box.faces)) != 0)
    with pytest.raises(ValueError, match="watertight"):
        rd.mesh_inertial(open_box, DENSITY)
    inertial = rd.object_inertial(open_box, 0.3)
    assert inertial.mass == 0.3
    np.testing.assert_allclose(inertial.inertia, rd.box_inertia([0.02] * 3, 0.3), rtol=1e-12)
    cylinder = trimesh.creation.cylinder(radius=0.02, height=0.1, sections=256)
    held = rd.object_inertial(cylinder, 0.5)
    assert held.inertia[2, 2] == pytest.approx(0.5 * 0.02**2 / 2, rel=1e-3)  # m r² / 2 about the axis


def test_grasp_tcp_is_the_contacts_centroid_in_tool0():
    _, contacts_f = gripper_like()
    T_base_flange = grasp_pose()
    T = rd.grasp_tcp(transform_points(T_base_flange, contacts_f), T_base_flange)
    np.testing.assert_allclose(T[:3, 3], contacts_f.mean(axis=0), atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)


@pytest.fixture(scope="module")
def described(tmp_path_factory) -> SimpleNamespace:
    """The gripper-like body described as in a record: URDF and xacro written beside its mm STL files."""
    body, contacts_f = gripper_like()
    T_base_flange = grasp_pose()
    T_flange_tcp = rd.grasp_tcp(transform_points(T_base_flange, contacts_f), T_base_flange)
    T_base_object = T_base_flange @ xyzrpy_to_matrix([0.0, 0.0, 0.09], [0.2, 0.0, 0.5])
    obj_mesh = box_at([0.05, 0.07, 0.04], np.eye(4))
    obj = rd.held_object(obj_mesh, 0.2, T_base_object, T_base_flange, T_flange_tcp)
    desc = rd.describe_gripper(body, T_flange_tcp, DENSITY, obj=obj)
    folder = tmp_path_factory.mktemp("description")
    export.write_stl_mm(body, folder / "gripper.stl", "body")
    (folder / "gripper.urdf").write_text(rd.gripper_urdf(desc))
    (folder / "gripper.urdf.xacro").write_text(rd.gripper_xacro(desc))
    return SimpleNamespace(
        body=body, contacts_f=contacts_f, desc=desc, folder=folder, T_base_flange=T_base_flange,
        T_base_object=T_base_object, T_flange_tcp=T_flange_tcp,
    )  # fmt: skip


def test_urdf_parses_with_urdfdom(described):
    out = check_urdf(described.folder / "gripper.urdf")
    assert "root Link: tool0" in out and "gripper_tcp" in out
    (described.folder / "with_object.urdf").write_text(uncommented((described.folder / "gripper.urdf").read_text()))
    assert "gripper_object" in check_urdf(described.folder / "with_object.urdf")


def test_urdf_mass_and_inertia_match_trimesh(described):
    """Pinocchio gathers the fixed gripper link's inertial into the free-flyer joint at tool0."""
    model = pin.buildModelFromXML((described.folder / "gripper.urdf").read_text(), pin.JointModelFreeFlyer())
    inertia = model.inertias[1]
    body = described.body.copy()
    body.density = DENSITY
    props = body.mass_properties
    assert inertia.mass == pytest.approx(props.mass, rel=0.01)
    assert inertia.mass == pytest.approx(DENSITY * described.body.volume, rel=1e-9)
    np.testing.assert_allclose(inertia.lever, props.center_mass, atol=0.01 * np.linalg.norm(props.center_mass))
    scale = np.abs(props.inertia).max()
    np.testing.assert_allclose(inertia.inertia, props.inertia, atol=0.01 * scale)
    assert np.all(np.linalg.eigvalsh(inertia.inertia) > 0)


def test_mass_from_the_written_mm_stl_matches_the_mesh(described):
    read = rd.read_stl_mm(described.folder / "gripper.stl")
    assert read.is_watertight
    again = rd.mesh_inertial(read, DENSITY)
    assert again.mass == pytest.approx(described.desc.inertial.mass, rel=0.01)
    scale = np.abs(described.desc.inertial.inertia).max()
    np.testing.assert_allclose(again.inertia, described.desc.inertial.inertia, atol=0.01 * scale)


def test_tcp_frame_is_at_the_grasp_centroid(described):
    model = pin.buildModelFromXML((described.folder / "gripper.urdf").read_text())
    T = frame_in_root(model, rd.TCP_LINK)
    np.testing.assert_allclose(T[:3, 3], described.contacts_f.mean(axis=0), atol=1e-9)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-9)


def test_held_object_sits_where_the_scene_has_it(described):
    model = pin.buildModelFromXML(uncommented((described.folder / "gripper.urdf").read_text()))
    T = frame_in_root(model, rd.OBJECT_LINK)
    np.testing.assert_allclose(T, invert(described.T_base_flange) @ described.T_base_object, atol=1e-9)
    assert model.inertias[0].mass == pytest.approx(described.desc.inertial.mass + 0.2, rel=1e-9)


def test_mesh_references_are_relative_and_scaled_to_metres(described):
    root = ElementTree.fromstring((described.folder / "gripper.urdf").read_text())
    meshes = root.findall(".//mesh")
    assert {m.get("filename") for m in meshes} == {"gripper.stl", "gripper_pads.stl"}
    assert {m.get("scale") for m in meshes} == {"0.001 0.001 0.001"}
    assert "units: millimetres" in (described.folder / "gripper.stl").read_bytes()[:80].decode()


# ---------------------------------------------------------------- xacro


def evaluate(text: str, symbols: dict):
    """``${expr}`` in ``text`` evaluated over ``symbols``; a text that is one expression keeps its type."""
    whole = re.fullmatch(r"\$\{([^}]*)\}", text)
    if whole:
        return eval(whole.group(1), {"__builtins__": {}}, symbols)
    return re.sub(r"\$\{([^}]*)\}", lambda m: str(eval(m.group(1), {"__builtins__": {}}, symbols)), text)


def truthy(value) -> bool:
    if isinstance(value, str):
        assert value in ("true", "false", "1", "0"), value
        return value in ("true", "1")
    return bool(value)


def expand_macro(xacro_path: Path, **args: str) -> list[ElementTree.Element]:
    """The elements of one call of the file's macro with ``args``, xacro as ``xacro`` itself would read
    the file by this (absolute) path."""
    root = ElementTree.parse(xacro_path).getroot()
    helpers = SimpleNamespace(abs_filename=lambda name: os.path.join(os.path.dirname(xacro_path), name))
    symbols: dict = {"xacro": helpers}
    for prop in root.findall(f"{XACRO}property"):
        assert prop.get("lazy_eval") == "false"
        symbols[prop.get("name")] = evaluate(prop.get("value"), symbols)
    (macro,) = root.findall(f"{XACRO}macro")
    for param in macro.get("params").split():
        name, _, default = param.partition(":=")
        symbols[name] = args.pop(name) if name in args else evaluate(default, symbols)
    assert not args, f"the macro has no parameters {sorted(args)}"

    def expand(element: ElementTree.Element) -> list[ElementTree.Element]:
        if element.tag == f"{XACRO}if":
            return (
                [e for child in element for e in expand(child)]
                if truthy(evaluate(element.get("value"), symbols))
                else []
            )
        assert not element.tag.startswith(XACRO), f"unexpanded {element.tag}"
        out = ElementTree.Element(element.tag, {k: str(evaluate(v, symbols)) for k, v in element.attrib.items()})
        out.extend(e for child in element for e in expand(child))
        return [out]

    return [e for child in macro for e in expand(child)]


def ur5_with(elements: list[ElementTree.Element]) -> str:
    """The project's UR5 URDF with ``elements`` appended."""
    robot = ElementTree.parse(default_robot().urdf).getroot()
    robot.extend(elements)
    text = ElementTree.tostring(robot, encoding="unicode")
    assert "${" not in text and "$(" not in text and rd.XACRO_NS not in text
    return text


def test_xacro_mounts_the_gripper_on_the_ur5_tool0(described, tmp_path):
    xacro_path = described.folder / "gripper.urdf.xacro"
    urdf = ur5_with(expand_macro(xacro_path, prefix="", parent="tool0"))
    (tmp_path / "ur5_gripper.urdf").write_text(urdf)
    check_urdf(tmp_path / "ur5_gripper.urdf")
    root = ElementTree.fromstring(urdf)
    mesh_dir = f"file://{described.folder}/"
    assert {m.get("filename") for m in root.iterfind(".//link[@name='gripper']//mesh")} == {
        mesh_dir + "gripper.stl",
        mesh_dir + "gripper_pads.stl",
    }
    assert root.find(".//link[@name='gripper_object']") is None  # attach_object defaults to false
    model = pin.buildModelFromXML(urdf)
    q = np.array([0.3, -1.2, 1.6, -1.9, -1.5, 0.2])
    np.testing.assert_allclose(frame_in_root(model, "tool0", q), described.T_base_flange, atol=1e-9)
    np.testing.assert_allclose(
        frame_in_root(model, rd.TCP_LINK, q), described.T_base_flange @ described.T_flange_tcp, atol=1e-9
    )


def test_xacro_prefix_mesh_dir_and_attached_object(described):
    elements = expand_macro(
        described.folder / "gripper.urdf.xacro",
        prefix="right_",
        parent="tool0",
        mesh_dir="package://my_description/meshes/",
        attach_object="true",
    )
    urdf = ur5_with(elements)
    root = ElementTree.fromstring(urdf)
    names = {e.get("name") for e in elements}
    assert names == {
        f"right_{n}"
        for n in (
            "gripper_mount",
            "gripper",
            "gripper_tcp_joint",
            "gripper_tcp",
            "gripper_object_joint",
            "gripper_object",
        )
    }
    files = {m.get("filename") for m in root.iterfind(".//link[@name='right_gripper_object']//mesh")}
    assert files == {"package://my_description/meshes/object.stl"}
    model = pin.buildModelFromXML(urdf)
    q = np.array([0.3, -1.2, 1.6, -1.9, -1.5, 0.2])
    np.testing.assert_allclose(frame_in_root(model, "right_gripper_object", q), described.T_base_object, atol=1e-9)
