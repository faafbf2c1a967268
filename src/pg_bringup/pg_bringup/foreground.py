"""A supervised group of nodes in the foreground (``./pg serve``, ``./pg worker``): started, held until a stop
signal or a node that died for good, and stopped whatever happens. No rclpy here."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable
from pathlib import Path

from pg_bringup.graph import NodeSpec
from pg_bringup.signals import Interrupted, ignored_signals, stop_signals
from pg_bringup.supervisor import Supervisor, SupervisorError

POLL = 0.5  # s between looks for a node that died for good


def run_in_foreground(
    prog: str, what: str, start: Callable[[list[Supervisor]], int | None], release: Callable[[], None] = lambda: None
) -> int:
    """``start(started)`` starts the supervisors (each put into ``started`` before its first process, so that a
    signal during the start-up still stops it) and returns None once they serve, or an exit code to end with.
    Then this waits. Exit codes: 0 stopped by SIGINT/SIGTERM/SIGHUP, 1 a node died for good, 4 a node could not
    be started, or ``start``'s own. ``release()`` runs last, after every node stopped."""
    started: list[Supervisor] = []
    try:
        with stop_signals():
            code = start(started)
            if code is not None:
                return code
            while not any(supervisor.failure for supervisor in started):
                time.sleep(POLL)
            failure = next(supervisor.failure for supervisor in started if supervisor.failure)
            print(f"{prog}: {failure}: stopping {what}", file=sys.stderr)
            return 1
    except Interrupted as exc:
        print(f"{prog}: {exc.name}: stopping {what}", file=sys.stderr, flush=True)
        return 0
    except SupervisorError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 4
    finally:
        with ignored_signals():
            for supervisor in started:
                supervisor.stop()
            release()


def start_supervised(
    started: list[Supervisor],
    nodes: list[NodeSpec],
    params_file: Path,
    logs: Path,
    quiet: bool,
    extra_args: dict[str, list[str]],
) -> Supervisor:
    """Start ``nodes`` under a supervisor put into ``started`` first; their logs in ``logs``, echoed on stderr
    unless ``quiet``."""
    supervisor = Supervisor(nodes, params_file, log_dir=logs, echo=None if quiet else sys.stderr, extra_args=extra_args)
    started.append(supervisor)
    supervisor.start()
    return supervisor
