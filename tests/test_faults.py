"""Faults during a design: a stage's node SIGKILLed while it serves the run. The supervisor restarts it; the
orchestrator notices (the node's /rosout endpoint is new or gone), hands a lost trajectory candidate to
another worker and redoes a lost grasp or topology request once; the design then ends as it would have. A
driver killed during the pick ends the run with NODE_LOST."""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import pytest
import rosproc
from records import minimal_record

from pg_core.record import read_record, write_record

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]
MESH = ROOT / "bench/objects/pallet.stl"
# No physics stage (sim.trials=0): it is not what these test, and tests/test_design_e2e.py runs it.
FASTER = [
    "--set",
    "topopt.voxel=0.004",
    "--set",
    "topopt.iterations=12",
    "--set",
    "traj.max_time=90.0",
    "--set",
    "sim.trials=0",
]


@pytest.fixture(autouse=True)
def domain():
    rosproc.isolate_domain()


class Design:
    """``./pg design --quick`` on the pallet, its stderr in a file the test reads while it runs."""

    def __init__(self, out: Path, *extra: str) -> None:
        self.out = out
        self.stderr_path = out.parent / f"{out.name}.stderr"
        with open(self.stderr_path, "w") as stderr:
            self.proc = subprocess.Popen(
                [str(ROOT / "pg"), "design", str(MESH), "--quick", "--out", str(out), *FASTER, *extra],
                stdout=subprocess.DEVNULL,
                stderr=stderr,
                env=dict(os.environ),
            )

    def log(self, node: str) -> str:
        path = self.out.parent / f"{self.out.name}.logs" / f"{node}.log"
        return path.read_text() if path.is_file() else ""

    def wait_for(self, text: str, timeout: float, where: str = "") -> None:
        deadline = time.monotonic() + timeout
        while text not in (self.log(where) if where else self.stderr_path.read_text()):
            assert self.proc.poll() is None, f"exited with {self.proc.returncode}:\n{self.stderr_path.read_text()}"
            assert time.monotonic() < deadline, f"no '{text}' within {timeout} s"
            time.sleep(0.1)

    def kill_node(self, marker: str) -> int:
        """SIGKILL the CLI's child whose command line holds ``marker``; its pid."""
        for pid in rosproc.children(self.proc.pid):
            if marker in rosproc.command_line(pid):
                os.kill(pid, signal.SIGKILL)
                return pid
        raise AssertionError(f"no node process with '{marker}'")

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout=40)
            except subprocess.TimeoutExpired:
                self.proc.kill()


@pytest.fixture
def designs():
    started: list[Design] = []
    yield started
    for design in started:
        design.stop()


SLOWER_CANDIDATES = ["--set", "grasp.min_stable=2000", "--set", "grasp.max_draws=2000000"]  # ~10 s, to be hit


def test_stage_nodes_killed_mid_design_do_not_end_it_and_a_killed_driver_does(tmp_path, designs):
    """One design, five faults: pg_grasp during the candidates, /traj_0 and the recorder during the
    trajectory stage, pg_topopt during topology are redone, and the design is made; the driver killed
    during the pick then ends the run with NODE_LOST (nothing can redo half a pick)."""
    design = Design(tmp_path / "pallet", "--execute", "--set", "traj.successes=2", *SLOWER_CANDIDATES)
    designs.append(design)
    design.wait_for("request received", timeout=240, where="pg_grasp")  # the CLI may miss the first feedback
    time.sleep(1.0)
    design.kill_node("grasp_node")
    design.wait_for("asking for candidates once more", timeout=60, where="orchestrator")
    design.wait_for("[trajectory]", timeout=240)  # both workers hold a candidate from the first look on
    design.kill_node("__ns:=/traj_0")
    design.kill_node("recorder_node")
    design.wait_for("[topology]", timeout=400)
    time.sleep(1.0)
    design.kill_node("topopt_node")
    design.wait_for("[execution]", timeout=400)
    design.kill_node("driver_node")
    assert design.proc.wait(timeout=600) == 1, design.stderr_path.read_text()[-3000:]
    record = read_record(tmp_path / "pallet")
    assert record["error"]["name"] == "NODE_LOST" and "during the pick" in record["error"]["message"]
    assert record["error"]["stage"] == "execution"
    assert record["gripper"]["mass_g"] > 0 and all(c["passed"] for c in record["verification"].values())
    assert record["counts"]["trajectory_jobs_lost"] >= 1
    assert record["counts"]["topology_tried"] == 2  # the lost run and the one redone
    orchestrator = design.log("orchestrator")
    assert "/pg_grasp died or was restarted while it held the request: asking for candidates once more" in orchestrator
    assert "/traj_0/pg_traj was lost while on rank" in orchestrator
    assert "/pg_topopt died or was restarted while it held the request: running topology once more" in orchestrator
    # The recorder came back in a new file; the killed one's unfinished file is readable.
    assert "run.mcap" in record["files"]
    logs = tmp_path / "pallet.logs"
    unfinished = [part for part in logs.glob("session_*.mcap.part") if "_restart" not in part.name]
    assert len(unfinished) == 1, sorted(path.name for path in logs.iterdir())
    assert list(logs.glob("session_*_restart1*"))
    replay = subprocess.run(
        [str(ROOT / "pg"), "replay", str(unfinished[0])], capture_output=True, text=True, timeout=120
    )
    assert replay.returncode == 0 and "is unfinished" in replay.stdout, replay.stderr
    assert "/design_gripper/_action/feedback" in replay.stdout  # what the killed recorder had of the run


def test_a_killed_orchestrator_ends_the_cli_and_keeps_the_earlier_record(tmp_path, designs):
    out = tmp_path / "pallet"
    write_record(out, minimal_record(), {"a.txt": b"the earlier design"})
    design = Design(out)
    designs.append(design)
    design.wait_for("[trajectory]", timeout=240)
    design.kill_node("orchestrator_node")
    killed = time.monotonic()
    assert design.proc.wait(timeout=60) == 1
    assert time.monotonic() - killed < 15
    assert "the orchestrator died (or was restarted) during the design" in design.stderr_path.read_text()
    assert (out / "a.txt").read_bytes() == b"the earlier design" and read_record(out)["success"] is False
