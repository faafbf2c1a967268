"""The action-server pattern every stage node uses, and the process main() of every node.

One goal runs at a time per server (a busy worker rejects new goals, so an orchestrator can hand work to
an idle one). The library call runs in an executor thread; a MultiThreadedExecutor with a reentrant
callback group keeps answering cancel requests and publishing feedback meanwhile. Invalid goals are
accepted and end at once as ABORTED with ``result.error`` giving the reason, so that the client learns
why (a plain rejection carries no reason in ROS 2).
"""

from __future__ import annotations

import faulthandler
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

import rclpy
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node

from pg_core.errors import ErrorCode, PgError
from pg_core.params import ParamError
from pg_ros.convert import error_from_exception, error_msg


class GoalContext:
    """What a stage's execute function gets besides the goal: cancel and feedback. ``should_stop`` is also
    true once the process shuts down (SIGINT/SIGTERM from the supervisor), so a long stage ends at its next
    check instead of running on in a process that can no longer answer."""

    def __init__(self, goal_handle, feedback_type, context=None) -> None:
        self._handle = goal_handle
        self._feedback_type = feedback_type
        self._context = context
        self.started = time.monotonic()

    def should_stop(self) -> bool:
        return bool(self._handle.is_cancel_requested) or (self._context is not None and not self._context.ok())

    def elapsed(self) -> float:
        return time.monotonic() - self.started

    def feedback(self, **fields: Any) -> None:
        if self._context is None or self._context.ok():
            self._handle.publish_feedback(self._feedback_type(**fields))


class StageServer:
    """Serve ``action_type`` at ``name`` by calling ``execute(goal, ctx) -> Result``.

    ``execute`` returns a filled ``Result`` message (with ``success`` and ``error``) or raises; a PgError
    or ParamError becomes ``result.error`` with its code, anything else INTERNAL. A goal cancelled while
    running ends CANCELED with whatever ``execute`` returned (the best so far).
    """

    def __init__(self, node: Node, action_type, name: str, execute: Callable[[Any, GoalContext], Any]) -> None:
        self.node = node
        self.action_type = action_type
        self.execute = execute
        self._busy = threading.Lock()
        self.server = ActionServer(
            node,
            action_type,
            name,
            execute_callback=self._execute,
            goal_callback=self._on_goal,
            cancel_callback=lambda _req: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup(),
        )

    def _on_goal(self, _goal) -> GoalResponse:
        if self._busy.locked():
            self.node.get_logger().warn("goal rejected: busy with another goal")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _execute(self, goal_handle):
        if not self._busy.acquire(blocking=False):
            goal_handle.abort()
            return self._failed(PgError(ErrorCode.INTERNAL, "busy with another goal"))
        try:
            ctx = GoalContext(goal_handle, self.action_type.Feedback, self.node.context)
            try:
                result = self.execute(goal_handle.request, ctx)
            except Exception as exc:  # the node survives every goal
                if not self.node.context.ok():
                    return self._failed(PgError(ErrorCode.CANCELED, "the node shut down"))
                result = self._failed(exc)
            if not self.node.context.ok():  # shutting down: no client can be answered any more
                return result
            if goal_handle.is_cancel_requested:
                result.error = error_msg(ErrorCode.CANCELED, "canceled: " + (result.error.message or "best so far"))
                goal_handle.canceled()
            elif getattr(result, "success", False):
                goal_handle.succeed()
            else:
                goal_handle.abort()
                self.node.get_logger().warn(f"goal failed: {result.error.message}")
            return result
        finally:
            self._busy.release()

    def _failed(self, exc: BaseException):
        result = self.action_type.Result()
        result.success = False
        result.error = error_from_exception(exc)
        if result.error.code == ErrorCode.INTERNAL:
            self.node.get_logger().error(result.error.message)
        return result


def run_node(factory: Callable[[], Node], threads: int = 4, argv: list[str] | None = None) -> int:
    """Process main of a node: init, spin a MultiThreadedExecutor, clean shutdown on Ctrl-C/SIGTERM.

    A bad parameter at start-up ends the process with exit code 2 and one line naming the parameter. A crash
    in native code (numba, rclpy, Fast DDS) prints every thread's Python stack to the log (faulthandler).
    """
    faulthandler.enable()
    rclpy.init(args=argv if argv is not None else sys.argv)
    node = None
    executor = MultiThreadedExecutor(num_threads=threads)
    try:
        node = factory()
        executor.add_node(node)
        executor.spin()
    except ParamError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()  # before destroying the node: its entities must not be in use
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
