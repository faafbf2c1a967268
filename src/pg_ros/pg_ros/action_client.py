"""An rclpy ActionClient without the lost-response race of rclpy ≤ 7.1.x (jazzy).

ros2/rclpy#1123 (fixed by ros2/rclpy#1308, not in the jazzy wheels): ``send_goal_async`` sends the request
and only then registers the future for its sequence number; an executor thread that takes the response in
between finds no future and drops it, and the caller waits forever. The same holds for cancel and result
requests. Here taking data and sending a request hold one lock, as in that fix.

The server side of Fast DDS loses answers too: :meth:`LockedActionClient.send_goal_answered`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from rclpy.action import ActionClient

ANSWER_S = 10.0  # s to wait for the answer to one goal request (normally milliseconds)
TRIES = 3  # goal requests sent before giving up
POLL_S = 0.01


class LockedActionClient(ActionClient):
    """Drop-in for :class:`rclpy.action.ActionClient`; see the module docstring."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._race_lock = threading.RLock()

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
        """Send ``goal`` and wait for the server's answer (the goal handle, accepted or not), sending it again
        when none comes within ``answer_s``; None when ``should_stop()`` turns true first.

        Fast DDS drops a service response whose client it has not yet matched ("failed to send response
        (timeout)" in the server's log), which happens to a goal sent right after ``wait_for_server``: the
        server runs that goal and the caller never hears of it. A goal sent again later is answered (the
        first one may still be running there: a server that runs one goal at a time then rejects it, and the
        caller sees that). Raises TimeoutError after ``tries`` unanswered sends.
        """
        for _ in range(tries):
            future = self.send_goal_async(goal, feedback_callback=feedback_callback)
            deadline = time.monotonic() + answer_s
            while not future.done() and time.monotonic() < deadline:
                if should_stop is not None and should_stop():
                    return None
                time.sleep(POLL_S)
            if future.done():
                return future.result()
        raise TimeoutError(f"the action server answered none of {tries} goal requests within {answer_s:g} s each")
