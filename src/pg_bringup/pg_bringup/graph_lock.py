"""One graph of ours per ROS domain on this machine: an exclusive lock held by whoever runs it.

Two graphs on one domain would both answer ``/design_gripper`` under the same node names, and a client
would talk to either. ``./pg design`` (its own graph, for one design) and ``./pg serve`` (a graph that stays
up) take this lock before starting nodes; a second ``./pg design`` that finds it taken waits for the
private graph to end, or uses the served one. The lock is an ``flock`` on a file in the temporary folder,
so the kernel releases it when its holder dies, however it dies; the file says who holds it, for messages.
"""

from __future__ import annotations

import fcntl
import json
import os
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

PRIVATE = "design"  # a graph started for one design and stopped after it
SERVED = "serve"  # a graph that stays up for any client


@dataclass(frozen=True)
class Holder:
    """Who holds the lock: process id, role (``PRIVATE`` or ``SERVED``) and command line."""

    pid: int
    role: str
    command: str

    def describe(self) -> str:
        what = "./pg serve" if self.role == SERVED else "./pg design"
        return f"{what} (pid {self.pid})"


def domain_id() -> int:
    return int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)


def lock_path(domain: int | None = None) -> Path:
    """The lock file of ``domain`` (default: this process's ROS_DOMAIN_ID)."""
    domain = domain_id() if domain is None else domain
    return Path(tempfile.gettempdir()) / f"passive-gripper-graph-{os.getuid()}-domain-{domain}.lock"


class GraphLock:
    """The claim on running the graph of one domain; ``acquire`` does not block."""

    def __init__(self, role: str, domain: int | None = None) -> None:
        self.role = role
        self.path = lock_path(domain)
        self._file = None

    def acquire(self) -> bool:
        """Take the lock; False when another process holds it (see :meth:`holder`)."""
        handle = open(self.path, "a+")  # noqa: SIM115  (kept open as long as the lock is held)
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            return False
        handle.truncate(0)
        json.dump({"pid": os.getpid(), "role": self.role, "command": " ".join(sys.argv)}, handle)
        handle.flush()
        self._file = handle
        return True

    def release(self) -> None:
        if self._file is not None:
            self._file.truncate(0)
            fcntl.flock(self._file, fcntl.LOCK_UN)
            self._file.close()
            self._file = None

    @property
    def held(self) -> bool:
        return self._file is not None

    def holder(self) -> Holder | None:
        """Who holds the lock now, or None when nobody does (or the holder has not written itself yet)."""
        try:
            data = json.loads(self.path.read_text() or "null")
        except (OSError, ValueError):
            return None
        if not isinstance(data, dict):
            return None
        return Holder(int(data.get("pid", 0)), str(data.get("role", "")), str(data.get("command", "")))

    def __enter__(self) -> GraphLock:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()
