"""The ``pg_traj`` node: serves ``OptimizeTrajectory`` (``~/optimize_trajectory``) for one candidate.

Several instances run side by side in their own namespaces (``/traj_0``, ``/traj_1`` … on the design's
own graph, ``/traj_<host>_0`` … from ``./pg worker`` on any host of the domain) so that the orchestrator,
which finds them on the graph, tries candidates in parallel. A busy instance rejects new goals; each result
names the host that ran it (parameter ``host``). Feedback every 0.5 s; cancel returns the best design so
far within a second; the skeleton and the swept keyframes are published as markers on ``/pg/markers``.
"""

from __future__ import annotations

import socket
import sys
from types import SimpleNamespace

from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from pg_core.errors import ErrorCode
from pg_core.mesh import mesh_hash
from pg_core.robot import default_robot
from pg_msgs.action import OptimizeTrajectory
from pg_ros.convert import (
    contacts_from_msgs,
    error_msg,
    keyframes_msg,
    parameters_from_msg,
    scene_from_spec,
    skeleton_msg,
)
from pg_ros.node_params import declare_mesh_roots, declare_params
from pg_ros.stage_server import GoalContext, StageServer, run_node
from pg_traj.convert import cost_terms_msg, design_markers
from pg_traj.optimize import optimize_candidate
from pg_traj.path_collision import collision_world

ACTION = "optimize_trajectory"
MARKERS = "/pg/markers"


class TrajNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("pg_traj", **kwargs)
        self.params = declare_params(self, ("scene", "traj"))
        self.mesh_roots = declare_mesh_roots(self)
        self.host = str(self.declare_parameter("host", socket.gethostname()).value)  # named in every result
        self.robot = default_robot()
        self.markers = self.create_publisher(MarkerArray, MARKERS, 10)
        self._worlds: dict[tuple, object] = {}
        self.server = StageServer(self, OptimizeTrajectory, f"~/{ACTION}", self.execute)
        self.get_logger().info(f"serving {self.get_namespace().rstrip('/')}/{self.get_name()}/{ACTION}")

    def world(self, scene, offset: float):
        """The object's collision world, kept per object (the geodesic table is also cached on disk)."""
        key = (mesh_hash(scene.mesh_object), offset)
        if key not in self._worlds:
            self._worlds = {key: collision_world(scene.mesh_object, offset)}
        return self._worlds[key]

    def execute(self, goal, ctx: GoalContext):
        self.get_logger().info(f"rank {goal.candidate.rank}: received")  # which worker took which rank, as it does
        params = parameters_from_msg(goal.parameters, self.params)
        scene = scene_from_spec(goal.object, params, self.mesh_roots)
        contacts, normals, _ = contacts_from_msgs(scene, goal.candidate.contacts)
        candidate = SimpleNamespace(contacts=contacts, normals=normals, rank=goal.candidate.rank)

        def progress(evals: int, cost: float, terms: dict, elapsed: float) -> None:
            ctx.feedback(evaluations=int(evals), best=cost_terms_msg(cost, terms), elapsed=float(elapsed))

        world = self.world(scene, params.traj.offset)
        res = optimize_candidate(scene, candidate, params.traj, world, progress, ctx.should_stop, self.robot)
        ns = f"{self.get_namespace().strip('/') or 'pg_traj'}/rank_{goal.candidate.rank}"
        stamp = self.get_clock().now().to_msg()
        self.markers.publish(design_markers(self.robot, res.keyframes, res.skeleton, ns, stamp))
        result = OptimizeTrajectory.Result(
            success=bool(res.success),
            keyframes=keyframes_msg(res.keyframes),
            skeleton=skeleton_msg(res.skeleton),
            cost=cost_terms_msg(res.cost, res.terms),
            arm_clearance=float(res.arm_clearance),
            evaluations=int(res.evaluations),
            seconds=float(res.elapsed_s),
            host=self.host,
        )
        code = res.error_code or (ErrorCode.OK if res.success else ErrorCode.NO_TRAJECTORY)
        result.error = error_msg(code, res.error)
        self.get_logger().info(
            f"rank {goal.candidate.rank}: {'success' if res.success else res.error} "
            f"({res.evaluations} evaluations, {res.elapsed_s:.1f} s)"
        )
        return result


def main() -> int:
    return run_node(TrajNode)


if __name__ == "__main__":
    sys.exit(main())
