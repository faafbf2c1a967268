"""A pg_traj action server as a :class:`pg_bringup.worker_pool.Worker`: goals sent with
:meth:`LockedActionClient.send_goal_answered`, a job lost when its server's node is replaced or gone
(:class:`pg_ros.node_watch.NodeWatch`); and the servers of an action type found on the graph at run time
(:class:`FoundServers`), on this host or any other of the ROS domain."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import Any

from rclpy.node import Node

from pg_ros.action_client import AnsweredResult, LockedActionClient
from pg_ros.action_servers import ActionServer, action_servers
from pg_ros.node_watch import NodeWatch

GONE_AFTER = 10.0  # s without the action server on the graph before its job counts as lost


class ActionJob:
    """One goal on one server; lost when its node is replaced or gone, its server has been missing from the
    graph for ``GONE_AFTER`` s, or no result came within ``answer_within`` s (None: no limit), in which case
    the goal is also cancelled, in case the server still runs it. :attr:`lost_because` says which."""

    def __init__(
        self, handle, watch: NodeWatch, client: LockedActionClient, answer_within: float | None = None
    ) -> None:
        self.handle, self.watch, self.client = handle, watch, client
        self.answer = AnsweredResult(client, handle)
        self.deadline = None if answer_within is None else time.monotonic() + answer_within
        self.answer_within = answer_within
        self.lost_because = ""
        self._missing_since: float | None = None

    def done(self) -> bool:
        return self.answer.done()

    def result(self) -> Any:
        return self.answer.result().result

    def lost(self) -> bool:
        if not self.lost_because:
            self.lost_because = self._why_lost()
        return bool(self.lost_because)

    def _why_lost(self) -> str:
        if self.watch.lost():
            return f"{self.watch.label} died, was restarted or left the graph"
        if self.deadline is not None and time.monotonic() > self.deadline:
            self.cancel()
            return f"no result within {self.answer_within:g} s"
        if self.client.server_is_ready():
            self._missing_since = None
            return ""
        self._missing_since = self._missing_since or time.monotonic()
        if time.monotonic() - self._missing_since > GONE_AFTER:
            return f"its server was missing from the graph for {GONE_AFTER:.0f} s"
        return ""

    def cancel(self) -> None:
        self.handle.cancel_goal_async()


class ActionWorker:
    """The server ``namespace/node_name``'s action ``client``; ``make_goal(item)`` builds its goal."""

    def __init__(
        self,
        node: Node,
        client: LockedActionClient,
        node_name: str,
        namespace: str,
        make_goal: Callable[[Any], Any],
        feedback_for: Callable[[Any], Callable] | None = None,
        should_stop: Callable[[], bool] | None = None,
        answer_within: float | None = None,
    ) -> None:
        self.node, self.client, self.node_name, self.namespace = node, client, node_name, namespace
        self.make_goal, self.feedback_for, self.should_stop = make_goal, feedback_for, should_stop
        self.answer_within = answer_within  # s from a goal to its result before the job counts as lost
        self.name = f"{namespace.rstrip('/')}/{node_name}"

    def available(self) -> bool:
        return self.client.server_is_ready()

    def start(self, item: Any) -> ActionJob | None:
        watch = NodeWatch(self.node, self.node_name, self.namespace)  # before the goal: the node that gets it
        feedback = self.feedback_for(item) if self.feedback_for else None
        try:
            handle = self.client.send_goal_answered(
                self.make_goal(item), feedback_callback=feedback, should_stop=self.should_stop
            )
        except TimeoutError:  # answered none of its tries: gone, or about to be restarted
            return None
        if handle is None or not handle.accepted:
            return None
        return ActionJob(handle, watch, self.client, self.answer_within)


class FoundServers:
    """The servers of ``action_type`` on the graph, each with its client: the graph is looked at at most every
    ``period`` seconds, and a client is made when a server is first seen and kept (a server that comes back
    under its name, e.g. restarted, is reached through the same client)."""

    def __init__(self, node: Node, action_type: type, callback_group=None, period: float = 1.0) -> None:
        self.node, self.action_type, self.callback_group, self.period = node, action_type, callback_group, period
        self._clients: dict[str, LockedActionClient] = {}
        self._found: list[ActionServer] = []
        self._looked_at = -float("inf")
        self._lock = threading.Lock()

    def current(self) -> list[tuple[ActionServer, LockedActionClient]]:
        """The servers on the graph at the last look, sorted by action name, with their clients."""
        with self._lock:
            if time.monotonic() - self._looked_at >= self.period:
                self._found = action_servers(self.node, self.action_type)
                self._looked_at = time.monotonic()
                for server in self._found:
                    if server.action not in self._clients:
                        self._clients[server.action] = LockedActionClient(
                            self.node, self.action_type, server.action, callback_group=self.callback_group
                        )
            return [(server, self._clients[server.action]) for server in self._found]


class FoundWorkers:
    """The workers of the servers ``servers`` lists now (a pool's ``workers``): ``make(client, node_name,
    namespace)`` (e.g. a partial :class:`ActionWorker`) makes one per server on first sight, so a server that
    joins mid-run is used and one that left is not asked."""

    def __init__(self, servers: FoundServers, make: Callable[[LockedActionClient, str, str], ActionWorker]) -> None:
        self.servers, self.make = servers, make
        self._made: dict[str, ActionWorker] = {}

    def __call__(self) -> list[ActionWorker]:
        current = self.servers.current()
        for server, client in current:
            if server.action not in self._made:
                self._made[server.action] = self.make(client, server.node_name, server.node_namespace)
        return [self._made[server.action] for server, _ in current]
