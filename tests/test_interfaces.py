"""Every pg_msgs message, the service and every action round-trip between two processes over Fast DDS."""

from __future__ import annotations

import time
import zlib
from pathlib import Path

import pytest
import rosproc
from interface_echo_node import ACTIONS, MESSAGES
from msgfill import fill, to_data

from pg_core.errors import ErrorCode
from pg_msgs import action as pg_action
from pg_msgs import msg as pg_msg
from pg_msgs import srv as pg_srv
from pg_ros.action_client import LockedActionClient

pytestmark = pytest.mark.ros

HERE = Path(__file__).resolve().parent


@pytest.fixture(scope="module")
def echo(tmp_path_factory):
    rosproc.isolate_domain()
    proc = rosproc.python_node(HERE / "interface_echo_node.py", tmp_path_factory.mktemp("echo") / "echo.log")
    with rosproc.client_node("interface_test") as node:
        yield node
    code = rosproc.stop(proc)
    assert code in (0, -2, 130), f"echo server exited with {code}:\n{rosproc.log_text(proc)}"


@pytest.mark.parametrize("name", MESSAGES)
def test_message_round_trip(echo, name):
    cls = getattr(pg_msg, name)
    sent = fill(cls(), zlib.crc32(name.encode()))
    got = []
    sub = echo.create_subscription(cls, f"/echo/out/{name}", got.append, 10)
    pub = echo.create_publisher(cls, f"/echo/in/{name}", 10)
    deadline = time.monotonic() + 20
    while not got and time.monotonic() < deadline:
        pub.publish(sent)
        time.sleep(0.1)
    echo.destroy_subscription(sub)
    echo.destroy_publisher(pub)
    assert got, f"no echo of {name} within 20 s"
    assert to_data(got[0]) == to_data(sent)


def test_service_round_trip(echo):
    client = echo.create_client(pg_srv.GenerateGraspCandidates, "/echo/generate_grasp_candidates")
    assert client.wait_for_service(timeout_sec=20), "echo service not found"
    request = fill(pg_srv.GenerateGraspCandidates.Request(), 7)
    request.object.mesh_path = "1234"
    response = rosproc.wait_future(client.call_async(request), 20, "service call")
    assert to_data(response) == to_data(fill(pg_srv.GenerateGraspCandidates.Response(), 1234))
    assert len(response.candidates) == len(fill(pg_srv.GenerateGraspCandidates.Response(), 1234).candidates)


@pytest.mark.parametrize("name", ACTIONS)
def test_action_round_trip(echo, name):
    cls = getattr(pg_action, name)
    client = LockedActionClient(echo, cls, f"/echo/{name}")
    assert client.wait_for_server(timeout_sec=20), f"echo action {name} not found"
    goal = fill(cls.Goal(), 11)
    if hasattr(goal, "object"):
        goal.object.mesh_path = "4321"
    else:
        goal.mode = "4321"
    feedback = []
    handle = client.send_goal_answered(goal, feedback_callback=feedback.append)
    assert handle.accepted
    result = rosproc.wait_future(handle.get_result_async(), 20, "result")
    assert to_data(result.result) == to_data(fill(cls.Result(), 4323))
    deadline = time.monotonic() + 5
    while not feedback and time.monotonic() < deadline:
        time.sleep(0.01)
    assert feedback and to_data(feedback[0].feedback) == to_data(fill(cls.Feedback(), 4322))
    client.destroy()


def test_error_codes_match_the_library():
    for code in ErrorCode:
        assert getattr(pg_msg.Error, code.name) == code.value, code.name
    names = {n for n in dir(pg_msg.Error) if n.isupper() and not n.startswith("_") and n != "SLOT_TYPES"}
    assert names == {c.name for c in ErrorCode}
