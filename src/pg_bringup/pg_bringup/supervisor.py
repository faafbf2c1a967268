"""Process supervisor for the node graph (what ``ros2 launch`` does on a full ROS install).

Starts each :class:`~pg_bringup.graph.NodeSpec` as its own process with ``--ros-args --params-file``,
prefixes its output lines with the node's label (and copies them to a log file), restarts a node that
dies (up to ``max_restarts`` times in a row, with a doubling delay; a node that ran for ``STABLE_AFTER``
seconds first counts from zero again) or fails the run with a message naming it, and shuts everything down
with SIGINT → SIGTERM → SIGKILL, then removes what Fast DDS left in /dev/shm. No rclpy here.
"""

from __future__ import annotations

import ctypes
import functools
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TextIO

from pg_bringup.graph import NodeSpec

PR_SET_PDEATHSIG = 1  # linux/prctl.h
_LIBC = ctypes.CDLL(None, use_errno=True)  # loaded before any fork: the child only calls into it


def _die_with_supervisor(supervisor_pid: int) -> None:
    """Run in the child before exec: SIGTERM it when the supervising thread's process dies, however it dies
    (even SIGKILL, which leaves no chance to stop the nodes), so that no node outlives its graph."""
    _LIBC.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != supervisor_pid:  # the supervisor died before prctl took effect
        os._exit(1)


STABLE_AFTER = 60.0  # s: a node that ran this long before it died gets its full count of restarts again
RESTART_DELAY = 0.5  # s before the first restart in a row; doubled for each further one (back-off)


class SupervisorError(RuntimeError):
    """A node could not be started or died for good."""


def executable_path(spec: NodeSpec) -> Path:
    """``install/<pkg>/lib/<pkg>/<executable>`` through the ament index."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        path = Path(get_package_prefix(spec.package)) / "lib" / spec.package / spec.executable
    except PackageNotFoundError as exc:
        raise SupervisorError(f"{spec.label}: package '{spec.package}' is not installed (run ./pg setup)") from exc
    if not path.is_file():
        raise SupervisorError(f"{spec.label}: {path} does not exist (run ./pg setup --rebuild)")
    return path


@dataclass
class Managed:
    spec: NodeSpec
    proc: subprocess.Popen | None = None
    restarts: int = 0  # restarts in a row (reset once the node has run for STABLE_AFTER)
    started_at: float = 0.0
    restart_at: float | None = None  # monotonic time of a pending restart
    threads: list[threading.Thread] = field(default_factory=list)


class Supervisor:
    """Run a list of nodes; use as a context manager (``with Supervisor(...) as sup: ...``)."""

    def __init__(
        self,
        nodes: list[NodeSpec],
        params_file: Path,
        log_dir: Path | None = None,
        echo: TextIO | None = sys.stderr,
        max_restarts: int = 2,
        on_failure: Callable[[str], None] | None = None,
        stop_timeout: float = 5.0,
        extra_args: dict[str, list[str]] | None = None,
    ) -> None:
        self.nodes = [Managed(spec) for spec in nodes]
        self.params_file = Path(params_file)
        self.log_dir = log_dir
        self.echo = echo
        self.max_restarts = max_restarts
        self.on_failure = on_failure
        self.stop_timeout = stop_timeout
        self.extra_args = extra_args or {}  # node label → more --ros-args (e.g. ["-p", "workers:=3"])
        self.failure: str | None = None
        self._stopping = threading.Event()
        self._lock = threading.Lock()
        self._logs: dict[str, TextIO] = {}
        self._monitor: threading.Thread | None = None

    # ------------------------------------------------------------ lifecycle
    def __enter__(self) -> Supervisor:
        self.start()
        return self

    def __exit__(self, *exc) -> None:
        self.stop()

    def start(self) -> None:
        if not self.params_file.is_file():
            raise SupervisorError(f"params file {self.params_file} does not exist")
        for m in self.nodes:
            executable_path(m.spec)  # fail before starting anything
        if self.log_dir:
            self.log_dir.mkdir(parents=True, exist_ok=True)
        for m in self.nodes:
            self._spawn(m)
        self._monitor = threading.Thread(target=self._watch, name="supervisor-watch", daemon=True)
        self._monitor.start()

    def stop(self) -> dict[str, int | None]:
        """Stop every node (SIGINT, then SIGTERM, then SIGKILL); return their exit codes."""
        self._stopping.set()
        procs = [m for m in self.nodes if m.proc is not None]
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            alive = [m for m in procs if m.proc.poll() is None]
            if not alive:
                break
            for m in alive:
                m.proc.send_signal(sig)
            deadline = time.monotonic() + self.stop_timeout
            while time.monotonic() < deadline and any(m.proc.poll() is None for m in alive):
                time.sleep(0.05)
        for m in procs:
            for t in m.threads:
                t.join(timeout=2)
        for f in self._logs.values():
            f.close()
        clean_shared_memory()
        return {m.spec.label: m.proc.returncode for m in procs}

    # ------------------------------------------------------------ state
    def running(self) -> dict[str, bool]:
        return {m.spec.label: m.proc is not None and m.proc.poll() is None for m in self.nodes}

    def pid(self, label: str) -> int:
        return next(m.proc.pid for m in self.nodes if m.spec.label == label and m.proc is not None)

    def peak_memory(self) -> dict[str, int]:
        """Peak resident memory (bytes, VmHWM) of each running node process."""
        out = {}
        for m in self.nodes:
            if m.proc is None or m.proc.poll() is not None:
                continue
            try:
                status = Path(f"/proc/{m.proc.pid}/status").read_text()
            except OSError:
                continue
            kb = next((int(line.split()[1]) for line in status.splitlines() if line.startswith("VmHWM:")), 0)
            out[m.spec.label] = kb * 1024
        return out

    def restarts(self, label: str) -> int:
        return next(m.restarts for m in self.nodes if m.spec.label == label)

    # ------------------------------------------------------------ internals
    def _spawn(self, m: Managed) -> None:
        cmd = [
            str(executable_path(m.spec)),
            *m.spec.ros_args(str(self.params_file)),
            *self.extra_args.get(m.spec.label, []),
        ]
        m.proc = subprocess.Popen(
            cmd,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            env={**os.environ, "PYTHONUNBUFFERED": "1", "RCUTILS_COLORIZED_OUTPUT": "0"},
            start_new_session=True,  # a Ctrl-C in the terminal reaches the supervisor only
            preexec_fn=functools.partial(_die_with_supervisor, os.getpid()),
        )
        m.started_at = time.monotonic()
        t = threading.Thread(target=self._pump, args=(m.spec.label, m.proc), daemon=True)
        t.start()
        m.threads.append(t)
        self._say(m.spec.label, f"started (pid {m.proc.pid})")

    def _pump(self, label: str, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            self._say(label, line.rstrip("\n"))

    def _say(self, label: str, text: str) -> None:
        with self._lock:
            if self.echo is not None:
                print(f"[{label}] {text}", file=self.echo, flush=True)
            if self.log_dir:
                if label not in self._logs:
                    self._logs[label] = open(self.log_dir / f"{label.replace('/', '_')}.log", "a")  # noqa: SIM115
                self._logs[label].write(text + "\n")
                self._logs[label].flush()

    def _watch(self) -> None:
        while not self._stopping.wait(0.2):
            for m in self.nodes:
                if m.proc is None or m.proc.poll() is None or self._stopping.is_set():
                    continue
                if m.restart_at is not None:
                    if time.monotonic() >= m.restart_at:
                        m.restart_at = None
                        self._spawn(m)
                    continue
                code = m.proc.returncode
                if time.monotonic() - m.started_at > STABLE_AFTER:
                    m.restarts = 0  # it ran well for a while: this is a new fault, not the same one again
                if m.spec.restart and m.restarts < self.max_restarts:
                    delay = RESTART_DELAY * 2**m.restarts
                    m.restarts += 1
                    m.restart_at = time.monotonic() + delay
                    self._say(
                        m.spec.label,
                        f"exited with code {code}; restart {m.restarts}/{self.max_restarts} in {delay:g} s",
                    )
                    continue
                self.failure = f"node '{m.spec.label}' exited with code {code}" + (
                    f" after {m.restarts} restarts" if m.restarts else ""
                )
                self._say(m.spec.label, self.failure)
                m.proc = None
                if self.on_failure:
                    self.on_failure(self.failure)


def clean_shared_memory() -> None:
    """Remove Fast DDS shared-memory segments and locks of processes that are gone (``fastdds shm clean``)."""
    tool = shutil.which("fastdds")
    if tool:
        subprocess.run([tool, "shm", "clean"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=30)
