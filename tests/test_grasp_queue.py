"""Many cell controllers at once: every request that waits for the grasp service is answered (a service's
default queue of 10 dropped the 11th waiting request without an answer, and its client waited forever)."""

from __future__ import annotations

from pathlib import Path

import pytest
import rosproc
import trimesh

from pg_bringup.graph import NodeSpec
from pg_bringup.ros_client import default_params_file
from pg_bringup.supervisor import Supervisor
from pg_msgs.srv import GenerateGraspCandidates
from pg_ros.convert import mesh_msg, parameters_msg

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
SMALL = {"grasp.n_points": 100, "grasp.n_candidates": 200, "grasp.max_draws": 5000, "grasp.reach_starts": 1}
CLIENTS = 16


def test_every_one_of_many_waiting_requests_is_answered(tmp_path):
    rosproc.isolate_domain()
    request = GenerateGraspCandidates.Request(parameters=parameters_msg(SMALL))
    request.object.mesh = mesh_msg(trimesh.load(ROOT / "bench" / "objects" / "pallet.stl", force="mesh"))
    spec = NodeSpec("pg_grasp", "pg_grasp", "grasp_node")
    with Supervisor([spec], default_params_file(), tmp_path, echo=None) as sup, rosproc.client_node("queue") as node:
        clients = [node.create_client(GenerateGraspCandidates, "/generate_grasp_candidates") for _ in range(CLIENTS)]
        assert all(client.wait_for_service(timeout_sec=60) for client in clients)
        futures = [client.call_async(request) for client in clients]  # all waiting at once
        answers = [rosproc.wait_future(future, 120, f"answer {k}") for k, future in enumerate(futures)]
        assert all(answer.error.code == 0 and answer.candidates for answer in answers)
        assert sup.restarts("pg_grasp") == 0
