"""The record's robot description: :func:`build_record` on a run with a designed gripper writes
gripper.urdf and its xacro beside the meshes they name, with the body's mass, the TCP at the grasp and the
held object where the record places it; a body that closes no volume gets no description.

The run is built by hand: a box placed by ``make_scene``, three contacts on its face towards the flange,
and a gripper (mount plate and three prongs to the contacts) written as the topology stage writes it
(``pg_topopt.export``, millimetres).
"""

from __future__ import annotations

import itertools
import json
import re
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin
import pytest
import trimesh

from pg_bringup.design_record import RunOutcome, build_record
from pg_core.params import Params
from pg_core.record import write_record
from pg_core.scene import make_scene
from pg_core.transforms import invert, pose_to_matrix, transform_points
from pg_topopt import export


def contacts_on_front(scene) -> tuple[np.ndarray, np.ndarray]:
    """Three points (base frame, m) on the object's face nearest the flange, with its outward normals."""
    mesh = scene.mesh
    centre = mesh.bounds.mean(axis=0)
    offsets = np.array([[0.012, 0.0, 0.01], [-0.012, 0.0, 0.01], [0.0, 0.0, -0.015]])
    guess = centre + offsets - 0.5 * (centre - scene.ffo)
    points, _, faces = trimesh.proximity.closest_point(mesh, guess)
    return points, mesh.face_normals[faces]


def gripper_to(contacts_f: np.ndarray) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """Body and pads in the flange frame (m): a plate on the flange face, a prong to each contact."""
    plate = trimesh.transformations.translation_matrix([0.0, 0.0, 0.004])
    parts = [trimesh.creation.cylinder(radius=0.0315, height=0.008, transform=plate)]
    for c in contacts_f:
        for a, b in itertools.pairwise([np.array([0.0, 0.0, 0.008]), c * [0.6, 0.6, 0.7], c]):
            parts.append(trimesh.creation.cylinder(radius=0.003, segment=[a, b], sections=16))
            parts.append(trimesh.creation.icosphere(subdivisions=1, radius=0.003).apply_translation(b))
    body = trimesh.boolean.union(parts, engine="manifold")
    spheres = [trimesh.creation.icosphere(subdivisions=2, radius=0.004).apply_translation(c) for c in contacts_f]
    pads = trimesh.boolean.intersection([body, trimesh.boolean.union(spheres, engine="manifold")], engine="manifold")
    return body, pads


def designed_run(work: Path, open_body: bool = False) -> tuple[RunOutcome, trimesh.Trimesh]:
    """A run that got as far as the gripper's files; ``open_body``: gripper.stl is missing a face."""
    params = Params()
    scene = make_scene(trimesh.creation.box([0.05, 0.05, 0.1]), params.scene, source="box.stl")
    contacts, normals = contacts_on_front(scene)
    body, pads = gripper_to(transform_points(invert(scene.T_base_flange), contacts))
    written = body.copy()
    if open_body:
        written.update_faces(np.arange(len(written.faces)) != 0)
    stl = export.write_stl_mm(written, work / "gripper.stl", "body")
    pads_stl = export.write_stl_mm(pads, work / "gripper_pads.stl", "contact pads")
    run = RunOutcome(scene=scene, params=params, source="box.stl")
    run.candidate = dict(
        contacts=contacts,
        normals=normals,
        forces=-0.4 * normals,
        rank=0,
        partial_min_wrench=0.1,
        finger_length=0.1,
    )
    lo, hi = body.bounds
    run.topology = {"grid": [30, 40, 50], "voxel_m": 0.002, "active_voxels": 41000, "dofs": 190000, "iterations": 50,
                    "solves": 50, "solve_s": 60.5, "seconds": 75.0}  # fmt: skip
    run.gripper = dict(
        mass_kg=body.volume * params.topopt.density,
        volume_m3=body.volume,
        voxel_m=0.002,
        bbox_min=lo,
        bbox_max=hi,
        stl=str(stl),
        pads=str(pads_stl),
        threemf="",
    )
    return run, body


def check_urdf(path: Path) -> str:
    """urdfdom's ``check_urdf`` (the cmeel-urdfdom wheel's launcher beside this Python)."""
    exe = Path(sys.executable).with_name("check_urdf")
    done = subprocess.run([str(exe), str(path)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stdout + done.stderr
    return done.stdout


def uncommented(urdf: str) -> str:
    """The URDF with its commented-out held object put back in."""
    return re.sub(r"<!-- the held object[^\n]*\n(.*?)-->", r"\1", urdf, flags=re.S)


def frame_in_root(urdf: str, name: str) -> np.ndarray:
    model = pin.buildModelFromXML(urdf)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    return data.oMf[model.getFrameId(name)].homogeneous


@pytest.fixture(scope="module")
def written(tmp_path_factory) -> tuple[Path, dict, RunOutcome, trimesh.Trimesh]:
    work = tmp_path_factory.mktemp("topopt")
    run, body = designed_run(work)
    record, files = build_record(run)
    folder = write_record(work.parent / "record", record, files).parent
    return folder, json.loads((folder / "design.json").read_text()), run, body


def test_the_record_keeps_the_topology_runs_grid_and_cost(written):
    _, record, run, _ = written
    assert record["topology"] == run.topology


def test_the_record_lists_and_holds_the_description(written):
    folder, record, _, _ = written
    for name in ("gripper.urdf", "gripper.urdf.xacro"):
        assert (folder / name).is_file() and record["files"][name]
    assert record["gripper"]["urdf"] == "gripper.urdf" and record["gripper"]["xacro"] == "gripper.urdf.xacro"
    check_urdf(folder / "gripper.urdf")
    (folder.parent / "with_object.urdf").write_text(uncommented((folder / "gripper.urdf").read_text()))
    assert "gripper_object" in check_urdf(folder.parent / "with_object.urdf")


def test_every_mesh_the_description_names_is_in_the_record(written):
    folder, _, _, _ = written
    urdf = ElementTree.fromstring(uncommented((folder / "gripper.urdf").read_text()))
    names = {m.get("filename") for m in urdf.iter("mesh")}
    assert names == {"gripper.stl", "gripper_pads.stl", "object.stl"}
    assert all((folder / name).is_file() for name in names)
    xacro = ElementTree.fromstring((folder / "gripper.urdf.xacro").read_text())
    assert {m.get("filename").removeprefix("${mesh_dir}") for m in xacro.iter("mesh")} == names


def test_mass_tcp_and_object_match_the_record(written):
    folder, record, run, body = written
    urdf = (folder / "gripper.urdf").read_text()
    model = pin.buildModelFromXML(urdf, pin.JointModelFreeFlyer())
    density = record["parameters"]["topopt"]["density"]
    assert model.inertias[1].mass == pytest.approx(density * body.volume, rel=0.01)
    assert model.inertias[1].mass == pytest.approx(record["gripper"]["mass_g"] / 1000, rel=0.01)
    np.testing.assert_allclose(model.inertias[1].lever, record["gripper"]["com_m"], atol=1e-9)
    np.testing.assert_allclose(model.inertias[1].inertia, record["gripper"]["inertia_kg_m2"], rtol=1e-9, atol=1e-15)
    T_base_flange = run.scene.T_base_flange
    contacts = np.array([c["position"] for c in record["grasp"]["contacts"]])
    centroid = transform_points(invert(T_base_flange), contacts).mean(axis=0)
    np.testing.assert_allclose(frame_in_root(urdf, "gripper_tcp")[:3, 3], centroid, atol=1e-9)
    np.testing.assert_allclose(record["gripper"]["tcp_in_tool0"][:3], centroid, atol=1e-9)
    T_base_object = pose_to_matrix(record["object"]["pose_in_base"])
    T = frame_in_root(uncommented(urdf), "gripper_object")
    np.testing.assert_allclose(T, invert(T_base_flange) @ T_base_object, atol=1e-9)


def test_a_body_that_closes_no_volume_gets_no_description(tmp_path):
    run, _ = designed_run(tmp_path, open_body=True)
    record, files = build_record(run)
    assert "gripper.urdf" not in files and "gripper.urdf.xacro" not in files
    assert "gripper.urdf" not in record["files"] and "urdf" not in record["gripper"]
    assert "gripper.stl" in files
