"""The ``pg_grasp`` node: serves ``GenerateGraspCandidates``.

A thin adapter: it turns the request into a scene (pg_ros.convert), runs the pure pipeline
(pg_grasp.pipeline) and answers with the ranked candidates, or with a specific error. A bad request never
takes the node down.

The node also declares the ``traj`` and ``topopt`` sections: the contact filter judges each contact with the
finger pg_traj will build (``traj.offset``, ``traj.skeleton_floor_clearance``) and keeps it out of the bolt
columns pg_topopt keeps clear (``topopt.bolt_circle_diameter``, ``bolt_head_diameter``, ``voxel``), so the
shared params file and a request's overrides reach it as they reach those nodes.
"""

from __future__ import annotations

import sys
import time

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from pg_core.errors import ErrorCode
from pg_core.params import Params
from pg_grasp.pipeline import generate_candidates
from pg_grasp.sampling import FingerModel
from pg_msgs.msg import GraspCandidate
from pg_msgs.srv import GenerateGraspCandidates
from pg_ros.convert import (
    contacts_to_msgs,
    error_from_exception,
    error_msg,
    parameters_from_msg,
    pose_msg,
    scene_from_spec,
)
from pg_ros.node_params import declare_mesh_roots, declare_params
from pg_ros.stage_server import run_node

SERVICE = "generate_grasp_candidates"


# Requests wait in the service's reader while one is computed; the default depth of 10 drops the 11th
# waiting request without an answer (its client waits forever), which 20 cell controllers at once reach.
REQUEST_QUEUE = QoSProfile(depth=200, reliability=ReliabilityPolicy.RELIABLE)


def candidate_msg(scene, cand) -> GraspCandidate:
    """A library GraspCandidate (base frame) → message (object frame)."""
    return GraspCandidate(
        contacts=contacts_to_msgs(scene, cand.contacts, cand.normals, cand.contact_forces),
        stable=bool(cand.stable),
        partial_min_wrench=float(cand.partial_min_wrench),
        finger_length=float(cand.finger_length),
        rank=int(cand.rank),
        front=int(cand.front),
    )


class GraspNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("pg_grasp", **kwargs)
        self.params: Params = declare_params(self, ("scene", "grasp", "traj", "topopt"))
        self.mesh_roots = declare_mesh_roots(self)
        self.create_service(GenerateGraspCandidates, SERVICE, self.on_request, qos_profile=REQUEST_QUEUE)
        self.get_logger().info(f"serving ~/{SERVICE} (mu={self.params.grasp.mu}, points={self.params.grasp.n_points})")

    def on_request(self, request, response):
        t0 = time.monotonic()
        self.get_logger().info("request received: sampling and ranking grasp configurations")
        try:
            params = parameters_from_msg(request.parameters, self.params)
            scene = scene_from_spec(request.object, params, self.mesh_roots)
            result = generate_candidates(scene, params.grasp, FingerModel.from_params(params.traj, params.topopt))
        except Exception as exc:  # every failure becomes an answer; the node stays up
            response.error = error_from_exception(exc)
            response.seconds = time.monotonic() - t0
            level = self.get_logger().error if response.error.code == ErrorCode.INTERNAL else self.get_logger().warn
            level(f"request refused: {response.error.message}")
            return response
        response.candidates = [candidate_msg(scene, c) for c in result.candidates]
        response.sampled = int(result.counts["sampled"])
        response.stable = int(result.counts["stable"])
        response.reachable = int(result.counts["reachable"])
        response.seconds = time.monotonic() - t0
        response.pose_in_base = pose_msg(scene.T_base_object)
        response.grasp_joints = [float(q) for q in scene.q_grasp]
        response.units = scene.units
        response.error = error_msg()
        self.get_logger().info(
            f"{len(response.candidates)} candidates for {scene.source} in {response.seconds:.2f} s "
            f"(sampled {response.sampled}, stable {response.stable}, reachable {response.reachable})"
        )
        return response


def main() -> int:
    return run_node(GraspNode)


if __name__ == "__main__":
    sys.exit(main())
