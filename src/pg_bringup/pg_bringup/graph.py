"""The node graph: which processes make up passive-gripper, in one list.

The supervisor (``./pg graph``, ``./pg design``) and the ROS launch file (``launch/graph.launch.py``, for
users with a full ROS install) both build their processes from :func:`graph_nodes`, and every node reads
the same params file, so the two ways of starting the graph cannot drift apart.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field


@dataclass(frozen=True)
class NodeSpec:
    """One process of the graph: ``ros2 run <package> <executable>`` with a node name and namespace."""

    name: str
    package: str
    executable: str
    namespace: str = ""
    restart: bool = True  # restart when it dies (False: the whole run fails with a clear message)
    arguments: tuple[str, ...] = field(default_factory=tuple)

    @property
    def label(self) -> str:
        """Short name for log prefixes."""
        return f"{self.namespace.strip('/')}/{self.name}".strip("/")

    def ros_args(self, params_file: str) -> list[str]:
        args = [*self.arguments, "--ros-args", "--params-file", params_file, "-r", f"__node:={self.name}"]
        if self.namespace:
            args += ["-r", f"__ns:={self.namespace}"]
        return args


def traj_namespaces(workers: int) -> list[str]:
    """Namespaces of the pg_traj workers: one action server per worker, ``/traj_<k>/optimize_trajectory``."""
    return [f"/traj_{k}" for k in range(workers)]


def graph_nodes(workers: int = 2, simulated: bool = True, record: bool = True, topopt: bool = True) -> list[NodeSpec]:
    """Every node of a design run, in start order; ``workers`` 0 or no ``topopt``: the graph relies on the
    trajectory workers or topology servers of ``./pg worker`` (on any host of the domain)."""
    nodes = [NodeSpec("pg_grasp", "pg_grasp", "grasp_node")]
    nodes += [NodeSpec("pg_traj", "pg_traj", "traj_node", namespace=ns) for ns in traj_namespaces(workers)]
    if topopt:
        nodes.append(NodeSpec("pg_topopt", "pg_topopt", "topopt_node"))
    if simulated:
        nodes.append(NodeSpec("sim_ur5", "pg_sim", "sim_ur5_node"))
    nodes.append(NodeSpec("driver", "pg_pick", "driver_node"))
    if record:
        nodes.append(NodeSpec("recorder", "pg_bringup", "recorder_node"))  # a restart writes a new file
    nodes.append(NodeSpec("orchestrator", "pg_bringup", "orchestrator_node"))
    return nodes


def host_label(host: str) -> str:
    """``host`` as a ROS name token (letters, digits, underscores; not starting with a digit)."""
    label = re.sub(r"[^A-Za-z0-9_]", "_", host.strip()).strip("_") or "host"
    return label if not label[0].isdigit() else f"h{label}"


def worker_nodes(host: str, traj: int, topopt: int) -> list[NodeSpec]:
    """The nodes of ``./pg worker`` on ``host``: trajectory workers in ``/traj_<host>_<k>`` and topology
    servers in ``/topopt_<host>_<k>``, names no other host's workers share."""
    label = host_label(host)
    nodes = [NodeSpec("pg_traj", "pg_traj", "traj_node", namespace=f"/traj_{label}_{k}") for k in range(traj)]
    nodes += [
        NodeSpec("pg_topopt", "pg_topopt", "topopt_node", namespace=f"/topopt_{label}_{k}") for k in range(topopt)
    ]
    return nodes
