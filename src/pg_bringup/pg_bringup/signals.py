"""Stop signals of the long-running commands: SIGINT (Ctrl-C), SIGTERM (systemd, CI runners, timeout(1))
and SIGHUP (a closed terminal) all mean "stop cleanly": each raises :class:`Interrupted` in the main thread,
so that one ``except KeyboardInterrupt`` path cancels the work and stops the graph."""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator


class Interrupted(KeyboardInterrupt):
    """SIGINT, SIGTERM or SIGHUP reached the process; handled like Ctrl-C, exit code 128 + the signal."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
        self.name = signal.Signals(signum).name
        self.exit_code = 128 + signum


STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _raise_interrupted(signum: int, frame: object) -> None:
    raise Interrupted(signum)


@contextlib.contextmanager
def stop_signals() -> Iterator[None]:
    """Within the block, each stop signal raises :class:`Interrupted`; the previous handlers come back after."""
    previous = {sig: signal.signal(sig, _raise_interrupted) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


@contextlib.contextmanager
def ignored_signals() -> Iterator[None]:
    """Within the block stop signals are ignored: for a shutdown that a second signal must not cut short."""
    previous = {sig: signal.signal(sig, signal.SIG_IGN) for sig in STOP_SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
