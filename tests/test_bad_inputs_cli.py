"""A handful of the bad-input corpus (tests/bad_inputs.py) through ``./pg candidates``: a refusal by the
node exits 1 with ``CODE: message`` on stderr, one the CLI finds itself (a parameter) exits 2, and neither
prints a traceback. One grasp node serves the module (the CLI would start its own otherwise, with the same
parameters)."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest
import rosproc
from bad_inputs import by_name, write_corpus

from pg_bringup.graph import NodeSpec
from pg_bringup.ros_client import default_params_file
from pg_bringup.supervisor import Supervisor
from pg_core.errors import ErrorCode
from pg_msgs.srv import GenerateGraspCandidates

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
CASES = by_name()
QUICK = ["--set", "grasp.n_points=300", "--set", "grasp.n_candidates=600"]
NODE_REFUSED, CLI_REFUSED = 1, 2  # exit codes of ./pg candidates


@pytest.fixture(scope="module")
def allowed(tmp_path_factory):
    rosproc.isolate_domain()
    folder = tmp_path_factory.mktemp("bad_inputs_cli")
    allowed = write_corpus(folder / "corpus")
    spec = NodeSpec("pg_grasp", "pg_grasp", "grasp_node")
    with (
        Supervisor([spec], default_params_file(), folder / "logs", echo=None) as sup,
        rosproc.client_node("bad_inputs_cli_test") as node,
    ):
        client = node.create_client(GenerateGraspCandidates, "/generate_grasp_candidates")
        assert client.wait_for_service(timeout_sec=60), "the grasp service did not appear"
        yield allowed
        assert sup.restarts("pg_grasp") == 0


def candidates(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(ROOT / "pg"), "candidates", *args, *QUICK],
        capture_output=True,
        text=True,
        timeout=120,
        env=dict(os.environ),
    )


# (corpus case, extra arguments, exit code); the expected code and message come from the case.
RUNS = [
    ("random bytes named .stl", [], NODE_REFUSED),
    ("5 million faces (binary STL)", [], NODE_REFUSED),
    ("a named pipe (never opened)", [], NODE_REFUSED),
    ("block in mm declared m", ["--units", "m"], NODE_REFUSED),
    ("pose: out of reach", ["--pose", "3", "3", "0", "0", "0", "0"], NODE_REFUSED),
    ("pose: inside the robot base", ["--pose", "0", "0", "0", "0", "0", "0"], NODE_REFUSED),
    ("out of range", ["--set", "grasp.mu=-0.5"], CLI_REFUSED),
]


@pytest.mark.parametrize(("name", "extra", "exit_code"), RUNS, ids=[run[0] for run in RUNS])
def test_refused_with_its_code_and_exit_code(allowed, name, extra, exit_code):
    case = CASES[name]
    run = candidates(str(allowed / case.file), *extra)
    assert run.returncode == exit_code, run.stderr
    assert "Traceback" not in run.stderr and run.stdout == ""
    assert case.needle in run.stderr
    if exit_code == NODE_REFUSED:
        assert f"{ErrorCode(case.expected).name}: " in run.stderr


def test_a_nan_pose_is_refused_without_a_traceback(allowed):
    run = candidates(str(allowed / "block.stl"), "--pose", "nan", "0.6", "0", "0", "0", "0")
    assert run.returncode == CLI_REFUSED and "BAD_POSE" in run.stderr and "Traceback" not in run.stderr
