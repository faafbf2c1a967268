#!/usr/bin/env python3
"""A cell controller's view of passive-gripper: call the graph that ``./pg serve`` runs.

1. ``/generate_grasp_candidates`` with the object given inline (vertices and triangles in metres, no file
   shared between the hosts), printing the best candidates;
2. ``/design_gripper`` with progress feedback, cancelled after ``--cancel-after`` seconds when given
   (the result then says CANCELED and the record holds what was done).

Run it inside the project's environment, on the same ROS domain as the served graph::

    ./pg exec -- python examples/cell_controller.py --mesh bench/objects/pallet.stl --cancel-after 20

It uses nothing but rclpy, the project's interfaces and trimesh (to read the mesh file into the request).
"""

from __future__ import annotations

import argparse
import sys
import time

import rclpy
import trimesh
from geometry_msgs.msg import Point
from rclpy.action import ActionClient
from rclpy.node import Node
from shape_msgs.msg import Mesh, MeshTriangle

from pg_msgs.action import DesignGripper
from pg_msgs.msg import ObjectSpec
from pg_msgs.srv import GenerateGraspCandidates


def inline_object(path: str) -> ObjectSpec:
    """The mesh of ``path`` (metres) as an inline ObjectSpec, placed by the graph at its default pose."""
    mesh = trimesh.load(path, force="mesh")
    spec = ObjectSpec(units="m")
    spec.mesh = Mesh(
        vertices=[Point(x=float(x), y=float(y), z=float(z)) for x, y, z in mesh.vertices],
        triangles=[MeshTriangle(vertex_indices=[int(i) for i in face]) for face in mesh.faces],
    )
    return spec


def wait(node: Node, future, timeout: float, what: str):
    """Spin ``node`` until ``future`` is done; SystemExit naming ``what`` after ``timeout`` seconds."""
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        sys.exit(f"cell_controller: no {what} within {timeout:.0f} s")
    return future.result()


def candidates(node: Node, spec: ObjectSpec, timeout: float) -> None:
    client = node.create_client(GenerateGraspCandidates, "/generate_grasp_candidates")
    if not client.wait_for_service(timeout_sec=30.0):
        sys.exit("cell_controller: /generate_grasp_candidates is not served (start ./pg serve)")
    response = wait(node, client.call_async(GenerateGraspCandidates.Request(object=spec)), timeout, "candidates")
    if response.error.code:
        sys.exit(f"cell_controller: candidates refused ({response.error.code}): {response.error.message}")
    print(f"candidates: {len(response.candidates)} of {response.sampled} sampled ({response.seconds:.1f} s)")
    for candidate in response.candidates[:3]:
        print(f"  rank {candidate.rank}: min wrench {candidate.partial_min_wrench:.4g}")


def design(node: Node, spec: ObjectSpec, cancel_after: float | None, timeout: float) -> int:
    client = ActionClient(node, DesignGripper, "/design_gripper")
    if not client.wait_for_server(timeout_sec=30.0):
        sys.exit("cell_controller: /design_gripper is not served (start ./pg serve)")

    def on_feedback(message) -> None:
        feedback = message.feedback
        print(f"feedback: [{feedback.stage}] {100 * feedback.progress:3.0f}% {feedback.detail}", flush=True)

    handle = wait(node, client.send_goal_async(DesignGripper.Goal(object=spec), on_feedback), 30.0, "goal answer")
    if not handle.accepted:
        print("design: refused (the graph is busy with another design)")
        return 4
    result_future = handle.get_result_async()
    if cancel_after is not None:
        end = time.monotonic() + cancel_after
        while time.monotonic() < end and not result_future.done():
            rclpy.spin_once(node, timeout_sec=0.1)
        if not result_future.done():
            print("design: cancelling", flush=True)
            wait(node, handle.cancel_goal_async(), 30.0, "cancel answer")
    result = wait(node, result_future, timeout, "design result").result
    print(f"design: success={result.success} error={result.error.code} {result.error.message!r}")
    print(f"record: {result.record_path or 'not written'}")
    return 0 if result.success else 1


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mesh", required=True, help="mesh file (metres) sent inline")
    parser.add_argument("--cancel-after", type=float, help="cancel the design after this many seconds")
    parser.add_argument("--timeout", type=float, default=3600.0, help="seconds to wait for the design")
    parser.add_argument("--skip-design", action="store_true", help="only ask for candidates")
    args = parser.parse_args()
    rclpy.init()
    node = Node("cell_controller")
    try:
        spec = inline_object(args.mesh)
        candidates(node, spec, timeout=300.0)
        return 0 if args.skip_design else design(node, spec, args.cancel_after, args.timeout)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
