"""LockedActionClient over DDS (one process): a goal whose answer is lost, as Fast DDS loses the answer to a
client it has not matched yet, is found on the server's status topic and followed to its result."""

from __future__ import annotations

import pytest
import rosproc
from rclpy.action import ActionServer

from pg_msgs.action import ExecutePick
from pg_ros.action_client import LockedActionClient

pytestmark = pytest.mark.ros


class _Deaf(LockedActionClient):
    """Never hears the server's answers to its goal requests."""

    def take_data(self):
        data = super().take_data()
        data.pop("goal", None)
        return data


def _execute(goal_handle):
    goal_handle.publish_feedback(ExecutePick.Feedback(phase="insert", progress=0.5, elapsed=0.1))
    goal_handle.succeed()
    return ExecutePick.Result(success=True, duration=1.25)


@pytest.mark.parametrize("client_class", [_Deaf, LockedActionClient])
def test_a_goal_runs_to_its_result_whether_or_not_its_answer_arrives(client_class):
    rosproc.isolate_domain()
    with rosproc.client_node("adopt") as node:
        server = ActionServer(node, ExecutePick, "/adopt_test", _execute)
        client = client_class(node, ExecutePick, "/adopt_test")
        try:
            assert client.wait_for_server(timeout_sec=10)
            feedback = []
            handle = client.send_goal_answered(
                ExecutePick.Goal(mode="stream"), feedback_callback=feedback.append, answer_s=1.0, tries=1
            )
            assert handle.accepted
            result = rosproc.wait_future(handle.get_result_async(), 10, "result").result
            assert result.success and result.duration == 1.25
            assert [f.feedback.phase for f in feedback] == ["insert"]
        finally:
            client.destroy()
            server.destroy()
