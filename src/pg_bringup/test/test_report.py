"""report.html of a design record: self-contained, every section present, pictures that decode and show
something, PASS/FAIL rows, a failed record that still renders with its error, and the page opened in
headless Chromium.

The record is built here without the stage libraries: a block with a front pocket placed by
``make_scene``, three contacts on its faces, a gripper (mount plate + three prongs along the skeleton) in
the flange frame in millimetres, a straight approach from ``solve_ik``, and the pick timed by
``pg_pick.timing.plan_pick`` and written with its CSV writer.
"""

from __future__ import annotations

import base64
import io
import itertools
import math
import re
import shutil
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh
from PIL import Image

from pg_bringup.report import (
    REPORT_NAME,
    cone_triangles,
    decimate,
    load_view,
    phase_spans,
    verification_table,
    write_report,
)
from pg_core.params import Params
from pg_core.record import write_record
from pg_core.robot import default_robot, solve_ik
from pg_core.scene import make_scene
from pg_core.transforms import invert, matrix_to_pose, transform_points
from pg_pick.timing import PHASES, plan_pick, write_trajectory_csv

MM = 1000.0
CHROMIUM_INSTALL = "apt-get update && apt-get install -y chromium"
CHECKS = {
    "grasp_stability": {"value": 0.12, "tolerance": 0.0, "unit": "N/N", "passed": True, "detail": "re-checked"},
    "max_penetration": {"value": 0.0003, "tolerance": 0.0005, "unit": "m", "passed": True, "detail": "2000 poses"},
    "floor_clearance": {"value": 0.021, "tolerance": 0.0, "unit": "m", "passed": True, "detail": "gripper and arm"},
    "contact_touch": {"value": 0.0004, "tolerance": 0.001, "unit": "m", "passed": True, "detail": "3 of 3"},
}


def slot_block() -> trimesh.Trimesh:
    """60 × 40 × 70 mm block (object frame, metres, base on z = 0) with a 20 × 18 × 25 mm pocket in its
    front face (−y, towards the robot)."""
    block = trimesh.creation.box([0.06, 0.04, 0.07], trimesh.transformations.translation_matrix([0, 0, 0.035]))
    pocket = trimesh.creation.box([0.02, 0.036, 0.025], trimesh.transformations.translation_matrix([0, -0.02, 0.0375]))
    return trimesh.boolean.difference([block, pocket], engine="manifold")


def contacts_on(mesh_base: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray]:
    """Three surface points (base frame, m) with outward normals: both side faces near the front and the
    pocket's floor."""
    lo, hi = mesh_base.bounds
    cx, front = (lo[0] + hi[0]) / 2, lo[1]
    guess = np.array([[lo[0], front + 0.01, 0.04], [hi[0], front + 0.01, 0.04], [cx, front + 0.009, 0.025]])
    points, _, faces = trimesh.proximity.closest_point(mesh_base, guess)
    return points, mesh_base.face_normals[faces]


def skeleton_to(contacts_flange: np.ndarray, normals_flange: np.ndarray) -> np.ndarray:
    """(3, 4, 3) fingers in the flange frame (m): flange origin, two bends that stay outside the block
    (backed off along the contact normal), the contact."""
    fingers = []
    for c, n in zip(contacts_flange, normals_flange):
        near = c + 0.008 * n
        mid = near - np.array([0.0, 0.0, 0.03])  # tool0 z: towards the object; the bend is 3 cm before it
        fingers.append([np.zeros(3), mid * [0.6, 0.6, 1.0], near, c])
    return np.array(fingers)


def gripper_mesh(skeleton: np.ndarray) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """Gripper and pads in the flange frame, MILLIMETRES: an ISO mount plate on the flange face and a
    prong along each finger."""
    parts = [
        trimesh.creation.cylinder(
            radius=31.5, height=8.0, transform=trimesh.transformations.translation_matrix([0, 0, 4])
        )
    ]
    for finger in skeleton * MM:
        for a, b in itertools.pairwise(finger):
            parts.append(trimesh.creation.cylinder(radius=3.0, segment=[a, b], sections=16))
            parts.append(trimesh.creation.icosphere(subdivisions=1, radius=3.0).apply_translation(b))
    gripper = trimesh.boolean.union(parts, engine="manifold")
    pads = trimesh.util.concatenate(
        [trimesh.creation.icosphere(subdivisions=2, radius=4.0).apply_translation(f[-1] * MM) for f in skeleton]
    )
    return gripper, pads


def straight_approach(q_grasp: np.ndarray, distance: float, n: int) -> np.ndarray:
    """(n, 6) keyframes: tool0 on a line ``distance`` m back along its own axis to the grasp."""
    robot = default_robot()
    t_grasp = robot.fk(q_grasp)
    keyframes = [q_grasp]
    for s in np.linspace(0.0, 1.0, n)[1:]:
        target = t_grasp.copy()
        target[:3, 3] -= s * distance * t_grasp[:3, 2]
        keyframes.append(solve_ik(robot, target, keyframes[-1]))
    return np.array(keyframes[::-1])


def build_record(out: Path, success: bool = True) -> Path:
    """A realistic record folder. ``success=False``: the trajectory stage failed: a chosen grasp, but no
    keyframes, skeleton, gripper, trajectory or verification."""
    params = Params()
    robot = default_robot()
    scene = make_scene(slot_block(), params.scene)
    points, normals = contacts_on(scene.mesh)
    record = {
        "success": success,
        "error": {"code": 0, "name": "OK", "message": ""},
        "object": {
            "mesh": "object.stl",
            "source": "/data/slot_block.stl",
            "units": "mm",
            "pose_in_base": matrix_to_pose(scene.T_base_object),
        },
        "robot": {
            "urdf": str(robot.urdf),
            "base_frame": "base_link",
            "flange_frame": "tool0",
            "joint_names": list(robot.joint_names),
        },
        "grasp": {
            "contacts": [
                {"position": p, "normal": n, "force": -0.4 * n + [0, 0, 0.1]} for p, n in zip(points, normals)
            ],
            "partial_min_wrench": 0.12,
            "finger_length": 0.094,
            "rank": 0,
        },
        "parameters": params.to_dict(),
        "timing": {"candidates_s": 3.2, "trajectory_s": 41.5, "total_s": 44.9},
        "counts": {"candidates": 100, "stable": 64, "trajectory_attempts": 4},
        "files": {"object.stl": "the object, object frame, m"},
    }
    files: dict[str, bytes | Path] = {"object.stl": scene.mesh_object.export(file_type="stl")}
    if not success:
        record["error"] = {
            "code": 30,
            "name": "NO_TRAJECTORY",
            "stage": "trajectory",
            "message": "no collision-free trajectory for 4 candidates",
        }
        return write_record(out, record, files).parent
    t_flange_base = invert(scene.T_base_flange)
    skeleton = skeleton_to(transform_points(t_flange_base, points), normals @ t_flange_base[:3, :3].T)
    gripper, pads = gripper_mesh(skeleton)
    keyframes = straight_approach(scene.q_grasp, 0.06, params.traj.n_keyframes)
    traj = plan_pick(np.array(params.driver.sim_initial_joints), keyframes, params)
    csv_path = write_trajectory_csv(traj, out.parent / f"{out.name}-trajectory.csv")
    lo, hi = gripper.bounds
    record.update(
        {
            "keyframes": keyframes,
            "skeleton": skeleton,
            "gripper": {
                "mesh": "gripper.stl",
                "pads": "gripper_pads.stl",
                "mesh_units": "mm",
                "frame": "tool0",
                "mass_g": gripper.volume * 1e-3 * 1.04,
                "volume_cm3": gripper.volume * 1e-3,
                "voxel_mm": 2.0,
                "bbox_mm": [lo, hi],
            },
            "verification": CHECKS,
            "history": {
                "trajectory": [[e, 0.02 + math.exp(-e / 2500.0)] for e in range(0, 20001, 500)],
                "topology": [
                    [i, 3e-3 * (1 + 4 * math.exp(-i / 6.0)), 0.1 + 0.4 * math.exp(-i / 4.0), 0.4 * 0.9**i]
                    for i in range(1, 51)
                ],
            },
        }
    )
    record["timing"].update({"topology_s": 62.0, "verification_s": 2.1, "total_s": 109.0})
    record["files"].update(
        {
            "gripper.stl": "the gripper, tool0 frame, mm",
            "gripper_pads.stl": "contact pads, mm",
            "trajectory.csv": "the timed pick",
        }
    )
    files.update(
        {
            "gripper.stl": gripper.export(file_type="stl"),
            "gripper_pads.stl": pads.export(file_type="stl"),
            "trajectory.csv": csv_path,
        }
    )
    return write_record(out, record, files).parent


@pytest.fixture(scope="module")
def ok_report(tmp_path_factory) -> tuple[Path, str, float]:
    folder = build_record(tmp_path_factory.mktemp("report") / "slot_block")
    start = time.perf_counter()
    path = write_report(folder)
    return path, path.read_text(), time.perf_counter() - start


@pytest.fixture(scope="module")
def failed_report(tmp_path_factory) -> tuple[Path, str]:
    folder = build_record(tmp_path_factory.mktemp("report") / "failed", success=False)
    path = write_report(folder)
    return path, path.read_text()


def png_images(page: str) -> list[Image.Image]:
    return [
        Image.open(io.BytesIO(base64.b64decode(m))) for m in re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    ]


def assert_not_blank(image: Image.Image, what: str) -> None:
    gray = np.asarray(image.convert("L"), dtype=float)
    assert gray.std() > 8.0, f"{what} looks blank (grey-level std {gray.std():.2f})"
    assert (gray < 200).mean() > 0.01, f"{what} has almost no drawn pixels"


def test_report_is_self_contained(ok_report):
    path, page, _ = ok_report
    assert path.name == REPORT_NAME
    assert not re.search(r"""(?:src|href)\s*=\s*["']?\s*(?:https?|file|ftp):""", page, re.I)
    assert not re.search(r"url\(\s*['\"]?(?:https?|file|//)", page, re.I)
    assert "<script" not in page.lower() and "<link" not in page.lower()
    assert not list(path.parent.glob(".report.html*")), "the temporary file of the atomic write is left over"


def test_report_has_every_section(ok_report):
    _, page, _ = ok_report
    for ident in (
        "summary",
        "verification",
        "grasp",
        "gripper",
        "motion",
        "convergence",
        "timing",
        "parameters",
        "files",
    ):
        assert f'<section id="{ident}">' in page, ident
    assert "SUCCESS" in page and "slot_block.stl" in page
    assert "Not available" not in page, re.findall(r'class="missing">([^<]+)', page)
    assert "μ (friction coefficient)" in page and "h (flange clearance above the floor)" in page
    for name in ("object.stl", "gripper.stl", "gripper_pads.stl", "trajectory.csv", "design.json"):
        assert f"<code>{name}</code>" in page
    for phase in PHASES:
        assert f"<td>{phase}</td>" in page


def test_report_pictures_decode_and_show_something(ok_report):
    _, page, seconds = ok_report
    images = png_images(page)
    assert len(images) >= 6  # contacts, skeleton, gripper, filmstrip, convergence, joints
    for i, image in enumerate(images):
        assert image.width >= 600 and image.height >= 250
        assert_not_blank(image, f"picture {i + 1}")
    assert seconds < 60.0, f"rendering took {seconds:.1f} s"


def section(page: str, ident: str) -> str:
    match = re.search(rf'<section id="{ident}">(.*?)</section>', page, re.S)
    assert match, f"no section {ident}"
    return match.group(1)


def verdicts(html_table: str) -> dict[str, str]:
    """check name → PASS/FAIL from the rows of a verification table."""
    rows = re.findall(r"<tr><td>([^<]+)</td>(.*?)</tr>", html_table)
    out = {}
    for name, rest in rows:
        cell = re.search(r'<td class="(pass|fail)">(PASS|FAIL)</td>', rest)
        assert cell and cell.group(1) == cell.group(2).lower(), f"row {name} has no coloured verdict"
        out[name] = cell.group(2)
    return out


def test_verification_rows(ok_report):
    _, page, _ = ok_report
    assert verdicts(section(page, "verification")) == dict.fromkeys(CHECKS, "PASS")
    mixed = verification_table(
        {
            "ok": {"passed": True, "value": 1.0},
            "bad": {"passed": False, "value": 0.003, "tolerance": 0.0005, "unit": "m"},
        }
    )
    assert verdicts(mixed) == {"ok": "PASS", "bad": "FAIL"}
    assert '<td>bad</td><td class="n">0.003</td><td class="n">5.000e-04</td><td>m</td>' in mixed


def test_failed_record_renders_with_its_error(failed_report):
    _, page = failed_report
    assert "FAILED" in page and "NO_TRAJECTORY" in page
    assert "no collision-free trajectory for 4 candidates" in page and "in stage trajectory" in page
    missing = re.findall(r'class="missing">Not available: ([^<]+)', page)
    assert any("no gripper" in m for m in missing) and any("trajectory.csv" in m for m in missing)
    assert any("no verification" in m for m in missing) and any("no optimizer history" in m for m in missing)
    images = png_images(page)
    assert len(images) == 1  # the object with its contacts is all a failed trajectory stage leaves
    assert_not_blank(images[0], "the contact picture")


def test_folder_without_design_json(tmp_path):
    (tmp_path / "run.mcap").write_bytes(b"\x89MCAP0\r\n")
    page = write_report(tmp_path).read_text()
    assert "design.json could not be read" in page and "<code>run.mcap</code>" in page


def test_decimate_keeps_the_shape_within_budget():
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=10.0)  # 20480 faces
    small = decimate(sphere, 2000)
    assert 200 < len(small.faces) <= 2000
    radii = np.linalg.norm(small.vertices, axis=1)
    assert np.all(radii > 8.5) and np.all(radii <= 10.0 + 1e-9)
    assert decimate(sphere, 50000) is sphere


def test_friction_cone_opening_angle():
    axis = np.array([0.0, 0.6, 0.8])
    tri = cone_triangles(np.array([1.0, 2.0, 3.0]), axis, math.atan(0.5), 2.0, sides=12)
    rim = tri[:, 1] - [1.0, 2.0, 3.0]
    cos = rim @ axis / np.linalg.norm(rim, axis=1)
    np.testing.assert_allclose(np.arccos(cos), math.atan(0.5), atol=1e-12)
    np.testing.assert_allclose(rim @ axis, 2.0, atol=1e-12)


def test_phase_spans_tile_the_trajectory(ok_report):
    path, _, _ = ok_report
    t, phases, _, _ = load_view(path.parent).trajectory
    spans = phase_spans(t, phases)
    assert [s[0] for s in spans] == [p for p in PHASES if p in phases]
    assert spans[0][1] == 0.0 and spans[-1][2] == pytest.approx(t[-1])
    for (_, _, end), (_, start, _) in itertools.pairwise(spans):
        assert start == end


def test_report_opens_in_headless_chromium(ok_report, tmp_path):
    path, _, _ = ok_report
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.fail(f"chromium is not installed; install it with: {CHROMIUM_INSTALL}")
    shot = tmp_path / "report.png"
    cmd = [
        browser,
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}",
        f"--screenshot={shot}",
        "--window-size=1280,4000",
        f"file://{path}",
    ]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert shot.is_file(), f"no screenshot (exit {done.returncode}): {done.stderr[-2000:]}"
    image = Image.open(shot)
    assert image.size == (1280, 4000)
    assert_not_blank(image, "the screenshot")
