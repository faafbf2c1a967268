"""LockedActionClient.send_goal_answered without DDS: a stand-in whose first answers are lost."""

import pytest
from rclpy.task import Future

from pg_ros.action_client import LockedActionClient


class _Lossy:
    """send_goal_async answers only from request ``answered_from`` on (the earlier answers are lost)."""

    send_goal_answered = LockedActionClient.send_goal_answered

    def __init__(self, answered_from: int) -> None:
        self.answered_from = answered_from
        self.sent = 0
        self.cancelled = 0

    def _generate_random_uuid(self):
        return None

    def adopt(self, goal_id):
        return None  # the server lists none of the goals

    def cancel_unanswered(self, goal_id) -> None:
        self.cancelled += 1

    def send_goal_async(self, goal, feedback_callback=None, goal_uuid=None):
        future = Future()
        if self.sent >= self.answered_from:
            future.set_result(f"handle {self.sent} of {goal}")
        self.sent += 1
        return future


def test_a_lost_answer_is_asked_again():
    client = _Lossy(answered_from=1)
    assert client.send_goal_answered("g", answer_s=0.05) == "handle 1 of g" and client.sent == 2
    assert client.cancelled == 1  # the unanswered first request, before it was sent again


def test_an_answered_goal_is_sent_once():
    client = _Lossy(answered_from=0)
    assert client.send_goal_answered("g", answer_s=0.05) == "handle 0 of g" and client.sent == 1


def test_no_answer_at_all_ends_in_a_timeout_and_a_stop_ends_the_wait():
    client = _Lossy(answered_from=99)
    with pytest.raises(TimeoutError, match="none of 2 goal requests"):
        client.send_goal_answered("g", answer_s=0.02, tries=2)
    assert client.sent == 2 and client.cancelled == 2
    assert client.send_goal_answered("g", answer_s=5.0, should_stop=lambda: True) is None
