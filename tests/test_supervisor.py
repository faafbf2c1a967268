"""The process supervisor with real node processes: prefixed logs, restart after a crash, a clear
failure once restarts are used up, and SIGINT → SIGTERM → SIGKILL shutdown."""

from __future__ import annotations

import io
import os
import signal
import time

import pytest
import rosproc

from pg_bringup.graph import NodeSpec
from pg_bringup.ros_client import default_params_file
from pg_bringup.supervisor import Supervisor, SupervisorError
from pg_msgs.srv import GenerateGraspCandidates

pytestmark = pytest.mark.ros
GRASP = NodeSpec("pg_grasp", "pg_grasp", "grasp_node")


def _wait(cond, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@pytest.fixture(autouse=True)
def domain():
    rosproc.isolate_domain()


def test_start_restart_and_stop(tmp_path):
    out = io.StringIO()
    with rosproc.client_node("sup_test") as node, Supervisor([GRASP], default_params_file(), tmp_path, echo=out) as sup:
        client = node.create_client(GenerateGraspCandidates, "/generate_grasp_candidates")
        assert client.wait_for_service(timeout_sec=30)
        first = sup.pid("pg_grasp")
        os.kill(first, signal.SIGKILL)
        _wait(lambda: sup.restarts("pg_grasp") == 1 and sup.running()["pg_grasp"], 20, "a restart")
        assert sup.pid("pg_grasp") != first
        _wait(lambda: "serving" in out.getvalue().split("restart 1/")[-1], 30, "the restarted node")
    codes = sup.stop()
    assert all(c is not None for c in codes.values())
    text = out.getvalue()
    assert "[pg_grasp] started" in text and "restart 1/2 in 0.5 s" in text
    assert "[pg_grasp]" in text.splitlines()[-1]
    assert (tmp_path / "pg_grasp.log").read_text().count("started") == 2


def test_failure_when_restarts_are_used_up(tmp_path):
    failures = []
    spec = NodeSpec("pg_grasp", "pg_grasp", "grasp_node", restart=False)
    with Supervisor([spec], default_params_file(), echo=None, on_failure=failures.append) as sup:
        _wait(lambda: sup.running()["pg_grasp"], 10, "the node")
        os.kill(sup.pid("pg_grasp"), signal.SIGKILL)
        _wait(lambda: failures, 10, "the failure report")
    assert failures == ["node 'pg_grasp' exited with code -9"]
    assert sup.failure == failures[0]


def test_node_that_ignores_sigint_is_terminated(tmp_path):
    with Supervisor([GRASP], default_params_file(), echo=None, stop_timeout=1.0) as sup:
        _wait(lambda: sup.running()["pg_grasp"], 10, "the node")
        os.kill(sup.pid("pg_grasp"), signal.SIGSTOP)  # a stopped process ignores SIGINT/SIGTERM until killed
        t0 = time.monotonic()
    assert time.monotonic() - t0 < 10
    assert not any(sup.running().values())


def test_bad_params_file_and_missing_executable(tmp_path):
    with pytest.raises(SupervisorError, match="does not exist"):
        Supervisor([GRASP], tmp_path / "nope.yaml").start()
    with pytest.raises(SupervisorError, match="not installed"):
        Supervisor([NodeSpec("x", "no_such_pkg", "x")], default_params_file()).start()
