"""LockedActionClient over DDS (one process): a goal whose answer is lost, as Fast DDS loses the answer to a
client it has not matched yet, is found on the server's status topic and followed to its result."""

from __future__ import annotations

import threading
import time

import pytest
import rosproc
from rclpy.action import ActionServer, CancelResponse
from rclpy.callback_groups import ReentrantCallbackGroup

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


class _DeafAndBlind(_Deaf):
    """Hears neither the answers to its goal requests nor the server's status topic: only feedback."""

    def take_data(self):
        data = super().take_data()
        data.pop("status", None)
        return data


def test_a_goal_that_sends_feedback_is_adopted_without_its_answer_or_status():
    """Under load the status can come after the wait for the answer: a goal the server already sends feedback
    for is running, and is followed rather than sent again (a second goal would be refused as busy, and the
    first would run on with nobody following it)."""
    rosproc.isolate_domain()
    release = threading.Event()

    def execute(goal_handle):
        deadline = time.monotonic() + 20.0  # an execute thread that never ends would hold the process at exit
        while not release.is_set() and time.monotonic() < deadline:
            goal_handle.publish_feedback(ExecutePick.Feedback(phase="insert", progress=0.5, elapsed=0.1))
            time.sleep(0.1)
        goal_handle.succeed()
        return ExecutePick.Result(success=True, duration=2.5)

    serving_node = rosproc.client_node("adopt_feedback_server", threads=4)
    with serving_node as serving, rosproc.client_node("adopt_feedback") as node:
        server = ActionServer(
            serving, ExecutePick, "/adopt_feedback_test", execute, callback_group=ReentrantCallbackGroup()
        )
        client = _DeafAndBlind(node, ExecutePick, "/adopt_feedback_test")
        try:
            assert client.wait_for_server(timeout_sec=10)
            handle = client.send_goal_answered(ExecutePick.Goal(mode="stream"), answer_s=1.0, tries=1)
            assert handle.accepted
            release.set()
            result = rosproc.wait_future(handle.get_result_async(), 10, "result").result
            assert result.success and result.duration == 2.5
        finally:
            release.set()
            client.destroy()
            server.destroy()


def test_an_unanswered_goal_is_cancelled_before_it_is_sent_again():
    """A goal request neither answered, listed nor heard from may still be accepted later: it is cancelled,
    so that no goal runs that its client gave up on."""
    rosproc.isolate_domain()
    cancelled = threading.Event()
    accepted = []

    def execute(goal_handle):
        accepted.append(bytes(goal_handle.goal_id.uuid))
        deadline = time.monotonic() + 20.0
        while not goal_handle.is_cancel_requested and time.monotonic() < deadline:
            time.sleep(0.05)
        goal_handle.canceled()
        return ExecutePick.Result(success=False)

    def on_cancel(_request):
        cancelled.set()
        return CancelResponse.ACCEPT

    with rosproc.client_node("adopt_cancel_server", threads=4) as serving, rosproc.client_node("adopt_cancel") as node:
        server = ActionServer(
            serving,
            ExecutePick,
            "/adopt_cancel_test",
            execute,
            cancel_callback=on_cancel,
            callback_group=ReentrantCallbackGroup(),
        )
        client = _DeafAndBlind(node, ExecutePick, "/adopt_cancel_test")
        try:
            assert client.wait_for_server(timeout_sec=10)
            with pytest.raises(TimeoutError):
                client.send_goal_answered(ExecutePick.Goal(mode="stream"), answer_s=0.5, tries=1)
            assert cancelled.wait(10), "the goal the client gave up on was never cancelled"
            assert len(accepted) == 1
        finally:
            client.destroy()
            server.destroy()
