"""The pg_traj action across two processes: feedback, cancel within a second with the best design so far,
an invalid goal ended with its reason, and the server serving the next goal after each."""

from __future__ import annotations

import time

import pytest
import rosproc
from action_msgs.srv import CancelGoal
from shapes import slotted_block

from pg_core.errors import ErrorCode
from pg_msgs.action import OptimizeTrajectory
from pg_msgs.msg import ContactPoint, GraspCandidate
from pg_ros.action_client import LockedActionClient
from pg_ros.convert import object_spec, parameters_msg, point, vector3

pytestmark = pytest.mark.ros
FAST = {"traj.population": 200, "traj.max_evals": 4000, "traj.max_time": 60.0}


def slot_candidate() -> GraspCandidate:
    """Three contacts on the ceiling of the slotted block's slot (object frame), lifting it from below."""
    ceiling = [[-0.012, -0.02, 0.04], [0.012, -0.02, 0.04], [0.0, 0.01, 0.04]]
    return GraspCandidate(
        contacts=[ContactPoint(position=point(p), normal=vector3([0, 0, -1.0])) for p in ceiling], stable=True
    )


@pytest.fixture(scope="module")
def traj(tmp_path_factory):
    rosproc.isolate_domain()
    log = tmp_path_factory.mktemp("traj") / "pg_traj.log"
    exe = rosproc.node_executable("pg_traj", "traj_node")
    proc = rosproc.start([str(exe), "--ros-args", "-r", "__ns:=/traj_0"], log)
    with rosproc.client_node("traj_test") as node:
        client = LockedActionClient(node, OptimizeTrajectory, "/traj_0/pg_traj/optimize_trajectory")
        assert client.wait_for_server(timeout_sec=30), rosproc.log_text(proc)
        yield client, proc
    rosproc.stop(proc)


def _goal(mesh, overrides) -> OptimizeTrajectory.Goal:
    return OptimizeTrajectory.Goal(
        object=object_spec(mesh=mesh), candidate=slot_candidate(), parameters=parameters_msg(overrides)
    )


def _run(client, goal, timeout=180.0, cancel_after_feedback=False):
    feedback = []
    handle = client.send_goal_answered(goal, feedback_callback=feedback.append)
    assert handle.accepted
    canceled_at = None
    if cancel_after_feedback:
        deadline = time.monotonic() + 120
        while not feedback and time.monotonic() < deadline:
            time.sleep(0.05)
        assert feedback, "no feedback before cancel"
        canceled_at = time.monotonic()
        handle.cancel_goal_async()
    result = rosproc.wait_future(handle.get_result_async(), timeout, "result")
    done = time.monotonic()
    return result, feedback, (done - canceled_at if canceled_at else None)


def test_solves_and_reports_feedback(traj):
    client, _ = traj
    result, feedback, _ = _run(client, _goal(slotted_block(), FAST))
    r = result.result
    assert r.error.code in (ErrorCode.OK, ErrorCode.NO_TRAJECTORY, ErrorCode.ARM_COLLISION), r.error.message
    assert r.evaluations > 0 and len(r.keyframes.points) == 4
    assert r.skeleton.fingers == 3 and r.skeleton.joints_per_finger == 4
    assert feedback and feedback[-1].feedback.evaluations > 0


def test_cancel_returns_within_a_second_with_the_best_so_far(traj):
    client, _ = traj
    # The flange cannot be 0.5 m above the floor at this grasp: the search never ends by itself (without the
    # tip pre-search, which would give the candidate up within a second).
    endless = {
        "traj.population": 2000,
        "traj.max_evals": 10_000_000,
        "traj.max_time": 600.0,
        "traj.floor_clearance": 0.5,
        "traj.tip_search_evals": 0,
    }
    result, _, latency = _run(client, _goal(slotted_block(), endless), cancel_after_feedback=True)
    assert latency < 1.0, f"cancel took {latency:.2f} s"
    assert result.result.error.code == ErrorCode.CANCELED
    assert len(result.result.keyframes.points) == 4  # the best design so far


def test_invalid_goal_ends_with_its_reason_then_next_goal_is_served(traj):
    client, proc = traj
    goal = _goal(slotted_block(), {**FAST, "traj.population": -5})
    result, _, _ = _run(client, goal, timeout=30)
    assert result.result.error.code == ErrorCode.BAD_PARAMETER
    assert "traj.population" in result.result.error.message
    bad = _goal(slotted_block(), FAST)
    bad.candidate.contacts[0].normal = vector3([0.0, 0.0, 0.0])
    result, _, _ = _run(client, bad, timeout=30)
    assert result.result.error.code == ErrorCode.BAD_PARAMETER and "normal" in result.result.error.message
    result, _, _ = _run(client, _goal(slotted_block(), FAST))
    assert result.result.evaluations > 0
    assert proc.poll() is None


def test_sigint_during_a_goal_ends_the_process_promptly_and_quietly(tmp_path):
    """What the supervisor does at the end of a run: SIGINT while a search runs. The search stops at its
    next check and the process exits 0 within seconds, without a traceback in its log."""
    import signal

    exe = rosproc.node_executable("pg_traj", "traj_node")
    proc = rosproc.start([str(exe), "--ros-args", "-r", "__ns:=/traj_sigint"], tmp_path / "pg_traj.log")
    try:
        with rosproc.client_node("traj_sigint_test") as node:
            client = LockedActionClient(node, OptimizeTrajectory, "/traj_sigint/pg_traj/optimize_trajectory")
            assert client.wait_for_server(timeout_sec=30), rosproc.log_text(proc)
            endless = {"traj.population": 2000, "traj.max_evals": 10_000_000, "traj.max_time": 600.0}
            goal = _goal(slotted_block(), {**endless, "traj.floor_clearance": 0.5, "traj.tip_search_evals": 0})
            feedback = []
            handle = client.send_goal_answered(goal, feedback_callback=feedback.append)
            deadline = time.monotonic() + 120
            while not feedback and time.monotonic() < deadline:
                time.sleep(0.05)
            assert handle.accepted and feedback, rosproc.log_text(proc)
            sent = time.monotonic()
            proc.send_signal(signal.SIGINT)
            code = proc.wait(timeout=15)
            took = time.monotonic() - sent
    finally:
        rosproc.stop(proc)
    log = (tmp_path / "pg_traj.log").read_text()
    assert code == 0, log[-3000:]
    assert took < 5.0, f"exit took {took:.1f} s"
    assert "Traceback" not in log, log[-3000:]


def test_a_cancel_of_a_finished_goal_is_refused_and_the_node_serves_on(traj):
    """A cell controller that cancels a goal which has just ended gets the action's "terminated" answer, not a
    hang or a crash, and the next goal is served."""
    client, proc = traj
    goal = _goal(slotted_block(), {**FAST, "traj.population": -5})  # refused at once: a goal that ends quickly
    handle = client.send_goal_answered(goal)
    rosproc.wait_future(handle.get_result_async(), 30, "result")
    answer = rosproc.wait_future(handle.cancel_goal_async(), 10, "cancel answer")
    assert answer.return_code == CancelGoal.Response.ERROR_GOAL_TERMINATED
    assert not answer.goals_canceling
    result, _, _ = _run(client, _goal(slotted_block(), FAST))
    assert result.result.evaluations > 0 and proc.poll() is None
