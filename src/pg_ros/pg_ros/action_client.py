"""An rclpy ActionClient without the lost-response race of rclpy ≤ 7.1.x (jazzy).

ros2/rclpy#1123 (fixed by ros2/rclpy#1308, not in the jazzy wheels): ``send_goal_async`` sends the request
and only then registers the future for its sequence number; an executor thread that takes the response in
between finds no future and drops it, and the caller waits forever. The same holds for cancel and result
requests. Here taking data and sending a request hold one lock, as in that fix.

The server side of Fast DDS loses answers too: :meth:`LockedActionClient.send_goal_answered` for goals,
:class:`AnsweredResult` for results.
"""

from __future__ import annotations

import threading
import time
import weakref
from collections.abc import Callable

from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.action.client import ClientGoalHandle

FINISHED = (GoalStatus.STATUS_SUCCEEDED, GoalStatus.STATUS_CANCELED, GoalStatus.STATUS_ABORTED)

ANSWER_S = 10.0  # s to wait for the answer to one goal request (normally milliseconds)
RESULT_AGAIN_S = 3.0  # s after the server lists a goal as finished before its result is asked for again
TRIES = 3  # goal requests sent before giving up
POLL_S = 0.01


class LockedActionClient(ActionClient):
    """Drop-in for :class:`rclpy.action.ActionClient`; see the module docstring."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._race_lock = threading.RLock()
        self._server_goals: dict[bytes, object] = {}  # goal id → GoalStatus, from the server's status topic
        self._goals_with_feedback: set[bytes] = set()  # ids of goals the server sent feedback for

    async def execute(self, taken_data):
        if "status" in taken_data:  # the server lists every goal it holds, with its status
            self._server_goals = {bytes(s.goal_info.goal_id.uuid): s for s in taken_data["status"].status_list}
        if "feedback" in taken_data:  # only an accepted goal gets feedback
            self._goals_with_feedback.add(bytes(taken_data["feedback"].goal_id.uuid))
        await super().execute(taken_data)

    def take_data(self):
        with self._race_lock:
            return super().take_data()

    def send_goal_async(self, *args, **kwargs):
        with self._race_lock:
            return super().send_goal_async(*args, **kwargs)

    def _cancel_goal_async(self, *args, **kwargs):
        with self._race_lock:
            return super()._cancel_goal_async(*args, **kwargs)

    def _get_result_async(self, *args, **kwargs):
        with self._race_lock:
            return super()._get_result_async(*args, **kwargs)

    def send_goal_answered(
        self,
        goal,
        feedback_callback=None,
        answer_s: float = ANSWER_S,
        tries: int = TRIES,
        should_stop: Callable[[], bool] | None = None,
    ):
        """Send ``goal`` and wait for the server's answer (the goal handle, accepted or not); None when
        ``should_stop()`` turns true first.

        Fast DDS drops a service response whose client it has not yet matched ("failed to send response
        (timeout)" in the server's log), which happens to a goal sent right after ``wait_for_server``: the
        server runs that goal and the caller never hears of it. So when no answer comes within ``answer_s``,
        the server's status topic decides: a goal it lists (or sent feedback for) was accepted, and its handle
        is made here (the feedback, the result and cancel work by goal id as for an answered one); a goal it
        does not list is cancelled, in case its acceptance is still on the way, and sent again under a new id.
        Raises TimeoutError after ``tries`` sends that were neither answered nor listed.
        """
        for _ in range(tries):
            goal_id = self._generate_random_uuid()
            future = self.send_goal_async(goal, feedback_callback=feedback_callback, goal_uuid=goal_id)
            deadline = time.monotonic() + answer_s
            while not future.done() and time.monotonic() < deadline:
                if should_stop is not None and should_stop():
                    return None
                time.sleep(POLL_S)
            if future.done():
                return future.result()
            handle = self.adopt(goal_id)
            if handle is not None:
                return handle
            self.cancel_unanswered(goal_id)
        raise TimeoutError(f"the action server answered none of {tries} goal requests within {answer_s:g} s each")

    def adopt(self, goal_id) -> ClientGoalHandle | None:
        """The handle of a goal the server lists on its status topic, or sent feedback for, though its answer
        never came; or None."""
        status = self._server_goals.get(bytes(goal_id.uuid))
        if status is None:
            if bytes(goal_id.uuid) not in self._goals_with_feedback:
                return None
            status = GoalStatus(status=GoalStatus.STATUS_EXECUTING)
        handle = self._unanswered_handle(goal_id, status.goal_info.stamp)
        handle._status = status.status
        if status.status not in FINISHED:  # as an answer does: later status messages update the handle
            with self._race_lock:
                self._goal_handles[bytes(goal_id.uuid)] = weakref.ref(handle)
        return handle

    def cancel_unanswered(self, goal_id) -> None:
        """Ask the server to cancel goal ``goal_id``, whose request got no answer: it may still be accepted."""
        self._unanswered_handle(goal_id).cancel_goal_async()

    def _unanswered_handle(self, goal_id, stamp=None) -> ClientGoalHandle:
        """A handle for goal ``goal_id`` made here, as the server's answer would have made it."""
        response = self._action_type.Impl.SendGoalService.Response(accepted=True)
        if stamp is not None:
            response.stamp = stamp
        return ClientGoalHandle(self, goal_id, response)

    def server_status(self, goal_id) -> int | None:
        """The status the server's status topic gave last for goal ``goal_id`` (None: not listed)."""
        status = self._server_goals.get(bytes(goal_id.uuid))
        return None if status is None else status.status


class AnsweredResult:
    """The result of one goal, as a future (``done()``, ``result()``), asked for again while the server lists
    the goal as finished and no answer came.

    A get-result request sent right after the goal reaches a server that may not have matched this client's
    request writer yet, or its answer a reply reader not matched yet (both happen across hosts, where
    discovery takes longer): the server then finished the goal and holds its result, and the caller would
    wait forever. The server keeps results for its result timeout (15 min by default) and answers any
    later request.
    """

    def __init__(self, client: LockedActionClient, handle: ClientGoalHandle, again_s: float = RESULT_AGAIN_S):
        self.client, self.handle, self.again_s = client, handle, again_s
        self.future = handle.get_result_async()
        self.asked_again = 0
        self._finished_since: float | None = None

    def done(self) -> bool:
        if self.future.done():
            return True
        if self.client.server_status(self.handle.goal_id) not in FINISHED:
            self._finished_since = None
            return False
        now = time.monotonic()
        self._finished_since = self._finished_since if self._finished_since is not None else now
        if now - self._finished_since > self.again_s:
            self.future = self.handle.get_result_async()
            self.asked_again += 1
            self._finished_since = now
        return False

    def result(self):
        return self.future.result()
