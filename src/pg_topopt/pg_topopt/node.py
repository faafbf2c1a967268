"""The ``pg_topopt`` node: serves ``OptimizeTopology`` (``/pg_topopt/optimize_topology``).

Turns the goal into the library's inputs, runs :func:`pg_topopt.pipeline.design_gripper` with feedback
every SIMP iteration, and answers with a ``GripperDesign`` (mesh inline in the flange frame, metres; the STL
and 3MF files, millimetres, as bytes, and as paths when the goal named an output folder: a client on another
host cannot read this host's files). Cancel ends the optimisation within an iteration and returns the best
design so far (its unrefined surface, no files). Invalid goals end at once with the reason.
"""

from __future__ import annotations

import contextlib
import sys
import tempfile
from array import array
from pathlib import Path

import numpy as np
from rclpy.node import Node

from pg_core.errors import ErrorCode, PgError
from pg_msgs.action import OptimizeTopology
from pg_msgs.msg import GripperDesign
from pg_ros.convert import (
    contacts_from_msgs,
    error_msg,
    keyframes_from_msg,
    mesh_msg,
    parameters_from_msg,
    scene_from_spec,
    skeleton_from_msg,
    vector3,
)
from pg_ros.node_params import declare_mesh_roots, declare_params
from pg_ros.stage_server import GoalContext, StageServer, run_node
from pg_topopt.pipeline import design_gripper

ACTION = "~/optimize_topology"


class TopoptNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("pg_topopt", **kwargs)
        self.params = declare_params(self, ("scene", "topopt"))
        self.mesh_roots = declare_mesh_roots(self)
        self.server = StageServer(self, OptimizeTopology, ACTION, self.execute)
        self.get_logger().info(
            f"serving /{self.get_name()}/optimize_topology (voxel {self.params.topopt.voxel * 1000:g} mm)"
        )

    def execute(self, goal, ctx: GoalContext):
        params = parameters_from_msg(goal.parameters, self.params)
        if goal.voxel_size != 0.0:
            if not np.isfinite(goal.voxel_size) or goal.voxel_size < 0:
                raise PgError(
                    ErrorCode.BAD_PARAMETER, f"voxel_size must be > 0 m (or 0 for the default), got {goal.voxel_size}"
                )
            params.topopt.voxel = float(goal.voxel_size)
        scene = scene_from_spec(goal.object, params, self.mesh_roots)
        contacts, normals, forces = contacts_from_msgs(scene, goal.candidate.contacts)
        if not np.any(np.abs(forces) > 0):
            raise PgError(ErrorCode.BAD_PARAMETER, "the candidate carries no contact forces (take it from pg_grasp)")
        keyframes = keyframes_from_msg(goal.keyframes)
        skeleton = skeleton_from_msg(goal.skeleton)

        def progress(iteration: int, compliance: float, volume: float, change: float, elapsed: float) -> None:
            ctx.feedback(
                iteration=int(iteration), compliance=float(compliance), volume_fraction=float(volume),
                change=float(change), elapsed=float(elapsed),
            )  # fmt: skip

        with contextlib.ExitStack() as stack:  # no folder named: a temporary one, gone once its files are read
            named = Path(goal.output_dir) if goal.output_dir else None
            out_dir = named or Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="pg_topopt_")))
            res = design_gripper(
                scene, contacts, normals, forces, keyframes, skeleton, params, out_dir, progress, ctx.should_stop
            )
            files = {key: Path(path).read_bytes() for key, path in res.paths.items() if Path(path).is_file()}
        result = OptimizeTopology.Result(
            iterations=int(res.iterations),
            seconds=float(res.timings.get("total", 0.0)),
            grid_shape=[int(n) for n in res.grid_shape],
            active_voxels=res.active_voxels,
            dofs=int(res.dofs),
            solves=len(res.solve_seconds),
            solve_seconds=float(sum(res.solve_seconds)),
        )
        design = GripperDesign(voxel_size=float(res.voxel), mass=float(res.mass_kg), volume=float(res.volume_m3))
        if res.mesh is not None:
            design.mesh = mesh_msg(res.mesh)
            lo, hi = res.mesh.bounds
            design.bbox_min, design.bbox_max = vector3(lo), vector3(hi)
        for field, key in (("stl", "stl"), ("pads_stl", "pads_stl"), ("threemf", "3mf")):
            if key in files:
                setattr(design, field, array("B", files[key]))
                if named is not None:  # the paths mean something only where the caller named the folder
                    setattr(design, f"{field}_path", str(res.paths[key]))
        result.design = design
        result.success = bool(res.mesh is not None and not res.error and not res.stopped)
        code = ErrorCode.OK if result.success else (ErrorCode.CANCELED if res.stopped else ErrorCode.TOPOLOGY_FAILED)
        result.error = error_msg(code, res.error)
        self.get_logger().info(
            f"{'done' if result.success else res.error}: {res.grid_shape} voxels, {res.iterations} iterations, "
            f"{res.seconds_per_solve:.2f} s/solve, {result.seconds:.1f} s, {res.mass_kg * 1000:.1f} g"
        )
        return result


def main() -> int:
    return run_node(TopoptNode)


if __name__ == "__main__":
    sys.exit(main())
