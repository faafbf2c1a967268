"""A user's folder named as the output of a design is never renamed, filled or deleted: through the CLI
(refused before the graph starts, exit 2) and through the orchestrator's action (a specific error, the node
stays up and takes the next goal). A client reads and writes only under the graph's allowed roots."""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import pytest
import rosproc
from records import minimal_record

from pg_bringup.graph import NodeSpec
from pg_bringup.ros_client import default_params_file
from pg_bringup.supervisor import Supervisor
from pg_core.errors import ErrorCode
from pg_core.record import write_record
from pg_msgs.action import DesignGripper
from pg_msgs.srv import GenerateGraspCandidates
from pg_ros.action_client import LockedActionClient

ROOT = Path(__file__).resolve().parents[1]
MESH = ROOT / "bench/objects/pallet.stl"


def tree(folder: Path) -> dict[str, bytes]:
    """Every file and folder under ``folder`` (a folder maps to b"")."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else b"") for p in sorted(folder.rglob("*"))}


def design(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(ROOT / "pg"), "design", str(MESH), *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ),
    )


def users_desktop(home: Path) -> Path:
    desktop = home / "Desktop"
    (desktop / "photos").mkdir(parents=True)
    (desktop / "thesis.txt").write_text("four years of work")
    (desktop / "photos" / "cat.jpg").write_bytes(b"\xff\xd8 a cat")
    return desktop


def test_the_cli_refuses_a_users_folder_twice_and_touches_nothing(tmp_path):
    desktop = users_desktop(tmp_path)
    before = tree(tmp_path)
    for _ in range(2):
        run = design("--quick", "--out", str(desktop))
        assert run.returncode == 2, run.stderr
        assert "thesis.txt" in run.stderr and "no design record of ours wrote" in run.stderr
        assert "Traceback" not in run.stderr and "starting the node graph" not in run.stderr
    assert tree(tmp_path) == before  # no Desktop.previous, no Desktop.logs, no staging folder


def test_the_cli_refuses_when_the_previous_record_would_replace_a_users_folder(tmp_path):
    out = tmp_path / "part"
    write_record(out, minimal_record(), {"a.txt": b"first"})
    users = tmp_path / "part.previous"
    users.mkdir()
    (users / "thesis.txt").write_text("mine")
    before = tree(tmp_path)
    run = design("--quick", "--out", str(out))
    assert run.returncode == 2, run.stderr
    assert "part.previous is in the way" in run.stderr and "thesis.txt" in run.stderr
    assert tree(tmp_path) == before


def send(client: LockedActionClient, output_dir: Path, mesh: Path = MESH):
    goal = DesignGripper.Goal(output_dir=str(output_dir))
    goal.object.mesh_path = str(mesh)
    started = time.monotonic()
    handle = client.send_goal_answered(goal)
    assert handle.accepted
    result = rosproc.wait_future(handle.get_result_async(), 30, "result").result
    assert time.monotonic() - started < 30 and not result.success and result.record_path == ""
    return result


@pytest.mark.ros
def test_the_orchestrator_refuses_a_users_folder_and_any_folder_outside_its_roots_and_stays_up(tmp_path):
    rosproc.isolate_domain()
    home = tmp_path / "home"
    desktop = users_desktop(home)
    outside = tmp_path / "elsewhere"
    outside.mkdir()
    (home / "escape").symlink_to(outside)
    before_home = tree(home)
    spec = NodeSpec("orchestrator", "pg_bringup", "orchestrator_node")
    roots = {"orchestrator": ["-p", f"output_roots:={json.dumps([str(home)])}"]}
    with (
        Supervisor([spec], default_params_file(), tmp_path / "logs", echo=None, extra_args=roots) as sup,
        rosproc.client_node("output_folder_test") as node,
    ):
        client = LockedActionClient(node, DesignGripper, "/design_gripper")
        assert client.wait_for_server(timeout_sec=60)
        for _ in range(2):
            result = send(client, desktop)
            assert result.error.code == ErrorCode.OUTPUT_DIR_NOT_A_RECORD and "thesis.txt" in result.error.message
        for where in (outside / "part", home / "escape" / "part", home / ".." / "elsewhere" / "part"):
            result = send(client, where)
            assert result.error.code == ErrorCode.PATH_NOT_ALLOWED, result.error.message
            assert "output_roots" in result.error.message
        assert sup.running()["orchestrator"] and sup.restarts("orchestrator") == 0
    assert tree(home) == before_home and tree(outside) == {}  # nothing made, moved or deleted


@pytest.mark.ros
def test_the_grasp_service_reads_mesh_files_only_under_its_roots(tmp_path):
    rosproc.isolate_domain()
    meshes, other = tmp_path / "meshes", tmp_path / "other"
    meshes.mkdir()
    other.mkdir()
    (other / "part.stl").write_bytes(MESH.read_bytes())
    (meshes / "link.stl").symlink_to(other / "part.stl")
    (meshes / "empty.stl").write_bytes(b"")
    spec = NodeSpec("pg_grasp", "pg_grasp", "grasp_node")
    roots = {"pg_grasp": ["-p", f"mesh_roots:={json.dumps([str(meshes)])}"]}
    with (
        Supervisor([spec], default_params_file(), tmp_path / "logs", echo=None, extra_args=roots),
        rosproc.client_node("mesh_roots_test") as node,
    ):
        client = node.create_client(GenerateGraspCandidates, "/generate_grasp_candidates")
        assert client.wait_for_service(timeout_sec=60)
        for mesh, code in (
            (other / "part.stl", ErrorCode.PATH_NOT_ALLOWED),
            (meshes / "link.stl", ErrorCode.PATH_NOT_ALLOWED),  # a link inside that leads out
            (meshes / ".." / "other" / "part.stl", ErrorCode.PATH_NOT_ALLOWED),
            (meshes / "empty.stl", ErrorCode.EMPTY_MESH),  # inside: read, and refused for what it holds
        ):
            request = GenerateGraspCandidates.Request()
            request.object.mesh_path = str(mesh)
            response = rosproc.wait_future(client.call_async(request), 30, "response")
            assert response.error.code == code, (mesh, response.error.message)
