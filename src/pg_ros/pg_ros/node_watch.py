"""Is the node that took a request still the one running it? A server that died, or died and was restarted
by the supervisor under the same name, never answers the request it held.

Every rclpy node publishes ``/rosout``; the endpoint GID of that publisher is new in each process. So the
GIDs for a node's name and namespace tell its incarnations apart: when every one seen at the start is gone
from the graph (the process ended: at once for a clean exit, within the DDS lease for a kill) or another
one under the same name has joined (a restart, often before the old one's lease runs out), the request is
lost.
"""

from __future__ import annotations

import time

from rclpy.node import Node

ROSOUT = "/rosout"


def incarnations(node: Node, name: str, namespace: str = "/") -> frozenset[bytes]:
    """GIDs of the /rosout publishers of the node ``namespace/name`` on the graph now."""
    infos = node.get_publishers_info_by_topic(ROSOUT)
    return frozenset(
        bytes(info.endpoint_gid) for info in infos if info.node_name == name and info.node_namespace == namespace
    )


class NodeWatch:
    """Watches one node from the moment a request is sent to it; :meth:`lost` says whether it was replaced.

    Graph queries cost a little, so a look is made at most every ``period`` seconds. Discovery names a new
    peer's endpoints a moment after it sees them, so when the node is not named yet at the start, the first
    look that finds it sets the start.
    """

    def __init__(self, node: Node, name: str, namespace: str = "/", period: float = 1.0) -> None:
        self.node, self.name, self.namespace, self.period = node, name, namespace, period
        self.start = incarnations(node, name, namespace)
        self._last_look = time.monotonic()
        self._lost = False

    @property
    def label(self) -> str:
        return f"{self.namespace.rstrip('/')}/{self.name}"

    def lost(self) -> bool:
        if self._lost:
            return True
        if time.monotonic() - self._last_look < self.period:
            return False
        self._last_look = time.monotonic()
        now = incarnations(self.node, self.name, self.namespace)
        if not self.start:  # the graph had not named the node's endpoints yet: what it shows first is the start
            self.start = now
            return False
        # Right after a restart the dead process's endpoint may linger until its lease ends, so the start can
        # hold two: lost when none of them is left or a newer one joined, not when the dead one finally goes.
        self._lost = not (self.start & now) or bool(now - self.start)
        return self._lost
