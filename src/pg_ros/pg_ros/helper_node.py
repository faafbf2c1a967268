"""A helper node: a second node of a node's process, for entities kept out of that node's executor."""

from __future__ import annotations

from collections.abc import Iterator

from rclpy.node import Node
from rclpy.subscription import Subscription


def helper_node(owner: Node, suffix: str) -> Node:
    """``<owner's name>_<suffix>`` in the owner's namespace and context. It ignores the process arguments (a
    ``__node`` remapping would otherwise give it the owner's name) and serves no parameters; topic names
    given to it should be resolved by the owner (``owner.resolve_topic_name``) so the process's remappings
    apply. Who creates it spins it on an executor of its own, or not at all and takes its subscriptions'
    messages directly."""
    return Node(
        f"{owner.get_name()}_{suffix}",
        namespace=owner.get_namespace(),
        context=owner.context,
        use_global_arguments=False,
        start_parameter_services=False,
    )


def take_queued(sub: Subscription, limit: int | None = None) -> Iterator[tuple[object, dict]]:
    """What ``sub`` has queued, oldest first, as (message, message info) pairs; at most ``limit``. Taken as
    an executor takes, the handle held while it is used (InvalidHandle once the subscription is destroyed)."""
    taken = 0
    with sub.handle:
        while limit is None or taken < limit:
            item = sub.handle.take_message(sub.msg_type, sub.raw)
            if item is None:
                return
            taken += 1
            yield item
