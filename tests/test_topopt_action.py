"""The pg_topopt action across two processes: feedback every iteration, the files as bytes (and as paths
when the goal names a folder), cancel within a second with the best design so far, invalid goals ended with
their reason, and the next goal served after each."""

from __future__ import annotations

import io
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import rosproc
import trimesh

from pg_core.errors import ErrorCode
from pg_core.transforms import invert, transform_points, transform_vectors
from pg_msgs.action import OptimizeTopology
from pg_msgs.msg import ContactPoint, GraspCandidate
from pg_ros.action_client import LockedActionClient
from pg_ros.convert import keyframes_msg, object_spec, parameters_msg, point, skeleton_msg, vector3

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src" / "pg_topopt" / "test"))
from cases import front_face_case

pytestmark = pytest.mark.ros
CASE = front_face_case()
SMALL = {"topopt.voxel": 0.004, "topopt.margin": 0.01, "topopt.iterations": 8}


def goal(overrides=None, keyframes=None, voxel=0.0) -> OptimizeTopology.Goal:
    t = invert(CASE.scene.T_base_object)
    p, n, f = (
        transform_points(t, CASE.contacts),
        transform_vectors(t, CASE.normals),
        transform_vectors(t, CASE.forces),
    )
    cand = GraspCandidate(
        contacts=[ContactPoint(position=point(p[i]), normal=vector3(n[i]), force=vector3(f[i])) for i in range(3)]
    )
    return OptimizeTopology.Goal(
        object=object_spec(mesh=CASE.scene.mesh_object),
        candidate=cand,
        keyframes=keyframes_msg(CASE.keyframes if keyframes is None else keyframes),
        skeleton=skeleton_msg(CASE.skeleton),
        voxel_size=voxel,
        parameters=parameters_msg({**SMALL, **(overrides or {})}),
    )


@pytest.fixture(scope="module")
def topopt(tmp_path_factory):
    rosproc.isolate_domain()
    log = tmp_path_factory.mktemp("topopt") / "pg_topopt.log"
    proc = rosproc.start([str(rosproc.node_executable("pg_topopt", "topopt_node"))], log)
    with rosproc.client_node("topopt_test") as node:
        client = LockedActionClient(node, OptimizeTopology, "/pg_topopt/optimize_topology")
        assert client.wait_for_server(timeout_sec=30), rosproc.log_text(proc)
        yield client, proc
    rosproc.stop(proc)


def run(client, g, cancel_after_iteration: int | None = None, timeout=300.0):
    feedback = []
    handle = client.send_goal_answered(g, feedback_callback=feedback.append)
    assert handle.accepted
    t_cancel = None
    if cancel_after_iteration is not None:
        deadline = time.monotonic() + 180
        while not any(f.feedback.iteration >= cancel_after_iteration for f in feedback):
            assert time.monotonic() < deadline, "no feedback"
            time.sleep(0.02)
        t_cancel = time.monotonic()
        handle.cancel_goal_async()
    result = rosproc.wait_future(handle.get_result_async(), timeout, "result").result
    return result, feedback, (time.monotonic() - t_cancel if t_cancel else None)


def test_design_with_feedback_every_iteration(topopt, tmp_path):
    client, _ = topopt
    g = goal()
    g.output_dir = str(tmp_path)
    result, feedback, _ = run(client, g)
    assert result.success, result.error.message
    assert [f.feedback.iteration for f in feedback][-1] == result.iterations > 0
    assert all(np.isfinite(f.feedback.compliance) and 0 < f.feedback.volume_fraction <= 1 for f in feedback)
    d = result.design
    assert len(d.mesh.triangles) > 100 and d.mass > 0 and d.voxel_size == pytest.approx(0.004)
    assert Path(d.stl_path).is_file() and Path(d.threemf_path).is_file() and Path(d.pads_stl_path).is_file()
    for data, path in ((d.stl, d.stl_path), (d.pads_stl, d.pads_stl_path), (d.threemf, d.threemf_path)):
        assert bytes(data) == Path(path).read_bytes()  # the same files, for a client on another host
    # What the stage cost, on what grid: every voxel it may fill lies in the grid, one solve per iteration.
    grid = [int(n) for n in result.grid_shape]
    assert min(grid) > 2 and 0 < result.active_voxels < np.prod(grid)
    assert result.solves == result.iterations and result.dofs > 0 and 0 < result.solve_seconds < result.seconds


def test_a_goal_without_a_folder_gets_the_files_as_bytes_and_leaves_none_behind(topopt):
    client, _ = topopt
    before = set(Path(tempfile.gettempdir()).glob("pg_topopt_*"))
    result, _, _ = run(client, goal())
    assert result.success, result.error.message
    d = result.design
    assert d.stl_path == d.pads_stl_path == d.threemf_path == ""
    body = trimesh.load(io.BytesIO(bytes(d.stl)), file_type="stl")
    assert body.is_watertight and body.extents.max() > 20  # millimetres, as the file is
    assert len(d.pads_stl) > 0 and bytes(d.threemf[:2]) == b"PK"  # a 3MF is a zip
    assert set(Path(tempfile.gettempdir()).glob("pg_topopt_*")) == before  # its own folder was removed


def test_cancel_within_a_second_returns_the_best_so_far(topopt):
    client, _ = topopt
    result, _, latency = run(client, goal({"topopt.iterations": 400, "topopt.voxel": 0.003}), cancel_after_iteration=2)
    assert latency < 1.0, f"cancel took {latency:.2f} s"
    assert result.error.code == ErrorCode.CANCELED
    assert len(result.design.mesh.triangles) > 0  # the best design so far (unrefined surface)


@pytest.mark.parametrize(
    ("make", "code", "needle"),
    [
        (lambda: goal(voxel=0.5), ErrorCode.BAD_PARAMETER, "voxel size 500 mm is outside"),
        (lambda: goal(keyframes=CASE.keyframes[:1]), ErrorCode.BAD_PARAMETER, "keyframes"),
        (lambda: goal({"topopt.memory_budget": 1.0e6}), ErrorCode.DOMAIN_TOO_LARGE, "memory budget"),
    ],
)
def test_invalid_goals_end_with_their_reason(topopt, make, code, needle):
    client, proc = topopt
    result, _, _ = run(client, make(), timeout=60)
    assert result.error.code == code, result.error.message
    assert needle in result.error.message
    assert proc.poll() is None
