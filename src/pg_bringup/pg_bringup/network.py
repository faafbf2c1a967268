"""How far this process and the nodes it starts look for peers: the ROS 2 discovery range, chosen on the
command line (``--network``, ``--peer``) and applied to the environment before rclpy starts.

The default is this host only (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, set by ``./pg``): a graph that
other machines can reach is the user's explicit choice. ``--network subnet`` opens discovery to the local
subnet (multicast); ``--peer HOST`` (repeatable) adds a static peer by address or name, for routed networks
where multicast does not pass (``ROS_STATIC_PEERS``, which a user may also export; peers are reached
whatever the range).
"""

from __future__ import annotations

import argparse
import os

RANGES = {"localhost": "LOCALHOST", "subnet": "SUBNET"}


def add_network_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--network",
        choices=sorted(RANGES),
        default="localhost",
        help="where DDS discovery looks for the rest of the graph: this host only (default) or the local subnet",
    )
    parser.add_argument(
        "--peer",
        action="append",
        default=[],
        metavar="HOST",
        help="a host (address or name) to discover directly, e.g. across a router (repeatable; ROS_STATIC_PEERS)",
    )


def apply_network(args: argparse.Namespace) -> str:
    """Set the discovery environment from ``args`` (for this process and every node it starts); a line that
    says what was opened."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = RANGES[args.network]
    peers = [peer.strip() for peer in args.peer if peer.strip()]
    if peers:
        os.environ["ROS_STATIC_PEERS"] = ";".join(peers)
    else:  # peers the user exported are their choice too
        peers = [peer for peer in os.environ.get("ROS_STATIC_PEERS", "").split(";") if peer.strip()]
    reach = "this host only" if args.network == "localhost" else "the local subnet"
    return f"discovery: {reach}" + (f", and the peers {', '.join(peers)}" if peers else "")
