"""When a job on a pg_traj server counts as lost, on stand-ins for the server's client, handle and node watch:
its node gone, its server missing from the graph, or no result by its deadline (then it is also cancelled)."""

import time

from rclpy.task import Future

import pg_bringup.action_worker as action_worker
from pg_bringup.action_worker import ActionJob


class Watch:
    label = "/traj_cell_0/pg_traj"

    def __init__(self) -> None:
        self.gone = False

    def lost(self) -> bool:
        return self.gone


class Client:
    def __init__(self) -> None:
        self.ready = True

    def server_is_ready(self) -> bool:
        return self.ready

    def server_status(self, goal_id):
        return None  # the server lists no finished goal: the result is not asked for again


class Handle:
    goal_id = None

    def __init__(self) -> None:
        self.cancels = 0

    def get_result_async(self) -> Future:
        return Future()

    def cancel_goal_async(self) -> None:
        self.cancels += 1


def test_a_job_without_an_answer_by_its_deadline_is_lost_and_cancelled():
    handle = Handle()
    job = ActionJob(handle, Watch(), Client(), answer_within=0.1)
    assert not job.lost() and not job.done()
    time.sleep(0.15)
    assert job.lost() and job.lost_because == "no result within 0.1 s"
    assert handle.cancels == 1
    assert job.lost() and handle.cancels == 1  # the reason stays; the cancel is sent once


def test_a_job_whose_node_went_is_lost_at_once_and_one_without_a_deadline_waits():
    watch = Watch()
    job = ActionJob(Handle(), watch, Client())
    time.sleep(0.05)
    assert not job.lost()  # no deadline: a long search is not a lost one
    watch.gone = True
    assert job.lost() and "/traj_cell_0/pg_traj died" in job.lost_because


def test_a_job_whose_server_left_the_graph_is_lost_after_a_while(monkeypatch):
    monkeypatch.setattr(action_worker, "GONE_AFTER", 0.05)
    client = Client()
    job = ActionJob(Handle(), Watch(), client)
    client.ready = False
    assert not job.lost()
    time.sleep(0.1)
    assert job.lost() and "missing from the graph" in job.lost_because
