"""Hand items (ranked grasp candidates) to idle workers until enough have succeeded: the trajectory stage's
scheduler, free of ROS so that its rules are tested directly.

A worker is anything that can start a job on an item (a pg_traj action server, behind an adapter in the
orchestrator); a job ends with a result, or is lost (its server died or was replaced mid-goal). Rules:

- the workers are a list, or a function giving the workers there are now (servers found on the graph at
  run time: one that joins mid-run takes the next item, one that leaves stops being asked);
- items go out in the order given (best ranked first), each to the first idle, available worker; a worker
  that refused an item (busy, e.g. with another orchestrator's goal) is not asked again for
  ``refusal_pause`` seconds;
- the pool stops once ``needed`` results succeeded, once the items run out, or once ``stage_time`` seconds
  passed with at least one success; jobs still running are then cancelled;
- every finished result is kept, failures included (their reasons explain a stage that found nothing);
- the item of a lost job (its worker died, left or gave no answer in time: the job decides) goes back to the
  front of the queue, for another worker or the restarted one, up
  to ``max_losses`` times per item (a candidate that kills every worker it touches is not retried forever);
- when no worker has been available for ``lost_after`` seconds while items wait, :class:`WorkersLost` says
  which workers are gone.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol


class Job(Protocol):
    def done(self) -> bool:
        """The job has its result."""

    def result(self) -> Any:
        """The result (only once :meth:`done`)."""

    def lost(self) -> bool:
        """The worker running the job is gone or was replaced: the result will never come."""

    def cancel(self) -> None:
        """Ask the worker to stop (no wait)."""


class Worker(Protocol):
    name: str

    def available(self) -> bool:
        """The worker's server is on the graph now."""

    def start(self, item: Any) -> Job | None:
        """Start a job on ``item``; None when the worker refused it (busy)."""


class WorkersLost(RuntimeError):  # noqa: N818  (an outcome, named as the others in this module)
    """No worker is left to run the items that wait."""

    def __init__(self, names: Sequence[str], waited: float, what: str = "trajectory worker") -> None:
        if names:
            message = f"no {what} available for {waited:.0f} s (lost: {', '.join(names)})"
        else:
            message = f"no {what} on the graph for {waited:.0f} s (none was ever found)"
        super().__init__(message)
        self.names = list(names)


class PoolCanceled(RuntimeError):  # noqa: N818
    """``should_stop`` turned true; every running job was cancelled."""


@dataclass
class Loss:
    """A job that never finished: its item, the worker that lost it and why (the job's ``lost_because``)."""

    item: Any
    worker: str
    reason: str = ""


@dataclass
class PoolOutcome:
    finished: list[tuple[Any, Any]] = field(default_factory=list)  # (item, result), in finishing order
    losses: list[Loss] = field(default_factory=list)
    stopped_by_time: bool = False
    workers_of: dict[int, str] = field(default_factory=dict)  # id(item) → name of the worker that finished it
    seconds_of: dict[int, float] = field(default_factory=dict)  # id(item) → s from its start to its result

    def successes(self, succeeded: Callable[[Any], bool]) -> list[tuple[Any, Any]]:
        return [(item, result) for item, result in self.finished if succeeded(result)]


@dataclass
class WorkerPool:
    workers: Sequence[Worker] | Callable[[], Sequence[Worker]]
    succeeded: Callable[[Any], bool]  # result → success
    needed: int = 1
    stage_time: float = 0.0  # s; 0: no limit
    max_losses: int = 2  # times one item may be lost before it counts as failed for good
    lost_after: float = 30.0  # s without any available worker before giving up
    refusal_pause: float = 1.0  # s before a worker that refused an item is asked again
    what: str = "trajectory worker"  # what a worker is, for WorkersLost's message
    poll: float = 0.05  # s between looks at the jobs
    clock: Callable[[], float] = time.monotonic
    sleep: Callable[[float], None] = time.sleep

    def run(
        self,
        items: Sequence[Any],
        should_stop: Callable[[], bool] = lambda: False,
        on_progress: Callable[[PoolOutcome, int, int], None] | None = None,
    ) -> PoolOutcome:
        """Run ``items``; ``on_progress(outcome, running, queued)`` is called on every look."""
        outcome = PoolOutcome()
        queue = list(items)
        losses: dict[int, int] = {}
        running: dict[str, tuple[Any, Job, float]] = {}  # worker name → item, job, start time
        refused_until: dict[str, float] = {}
        seen: dict[str, None] = {}  # every worker name met, in order: what WorkersLost lists
        start = self.clock()
        unavailable_since: float | None = None
        try:
            while True:
                self._collect(running, queue, losses, outcome)
                if not (queue or running):
                    break
                wins = len(outcome.successes(self.succeeded))
                if wins >= self.needed:
                    break
                if 0 < self.stage_time < self.clock() - start and wins:
                    outcome.stopped_by_time = True
                    break
                if should_stop():
                    raise PoolCanceled()
                workers = self.workers() if callable(self.workers) else self.workers
                seen.update(dict.fromkeys(worker.name for worker in workers))
                now = self.clock()
                idle = [
                    worker
                    for worker in workers
                    if worker.name not in running and refused_until.get(worker.name, 0.0) <= now and worker.available()
                ]
                if queue and not idle and not running:
                    unavailable_since = unavailable_since if unavailable_since is not None else now
                    if now - unavailable_since > self.lost_after:
                        raise WorkersLost(list(seen), now - unavailable_since, self.what)
                else:
                    unavailable_since = None
                for worker in idle:
                    if not queue:
                        break
                    job = worker.start(queue[0])
                    if job is None:
                        refused_until[worker.name] = self.clock() + self.refusal_pause
                    else:
                        running[worker.name] = (queue.pop(0), job, self.clock())
                if on_progress is not None:
                    on_progress(outcome, len(running), len(queue))
                self.sleep(self.poll)
        finally:
            for _, job, _ in running.values():
                job.cancel()
        return outcome

    def _collect(
        self, running: dict[str, tuple[Any, Job, float]], queue: list, losses: dict[int, int], outcome: PoolOutcome
    ) -> None:
        """Move finished jobs to the outcome and put the items of lost ones back in front of the queue."""
        for name, (item, job, started) in list(running.items()):
            if job.done():
                outcome.finished.append((item, job.result()))
                outcome.workers_of[id(item)] = name
                outcome.seconds_of[id(item)] = self.clock() - started
                del running[name]
            elif job.lost():
                del running[name]
                outcome.losses.append(Loss(item, name, getattr(job, "lost_because", "")))
                losses[id(item)] = losses.get(id(item), 0) + 1
                if losses[id(item)] <= self.max_losses:
                    queue.insert(0, item)
