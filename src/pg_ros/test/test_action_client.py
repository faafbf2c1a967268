"""LockedActionClient.send_goal_answered and AnsweredResult without DDS: stand-ins whose first answers are
lost."""

import time

import pytest
from action_msgs.msg import GoalStatus
from rclpy.task import Future

from pg_ros.action_client import AnsweredResult, LockedActionClient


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


class _Server:
    """What AnsweredResult sees of a client: the status the server lists for the goal."""

    def __init__(self) -> None:
        self.status: int | None = None

    def server_status(self, goal_id) -> int | None:
        return self.status


class _Handle:
    """A goal handle whose first ``lost`` result requests are never answered."""

    goal_id = None

    def __init__(self, lost: int) -> None:
        self.lost = lost
        self.requests: list[Future] = []

    def get_result_async(self) -> Future:
        self.requests.append(Future())
        return self.requests[-1]

    def answer(self, value) -> None:
        if len(self.requests) > self.lost:
            self.requests[-1].set_result(value)


def test_a_result_whose_request_was_lost_is_asked_for_again_once_the_server_lists_it_finished():
    server, handle = _Server(), _Handle(lost=1)
    answer = AnsweredResult(server, handle, again_s=0.05)
    server.status = GoalStatus.STATUS_EXECUTING
    time.sleep(0.1)
    assert not answer.done() and len(handle.requests) == 1  # still running: nothing is asked again
    server.status = GoalStatus.STATUS_SUCCEEDED
    handle.answer("lost")  # the first request never reached the server: no answer
    assert not answer.done()
    time.sleep(0.1)
    assert not answer.done() and len(handle.requests) == 2 and answer.asked_again == 1
    handle.answer("the result")
    assert answer.done() and answer.result() == "the result"


def test_an_answered_result_is_asked_for_once():
    server, handle = _Server(), _Handle(lost=0)
    answer = AnsweredResult(server, handle, again_s=0.0)
    server.status = GoalStatus.STATUS_SUCCEEDED
    handle.answer(7)
    assert answer.done() and answer.result() == 7 and len(handle.requests) == 1
