"""report.html of a design record: self-contained, every section present, pictures that decode and show
something, PASS/FAIL rows, a failed record that still renders with its error, the page opened in
headless Chromium, and its interactive 3D view: the data in the page (frames, poses, meshes), the
vendored three.js, and the view drawn by Chromium with WebGL on SwiftShader at two moments of the pick.

The record is built here without the stage libraries: a block with a front pocket placed by
``make_scene``, three contacts on its faces, a gripper (mount plate + three prongs along the skeleton) in
the flange frame in millimetres, a straight approach from ``solve_ik``, and the pick timed by
``pg_pick.timing.plan_pick`` and written with its CSV writer.
"""

from __future__ import annotations

import base64
import hashlib
import html
import io
import itertools
import json
import math
import re
import shutil
import subprocess
import sys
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
from pg_bringup.report.assets import text, three_manifest
from pg_bringup.report.view3d import MAX_FRAMES, frame_indices, json_for_script, view3d_data
from pg_core.params import Params
from pg_core.record import write_record
from pg_core.robot import default_robot, solve_ik
from pg_core.scene import make_scene
from pg_core.transforms import invert, matrix_to_pose, transform_points
from pg_pick.timing import PHASES, plan_pick, write_trajectory_csv

MM = 1000.0
CHROMIUM_INSTALL = "apt-get update && apt-get install -y chromium"
REPORT_LIMIT = 3 * 1024 * 1024  # bytes: a record folder is copied around; the page must stay an attachment
# WebGL without a GPU: ANGLE on SwiftShader, Chromium's software renderer (opted into explicitly).
WEBGL = ["--headless=new", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader"]
QUIET = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking"]
QUIET += ["--disable-component-update", "--disable-sync", "--hide-scrollbars"]
WINDOW = "--window-size=1280,1600"  # tall enough that the 3D view is in sight without scrolling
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


PHYSICS = {
    "pickups": 9,
    "trials_run": 10,
    "nominal_success": True,
    "roll_cw_deg": 360.0,
    "roll_ccw_deg": -212.4,
    "tilt_deg": 65.0,
    "trials": [
        {"index": 0, "dx": 0.0, "dy": 0.0, "dyaw": 0.0, "success": True, "reason": "", "rise": 0.1},
        *(
            {"index": i, "dx": 0.001 * i / 3, "dy": -0.0005, "dyaw": 0.01, "success": True, "reason": "", "rise": 0.1}
            for i in range(1, 9)
        ),
        {"index": 9, "dx": 0.0029, "dy": 0.002, "dyaw": -0.05, "success": False, "reason": "pushed away", "rise": 0.0},
    ],
    "sim_s": 79.3,
    "wall_s": 7.9,
    "decompose_s": 2.4,
}


def pickup_frames(flange: np.ndarray, object_pose: np.ndarray) -> list[dict]:
    """The physics block's frames of a pickup along the flange poses ``flange`` (K, 4, 4): the object at
    ``object_pose`` until the grasp, then lifted 10 cm with the flange."""
    lift = np.eye(4)
    lift[2, 3] = 0.1
    moments = [("at rest", flange[0], object_pose), ("grasped", flange[-1], object_pose)]
    moments.append(("lifted", lift @ flange[-1], lift @ object_pose))
    return [
        {"label": label, "time_s": 1.5 * k, "flange_pose": matrix_to_pose(f), "object_pose": matrix_to_pose(o)}
        for k, (label, f, o) in enumerate(moments)
    ]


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
            "physics": {**PHYSICS, "pickup_frames": pickup_frames(robot.fk_batch(keyframes), scene.T_base_object)},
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
    assert "<link" not in page.lower()
    assert not re.search(r"<script[^>]*\bsrc\s*=", page, re.I), "a script is fetched, not inlined"
    assert not re.search(r"\bimport\s*\(|\bfetch\s*\(|importmap", page), "a script loads code or data"
    assert not list(path.parent.glob(".report.html*")), "the temporary file of the atomic write is left over"


def test_report_has_every_section(ok_report):
    _, page, _ = ok_report
    for ident in (
        "summary",
        "verification",
        "physics",
        "view3d",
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


def test_physics_rows(ok_report, failed_report):
    _, page, _ = ok_report
    physics = section(page, "physics")
    assert "<td>9/10</td>" in physics and "360°" in physics and "-212°" in physics and "65°" in physics
    trials = re.findall(r'<td class="(pass|fail)">(PASS|FAIL)</td><td>([^<]*)</td>', physics)
    assert len(trials) == 10 and trials[-1] == ("fail", "FAIL", "pushed away")
    assert "no physics check in this record" in section(failed_report[1], "physics")


def test_the_summary_names_the_parameters_the_run_changed(ok_report, tmp_path):
    path, page, _ = ok_report
    assert "Adjusted in" not in section(page, "summary")
    folder = shutil.copytree(path.parent, tmp_path / "adjusted")
    record = json.loads((folder / "design.json").read_text())
    record["adjustments"] = [
        {
            "stage": "candidates",
            "reason": "the part's highest down-facing surface lies 9.0 mm above the floor",
            "first_error": "no GC is stable under gravity",
            "changes": [{"parameter": "grasp.contact_floor_clearance", "from": 0.01, "to": 0.001}],
        }
    ]
    (folder / "design.json").write_text(json.dumps(record))
    summary = section(write_report(folder).read_text(), "summary")
    assert "Adjusted in the candidates stage:</b> grasp.contact_floor_clearance 0.01 → 0.001 m" in summary
    assert "9.0 mm above the floor" in summary and "no GC is stable under gravity" in summary


def test_the_pickup_is_drawn_from_the_simulated_poses(ok_report, tmp_path):
    """The physics section shows trial 0's frames (one picture per frame, titled with its label and time);
    a record whose physics block has no frames says how to get them."""
    path, page, _ = ok_report
    physics = section(page, "physics")
    pictures = re.findall(r'<img alt="pickup in simulation" src="data:image/png;base64,([^"]+)"', physics)
    assert len(pictures) == 1
    image = Image.open(io.BytesIO(base64.b64decode(pictures[0])))
    assert image.width > 2.5 * image.height  # three frames side by side
    folder = shutil.copytree(path.parent, tmp_path / "no_frames")
    record = json.loads((folder / "design.json").read_text())
    del record["physics"]["pickup_frames"]
    (folder / "design.json").write_text(json.dumps(record))
    bare = section(write_report(folder).read_text(), "physics")
    assert "pickup in simulation" not in bare and "holds no pickup frames" in bare and "./pg simulate" in bare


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


def chromium_browser() -> str:
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.fail(f"chromium is not installed; install it with: {CHROMIUM_INSTALL}")
    return browser


def test_report_opens_in_headless_chromium(ok_report, tmp_path):
    path, _, _ = ok_report
    browser = chromium_browser()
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


# --- the 3D view ------------------------------------------------------------------------------------------


def page_view3d_data(page: str) -> dict:
    match = re.search(r'<script type="application/json" id="view3d-data">(.*?)</script>', page, re.S)
    assert match, "the page holds no 3D view data"
    return json.loads(match.group(1))


def floats(encoded: str) -> np.ndarray:
    return np.frombuffer(base64.b64decode(encoded), dtype="<f4").astype(float)


def matrices(column_major: np.ndarray) -> np.ndarray:
    """(n·16,) column-major values → (n, 4, 4)."""
    return column_major.reshape(-1, 4, 4).transpose(0, 2, 1)


def grasp_time(view) -> float:
    t, phases, _, _ = view.trajectory
    return next(end for name, _, end in phase_spans(t, phases) if name == "insert")


def test_report_size_is_within_its_budget(ok_report):
    path, page, _ = ok_report
    size = path.stat().st_size
    assert size < REPORT_LIMIT, f"report.html is {size / 2**20:.2f} MiB, over {REPORT_LIMIT / 2**20:.0f} MiB"
    assert page.count(f"/* three.js {three_manifest()['package'].split('@')[1]} ") == 1  # inlined once


def test_view3d_data_is_bounded_for_dense_meshes(ok_report):
    """A topology-optimized gripper and a scanned object have far more faces than the test's; decimation
    keeps the page's 3D data to a fixed budget whatever they hold."""
    path, _, _ = ok_report
    view = load_view(path.parent)
    dense = trimesh.creation.icosphere(subdivisions=6, radius=40.0)  # 81920 faces
    view.gripper = dense.copy().apply_translation([0.0, 0.0, 60.0])
    view.object_mesh = dense.copy().apply_translation(view.object_mesh.centroid)
    size = len(json_for_script(view3d_data(view)).encode())
    assert size < 700 * 1024, f"the 3D data is {size / 1024:.0f} KiB"


def test_frame_indices_spread_evenly_with_both_ends():
    idx = frame_indices(1000, 300)
    assert len(idx) == 300 and idx[0] == 0 and idx[-1] == 999
    assert set(np.diff(idx)) <= {3, 4}
    assert frame_indices(5, 300).tolist() == [0, 1, 2, 3, 4]


def test_view3d_frames_are_the_trajectory_through_forward_kinematics(ok_report):
    path, page, _ = ok_report
    frames = page_view3d_data(page)["frames"]
    view = load_view(path.parent)
    t, phases, q, _ = view.trajectory
    idx = frame_indices(len(t))
    assert len(t) > MAX_FRAMES >= len(frames["t"]) == len(idx)  # the test's pick is decimated
    np.testing.assert_allclose(frames["t"], t[idx], atol=1e-4)
    assert frames["t"][0] == 0.0 and frames["t"][-1] == pytest.approx(t[-1])
    expected = np.array([default_robot().fk(q[k]) for k in idx])
    expected[:, :3, 3] *= MM
    np.testing.assert_allclose(matrices(floats(frames["tool0"])), expected, atol=1e-3)  # mm; rotations
    assert [frames["phases"][i] for i in frames["phase"]] == [phases[k] for k in idx]
    assert frames["object"] is None  # the object stays at object.pose_in_base until a simulation moves it
    step = np.diff(t[idx]).max()
    assert abs(frames["t"][frames["initial"]] - grasp_time(view)) <= step / 2 + 1e-9  # opens at the grasp


def test_view3d_meshes_and_contacts_are_in_their_frames(ok_report):
    path, page, _ = ok_report
    data = page_view3d_data(page)
    view = load_view(path.parent)
    meshes = {m["name"]: m for m in data["meshes"]}
    assert set(meshes) == {"object", "gripper", "pads", "cone 1", "cone 2", "cone 3"}
    for m in meshes.values():
        vertices = floats(m["positions"]).reshape(-1, 3)
        faces = np.frombuffer(base64.b64decode(m["indices"]), dtype=f"<u{m['index_bytes']}").reshape(-1, 3)
        assert len(faces) and faces.max() < len(vertices), m["name"]
    base_object = matrices(np.array(data["object_pose"]))[0]
    local = floats(meshes["object"]["positions"]).reshape(-1, 3)
    in_base = local @ base_object[:3, :3].T + base_object[:3, 3]
    np.testing.assert_allclose([in_base.min(axis=0), in_base.max(axis=0)], view.object_mesh.bounds, atol=0.01)
    lo, hi = np.array(view.record["gripper"]["bbox_mm"])  # tool0, mm: the decimated gripper lies inside
    gripper = floats(meshes["gripper"]["positions"]).reshape(-1, 3)
    assert np.all(gripper >= lo - 1e-3) and np.all(gripper <= hi + 1e-3)
    contacts = np.array([c["position"] for c in data["contacts"]])
    np.testing.assert_allclose(contacts @ base_object[:3, :3].T + base_object[:3, 3], view.contacts()[0], atol=0.01)


def test_vendored_three_is_what_its_manifest_says():
    from importlib import resources

    vendor = resources.files("pg_bringup.report").joinpath("vendor")
    manifest = three_manifest()
    assert manifest["package"] == "three@0.187.0" and manifest["global"] == "THREE"
    bundle = vendor.joinpath(manifest["bundle"]).read_bytes()
    assert hashlib.sha256(bundle).hexdigest() == manifest["bundle_sha256"], "the bundle was changed by hand"
    licence = vendor.joinpath("three.LICENSE").read_text()
    assert "The MIT License" in licence and "three.js authors" in licence


def test_viewer_uses_only_what_the_bundle_exports():
    used = set(re.findall(r"\bTHREE\.([A-Za-z_]\w*)", text("viewer.js")))
    exported = set(three_manifest()["exports"])
    assert used and used <= exported, f"re-run tools/vendor_three.py with these added: {sorted(used - exported)}"


def test_package_data_goes_into_a_build(tmp_path):
    """A copying install (colcon without --symlink-install, as in the Docker image) carries the report's
    template, stylesheet, scripts and vendored three.js."""
    package = Path(__file__).resolve().parents[1]
    copy = tmp_path / "pg_bringup"
    shutil.copytree(package, copy, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", "build"))
    cmd = [sys.executable, "setup.py", "-q", "build", "--build-base", str(tmp_path / "build")]
    done = subprocess.run(cmd, cwd=copy, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    source = package / "pg_bringup" / "report"
    built = tmp_path / "build" / "lib" / "pg_bringup" / "report"
    want = {p.relative_to(source) for p in source.rglob("*") if p.is_file() and "__pycache__" not in p.parts}
    got = {p.relative_to(built) for p in built.rglob("*") if p.is_file()}
    assert want <= got, f"not in the build: {sorted(map(str, want - got))}"


def run_chromium(tmp_path: Path, url: str, *args: str) -> subprocess.CompletedProcess:
    """Headless Chromium with WebGL on SwiftShader, one page, one action (``--dump-dom``, ``--screenshot``)."""
    cmd = [chromium_browser(), *WEBGL, *QUIET, f"--user-data-dir={tmp_path / 'profile'}", WINDOW, *args, url]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=120)


def view_state(tmp_path: Path, url: str) -> tuple[dict[str, str], str]:
    """The attributes of #view3d-root and the text of #errors after the page's scripts ran."""
    done = run_chromium(tmp_path, url, "--dump-dom")
    root = re.search(r'<div class="view3d" id="view3d-root"([^>]*)>', done.stdout)
    errors = re.search(r'<pre id="errors"[^>]*>(.*?)</pre>', done.stdout, re.S)
    assert root and errors, f"no 3D view in the DOM (exit {done.returncode}): {done.stderr[-2000:]}"
    return dict(re.findall(r'([\w-]+)="([^"]*)"', root.group(1))), errors.group(1)


def canvas_shot(tmp_path: Path, url: str, rect: list[int], name: str) -> np.ndarray:
    """The canvas region (left, top, width, height in px) of a screenshot of ``url``, RGB."""
    shot = tmp_path / f"{name}.png"
    done = run_chromium(tmp_path, url, f"--screenshot={shot}")
    assert shot.is_file(), f"no screenshot (exit {done.returncode}): {done.stderr[-2000:]}"
    x, y, w, h = rect
    return np.asarray(Image.open(shot).convert("RGB"), dtype=int)[y : y + h, x : x + w]


def test_3d_view_draws_and_plays_in_headless_chromium(ok_report, tmp_path):
    """The view draws (WebGL on SwiftShader), the fragment #t=SECONDS (what the slider sets) moves the
    gripper, the same moment gives the same picture, and no script reports an error."""
    path, _, _ = ok_report
    url = path.as_uri()
    attrs, errors = view_state(tmp_path, f"{url}#t=0")
    assert errors == "", html.unescape(errors)
    assert attrs["data-state"] == "ready" and attrs["data-frame"] == "0", attrs
    rect = [int(v) for v in attrs["data-canvas-rect"].split(",")]
    assert rect[2] > 600 and rect[3] > 400 and rect[0] >= 0 and rect[1] >= 0, rect
    start = canvas_shot(tmp_path, f"{url}#t=0", rect, "start")
    at_grasp = canvas_shot(tmp_path, f"{url}#t={grasp_time(load_view(path.parent)):.3f}", rect, "grasp")
    again = canvas_shot(tmp_path, f"{url}#t=0", rect, "again")
    drawn = np.abs(start - [0xF6, 0xF7, 0xF9]).sum(axis=-1) > 30  # off the view's background colour
    assert drawn.mean() > 0.02, f"the 3D view looks blank ({100 * drawn.mean():.2f} % drawn)"
    moved = np.abs(start - at_grasp).sum(axis=-1) > 30
    assert moved.mean() > 0.005, f"the gripper did not move ({100 * moved.mean():.2f} % of the canvas changed)"
    assert np.array_equal(start, again), "the same moment gave a different picture"


def test_3d_view_shows_script_errors(ok_report, tmp_path):
    """The error check above can fail: a page whose viewer breaks lists the error in #errors."""
    _, page, _ = ok_report
    broken = tmp_path / "broken.html"
    broken.write_text(page.replace("new THREE.WebGLRenderer(", "new THREE.NoSuchRenderer(", 1))
    attrs, errors = view_state(tmp_path, broken.as_uri())
    assert "NoSuchRenderer" in html.unescape(errors) and attrs["data-state"] == "loading"
