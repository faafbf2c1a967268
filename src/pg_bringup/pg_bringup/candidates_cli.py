"""``./pg candidates MESH``: ask the pg_grasp service for ranked candidates and print them."""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np

from pg_bringup.object_args import add_object_args, cli_params, request_overrides, spec_from_args
from pg_bringup.ros_client import ClientError, RosClient
from pg_core.errors import ErrorCode, PgError
from pg_core.params import ParamError
from pg_core.transforms import matrix_to_pose, transform_points, transform_vectors
from pg_msgs.srv import GenerateGraspCandidates
from pg_ros.convert import parameters_msg, pose_from_msg, xyz

SERVICE = "/generate_grasp_candidates"


def parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="./pg candidates", description="Rank grasp-configuration candidates.")
    add_object_args(p)
    p.add_argument("--json", action="store_true", help="print one JSON document instead of a table")
    p.add_argument("--top", type=int, default=20, help="rows of the table (default 20; --json prints all)")
    p.add_argument("--timeout", type=float, default=300.0, help="seconds to wait for the answer")
    return p.parse_args(argv)


def document(args: argparse.Namespace, response) -> dict:
    """The --json document: positions and outward normals in the robot base frame, metres."""
    t = pose_from_msg(response.pose_in_base)
    cands = []
    for c in response.candidates:
        p = transform_points(t, np.array([xyz(k.position) for k in c.contacts]))
        n = transform_vectors(t, np.array([xyz(k.normal) for k in c.contacts]))
        cands.append(
            {
                "rank": c.rank,
                "front": c.front,
                "stable": c.stable,
                "partial_min_wrench": c.partial_min_wrench,
                "finger_length": c.finger_length,
                "contacts": [{"position": p[i].tolist(), "normal": n[i].tolist()} for i in range(3)],
            }
        )
    return {
        "object": {"mesh": args.mesh, "units": response.units, "pose_in_base": matrix_to_pose(t)},
        "counts": {"sampled": response.sampled, "stable": response.stable, "reachable": response.reachable},
        "timing_s": response.seconds,
        "candidates": cands,
    }


def table(doc: dict, top: int) -> str:
    c = doc["counts"]
    lines = [
        f"{doc['object']['mesh']}: sampled {c['sampled']}, stable {c['stable']}, reachable {c['reachable']}, "
        f"{len(doc['candidates'])} ranked in {doc['timing_s']:.2f} s",
        f"{'rank':>4} {'front':>5} {'wrench':>9} {'finger m':>9}  contacts (base frame, m)",
    ]
    for cand in doc["candidates"][:top]:
        pts = "  ".join("(" + ", ".join(f"{v:+.3f}" for v in k["position"]) + ")" for k in cand["contacts"])
        wrench, finger = cand["partial_min_wrench"], cand["finger_length"]
        lines.append(f"{cand['rank']:>4} {cand['front']:>5} {wrench:>9.4f} {finger:>9.4f}  {pts}")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    args = parse(argv)
    try:
        cli_params(args)  # validate the params file and --set before talking to the graph
        request = GenerateGraspCandidates.Request(
            object=spec_from_args(args),
            parameters=parameters_msg(request_overrides(args, ("scene", "grasp", "traj", "topopt"))),
        )
    except (ParamError, PgError, ValueError) as exc:
        print(f"pg candidates: {exc}", file=sys.stderr)
        return 2
    try:
        with RosClient("pg_candidates") as ros:
            if not ros.service_available(GenerateGraspCandidates, SERVICE, wait=1.5):
                ros.start_node("pg_grasp", "grasp_node", args.params)
            response = ros.call(GenerateGraspCandidates, SERVICE, request, timeout=args.timeout, server_wait=30.0)
    except ClientError as exc:
        print(f"pg candidates: {exc}", file=sys.stderr)
        return 4
    if response.error.code != ErrorCode.OK:
        print(f"pg candidates: {ErrorCode(response.error.code).name}: {response.error.message}", file=sys.stderr)
        return 1
    doc = document(args, response)
    print(json.dumps(doc, indent=2) if args.json else table(doc, args.top))
    return 0
