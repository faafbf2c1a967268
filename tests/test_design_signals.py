"""Signals and neighbours of ``./pg design``: SIGTERM and SIGHUP end the design, write its record and stop
every node; a SIGKILLed CLI leaves no node behind; a second design on the same ROS domain waits for the
first one's graph instead of starting a second graph beside it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import rosproc

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]
MESH = ROOT / "bench/objects/pallet.stl"


@pytest.fixture(autouse=True)
def domain():
    rosproc.isolate_domain()


@pytest.fixture
def designs():
    """The designs a test starts; those still running at its end get SIGTERM (then SIGKILL)."""
    started: list[Design] = []
    yield started
    for design in started:
        if design.proc.poll() is None:
            design.proc.send_signal(signal.SIGTERM)
    for design in started:
        try:
            design.proc.wait(timeout=40)
        except subprocess.TimeoutExpired:
            design.proc.kill()


class Design:
    """A ``./pg design`` process whose output goes to files the test reads while it runs."""

    def __init__(self, out: Path) -> None:
        self.out = out
        self.stderr_path = out.parent / f"{out.name}.stderr"
        with open(self.stderr_path, "w") as stderr:
            self.proc = subprocess.Popen(
                [str(ROOT / "pg"), "design", str(MESH), "--quick", "--out", str(out)],
                stdout=subprocess.DEVNULL,
                stderr=stderr,
                env=dict(os.environ),
            )

    @property
    def stderr(self) -> str:
        return self.stderr_path.read_text()

    def wait_for(self, text: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.stderr:
            assert self.proc.poll() is None, f"exited with {self.proc.returncode}:\n{self.stderr[-3000:]}"
            assert time.monotonic() < deadline, f"no '{text}' within {timeout} s:\n{self.stderr[-3000:]}"
            time.sleep(0.2)

    def python_pid(self) -> int:
        """The CLI's Python process (``./pg`` execs it, so it is the same process)."""
        return self.proc.pid

    def nodes(self) -> list[int]:
        """Pids of the node processes the CLI started (its direct children)."""
        return rosproc.children(self.python_pid())

    def end(self, timeout: float) -> tuple[int, float]:
        """Wait for the CLI; its exit code and how long it took."""
        start = time.monotonic()
        code = self.proc.wait(timeout=timeout)
        return code, time.monotonic() - start


def wait_gone(pids: list[int], timeout: float) -> list[int]:
    deadline = time.monotonic() + timeout
    while rosproc.alive(pids) and time.monotonic() < deadline:
        time.sleep(0.1)
    return rosproc.alive(pids)


def test_sigterm_and_a_queued_neighbour(tmp_path, designs):
    first = Design(tmp_path / "first")
    designs.append(first)
    first.wait_for("[trajectory]", timeout=240)
    nodes = first.nodes()
    assert len(nodes) >= 7, nodes
    second = Design(tmp_path / "second")
    designs.append(second)
    second.wait_for("queued until it ends", timeout=60)
    assert "starting the node graph" not in second.stderr and not second.nodes()
    second.proc.send_signal(signal.SIGHUP)  # its terminal closed while it waited
    code, _ = second.end(timeout=20)
    assert code == 129 and "stopped before the design started" in second.stderr
    assert not (tmp_path / "second").exists()

    first.proc.send_signal(signal.SIGTERM)
    code, seconds = first.end(timeout=60)
    assert code == 143, first.stderr[-3000:]
    assert "SIGTERM: cancelling every stage" in first.stderr and "Traceback" not in first.stderr
    assert wait_gone(nodes, timeout=5) == [], "node processes outlived the CLI"
    record = json.loads((tmp_path / "first" / "design.json").read_text())
    assert record["success"] is False and record["error"]["name"] == "CANCELED"
    assert seconds < 40


def test_a_killed_cli_leaves_no_node_behind(tmp_path, designs):
    design = Design(tmp_path / "killed")
    designs.append(design)
    design.wait_for("[candidates]", timeout=240)
    nodes = design.nodes()
    assert len(nodes) >= 7, nodes
    design.proc.send_signal(signal.SIGKILL)
    design.end(timeout=10)
    assert wait_gone(nodes, timeout=15) == [], "node processes outlived a SIGKILLed CLI"
