"""The action servers of one type on the graph now, wherever they run: what the orchestrator hands its
trajectory candidates to, instead of a fixed list of names.

DDS discovery makes every node of the ROS domain visible (on this host, or on any host the discovery range
or static peers reach); each node lists the action servers it holds, with their types.
"""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.action import get_action_server_names_and_types_by_node
from rclpy.node import Node, NodeNameNonExistentError


@dataclass(frozen=True)
class ActionServer:
    """One server: its fully qualified action name and the node that holds it."""

    action: str
    node_name: str
    node_namespace: str


def action_type_name(action_type: type) -> str:
    """The ROS type string of an action class, e.g. ``pg_msgs/action/OptimizeTrajectory``."""
    package = action_type.__module__.split(".", 1)[0]
    return f"{package}/action/{action_type.__name__}"


def action_servers(node: Node, action_type: type) -> list[ActionServer]:
    """Every server of ``action_type`` on the graph, sorted by action name (stable across looks)."""
    wanted = action_type_name(action_type)
    found = []
    for name, namespace in node.get_node_names_and_namespaces():
        try:
            served = get_action_server_names_and_types_by_node(node, name, namespace)
        except NodeNameNonExistentError:  # the node left the graph between the two queries
            continue
        found += [ActionServer(action, name, namespace) for action, types in served if wanted in types]
    return sorted(set(found), key=lambda server: server.action)
