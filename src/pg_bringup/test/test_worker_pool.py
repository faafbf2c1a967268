"""The trajectory stage's scheduler on simulated workers and a simulated clock: order, stopping rules,
failures kept, lost jobs re-queued, a pool whose workers all vanished, workers that join and leave while it
runs, cancellation."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from pg_bringup.worker_pool import PoolCanceled, WorkerPool, WorkersLost


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds


@dataclass
class Item:
    rank: int
    seconds: float  # how long a job on it takes
    success: bool


@dataclass
class Job:
    clock: Clock
    item: Item
    worker: SimulatedWorker
    ends_at: float
    canceled: bool = False

    def done(self) -> bool:
        return not self.worker.dead and self.clock() >= self.ends_at

    def result(self) -> tuple[int, bool]:
        return self.item.rank, self.item.success

    def lost(self) -> bool:
        return self.worker.dead

    def cancel(self) -> None:
        self.canceled = True


@dataclass
class SimulatedWorker:
    name: str
    clock: Clock
    dies_at: float = float("inf")  # the worker's process dies then (its job is lost)
    back_at: float = float("inf")  # and its restarted server is available again then
    refuses: int = 0  # the first goals it refuses (busy)
    started: list[int] = field(default_factory=list)
    jobs: list[Job] = field(default_factory=list)

    @property
    def dead(self) -> bool:
        return self.dies_at <= self.clock() < self.back_at

    def available(self) -> bool:
        return not self.dead

    def start(self, item: Item) -> Job | None:
        if self.refuses:
            self.refuses -= 1
            return None
        self.started.append(item.rank)
        job = Job(self.clock, item, self, self.clock() + item.seconds)
        self.jobs.append(job)
        return job


def pool(workers, clock, **kwargs) -> WorkerPool:
    return WorkerPool(workers, succeeded=lambda result: result[1], clock=clock, sleep=clock.sleep, **kwargs)


def items(*spec: tuple[float, bool]) -> list[Item]:
    return [Item(rank, seconds, success) for rank, (seconds, success) in enumerate(spec)]


def test_items_go_out_in_order_to_idle_workers_and_stop_at_the_successes_needed():
    clock = Clock()
    a, b = SimulatedWorker("a", clock), SimulatedWorker("b", clock)
    queue = items((1.0, False), (5.0, True), (1.0, True), (1.0, True), (1.0, True))
    outcome = pool([a, b], clock, needed=2).run(queue)
    assert a.started == [0, 2, 3] and b.started == [1]
    assert [result for _, result in outcome.finished] == [(0, False), (2, True), (3, True)]
    assert len(outcome.successes(lambda result: result[1])) == 2
    assert b.jobs[0].canceled  # rank 1 was still running when the second success came
    assert outcome.workers_of[id(queue[2])] == "a"


def test_failures_are_kept_and_the_pool_ends_when_the_items_run_out():
    clock = Clock()
    outcome = pool([SimulatedWorker("a", clock)], clock, needed=3).run(items((1.0, False), (1.0, True)))
    assert [result for _, result in outcome.finished] == [(0, False), (1, True)]
    assert not outcome.stopped_by_time and not outcome.losses


def test_the_stage_time_ends_the_pool_once_one_success_is_in():
    clock = Clock()
    a, b = SimulatedWorker("a", clock), SimulatedWorker("b", clock)
    queue = items((2.0, True), (100.0, False), (100.0, False), (1.0, True))
    outcome = pool([a, b], clock, needed=3, stage_time=10.0).run(queue)
    assert outcome.stopped_by_time and 10.0 < clock.now < 10.5
    assert [result for _, result in outcome.finished] == [(0, True)]
    assert all(job.canceled for job in a.jobs[1:] + b.jobs)


def test_without_a_success_the_stage_time_does_not_end_the_pool():
    clock = Clock()
    outcome = pool([SimulatedWorker("a", clock)], clock, needed=1, stage_time=1.0).run(items((5.0, False), (1.0, True)))
    assert [result for _, result in outcome.finished] == [(0, False), (1, True)]


def test_a_lost_job_goes_to_another_worker_and_nothing_is_lost():
    clock = Clock()
    a = SimulatedWorker("a", clock, dies_at=2.0)  # dies for good while running rank 0
    b = SimulatedWorker("b", clock)
    outcome = pool([a, b], clock, needed=2).run(items((10.0, True), (3.0, False), (1.0, True)))
    assert [loss.worker for loss in outcome.losses] == ["a"] and outcome.losses[0].item.rank == 0
    assert b.started == [1, 0, 2]  # rank 0 went back to the front of the queue
    assert sorted(result for _, result in outcome.finished) == [(0, True), (1, False), (2, True)]


def test_the_restarted_worker_takes_its_lost_item_again():
    clock = Clock()
    a = SimulatedWorker("a", clock, dies_at=1.0, back_at=4.0)
    outcome = pool([a], clock, needed=1).run(items((3.0, True)))
    assert a.started == [0, 0] and outcome.finished == [(outcome.finished[0][0], (0, True))]
    assert len(outcome.losses) == 1 and clock.now >= 7.0


def test_an_item_lost_too_often_counts_as_failed_and_the_pool_goes_on():
    clock = Clock()
    killer = SimulatedWorker("a", clock, dies_at=0.5, back_at=1.0)
    queue = items((10.0, True), (1.0, True))
    p = pool([killer], clock, needed=1, max_losses=1)

    def die_again(outcome, running, queued) -> None:  # the worker dies each time it holds rank 0
        if killer.jobs and killer.jobs[-1].item.rank == 0 and not killer.dead and clock.now >= killer.back_at:
            killer.dies_at, killer.back_at = clock.now + 0.5, clock.now + 1.0

    outcome = p.run(queue, on_progress=die_again)
    assert [loss.item.rank for loss in outcome.losses] == [0, 0]
    assert [result for _, result in outcome.finished] == [(1, True)]


def test_workers_that_all_vanished_end_the_pool_with_their_names():
    clock = Clock()
    a, b = SimulatedWorker("a", clock, dies_at=1.0), SimulatedWorker("b", clock, dies_at=1.0)
    with pytest.raises(WorkersLost, match="lost: a, b") as excinfo:
        pool([a, b], clock, lost_after=30.0).run(items((5.0, True), (5.0, True), (5.0, True)))
    assert excinfo.value.names == ["a", "b"] and 31.0 < clock.now < 32.0


def test_a_busy_worker_is_asked_again_after_a_pause():
    clock = Clock()
    a = SimulatedWorker("a", clock, refuses=3)
    outcome = pool([a], clock, refusal_pause=1.0).run(items((1.0, True)))
    assert a.started == [0] and outcome.finished[0][1] == (0, True)
    assert 3.0 <= clock.now < 4.5  # three refusals, a pause after each, then the 1 s job


def test_a_worker_that_joins_while_the_pool_runs_takes_the_next_item():
    clock = Clock()
    a, b = SimulatedWorker("a", clock), SimulatedWorker("b", clock)

    def found() -> list[SimulatedWorker]:  # b's server shows up on the graph at t = 2 s
        return [a, b] if clock.now >= 2.0 else [a]

    queue = items((10.0, False), (1.0, False), (1.0, True))
    outcome = pool(found, clock, needed=1).run(queue)
    assert a.started == [0] and b.started == [1, 2]
    assert outcome.workers_of[id(queue[2])] == "b"
    assert outcome.seconds_of[id(queue[1])] == pytest.approx(1.0, abs=0.1)


def test_a_worker_that_leaves_the_graph_loses_its_item_to_another():
    clock = Clock()
    a, b = SimulatedWorker("a", clock, dies_at=1.0), SimulatedWorker("b", clock)

    def found() -> list[SimulatedWorker]:  # a's host drops off the graph: it is no longer listed at all
        return [b] if a.dead else [a, b]

    outcome = pool(found, clock, needed=2).run(items((5.0, True), (2.0, True)))
    assert [loss.worker for loss in outcome.losses] == ["a"]
    assert b.started == [1, 0] and sorted(result for _, result in outcome.finished) == [(0, True), (1, True)]


def test_a_pool_that_never_finds_a_worker_says_so():
    clock = Clock()
    with pytest.raises(WorkersLost, match="none was ever found") as excinfo:
        pool(list, clock, lost_after=5.0).run(items((1.0, True)))
    assert excinfo.value.names == [] and 5.0 < clock.now < 6.0


def test_should_stop_cancels_every_running_job():
    clock = Clock()
    a, b = SimulatedWorker("a", clock), SimulatedWorker("b", clock)
    with pytest.raises(PoolCanceled):
        pool([a, b], clock).run(items((10.0, True), (10.0, True)), should_stop=lambda: clock.now > 2.0)
    assert all(job.canceled for job in a.jobs + b.jobs)
