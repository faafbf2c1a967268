"""Helpers for tests that cross real DDS: an isolated domain, node processes, a client node in a thread."""

from __future__ import annotations

import os
import random
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import rclpy
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node

ROOT = Path(__file__).resolve().parents[1]


_DOMAINS_USED: list[int] = []  # by this test process, oldest first
DOMAINS = range(100, 233)  # 232 is the last whose Fast DDS ports stay under 65536


def isolate_domain() -> int:
    """Pick a ROS domain for this test process (kept to localhost) and set it in the environment: one this
    process has not used yet (a node it made on a domain may live on until collected) and no other process
    uses (it would be seen by this test); the one used longest ago when every domain has been used."""
    draw = random.Random(os.getpid() ^ time.time_ns())
    fresh = [d for d in DOMAINS if d not in _DOMAINS_USED]
    candidates = draw.sample(fresh, len(fresh)) + list(_DOMAINS_USED)
    domain = next((d for d in candidates if not processes_on_domain(d)), candidates[0])
    if domain in _DOMAINS_USED:
        _DOMAINS_USED.remove(domain)
    _DOMAINS_USED.append(domain)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return domain


def processes_on_domain(domain: int | str) -> list[int]:
    """Running processes other than this one whose environment sets ``ROS_DOMAIN_ID`` to ``domain``."""
    wanted = f"ROS_DOMAIN_ID={domain}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        fields = _stat_fields(entry.name)
        try:
            if fields is not None and fields[0] != "Z" and wanted in (entry / "environ").read_bytes().split(b"\0"):
                found.append(int(entry.name))
        except OSError:
            continue
    return found


def start(cmd: list[str], log: Path) -> subprocess.Popen:
    """Start a node process (same environment, so the same domain); its output goes to ``log``."""
    out = open(log, "w")  # noqa: SIM115  (closed by stop())
    proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=dict(os.environ), text=True)
    proc._log = out  # type: ignore[attr-defined]
    proc._log_path = log  # type: ignore[attr-defined]
    return proc


def python_node(script: Path, log: Path, *args: str) -> subprocess.Popen:
    return start([sys.executable, str(script), *args], log)


def stop(proc: subprocess.Popen, timeout: float = 10.0) -> int:
    import signal

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            break
        proc.send_signal(sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            continue
    proc._log.close()  # type: ignore[attr-defined]
    return proc.returncode


def log_text(proc: subprocess.Popen) -> str:
    proc._log.flush()  # type: ignore[attr-defined]
    return Path(proc._log_path).read_text()  # type: ignore[attr-defined]


@contextmanager
def client_node(name: str = "test_client", threads: int = 1):
    """A node in its own context, spun by a SingleThreadedExecutor in a background thread.

    Not rclpy's MultiThreadedExecutor: measured here with one 125 Hz subscription that relays each message,
    it took a whole core and still delivered only 61 msg/s with gaps up to 0.46 s, while the single-threaded
    one keeps 125 msg/s at 12 % CPU with gaps under 12 ms. The tests wait on futures from their own thread,
    so no callback needs another to run beside it. ``threads`` > 1: a MultiThreadedExecutor, for a node whose
    callbacks wait (an action server's execute callback that waits for a cancel)."""
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node(f"{name}_{os.getpid()}", context=context)
    executor = (
        SingleThreadedExecutor(context=context)
        if threads == 1
        else MultiThreadedExecutor(num_threads=threads, context=context)
    )
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        yield node
    finally:
        executor.shutdown(timeout_sec=5.0)
        thread.join(timeout=5)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def wait_future(future, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while not future.done():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} did not complete within {timeout} s")
        time.sleep(0.005)
    return future.result()


def node_executable(package: str, name: str) -> Path:
    """A node's installed executable (``install/<pkg>/lib/<pkg>/<name>``)."""
    from ament_index_python.packages import get_package_prefix

    return Path(get_package_prefix(package)) / "lib" / package / name


def _stat_fields(pid: int | str) -> list[str] | None:
    """Fields of ``/proc/<pid>/stat`` after the command name (state first, parent pid second), or None."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def children(pid: int) -> list[int]:
    """Running (not zombie) processes whose parent is ``pid``."""
    found = []
    for entry in Path("/proc").iterdir():
        fields = _stat_fields(entry.name) if entry.name.isdigit() else None
        if fields is not None and int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(entry.name))
    return found


def alive(pids: list[int]) -> list[int]:
    """Those of ``pids`` that still run (zombies count as gone)."""
    return [pid for pid in pids if (fields := _stat_fields(pid)) is not None and fields[0] != "Z"]


def command_line(pid: int) -> str:
    """The command line of ``pid``, arguments joined by spaces ("" once it is gone)."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""
