"""``./pg serve``: the graph stays up for clients (the example cell controller, ``./pg design``), refuses a
second graph on its domain, and stops every node on SIGTERM."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rosproc

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]
OBJECTS = ROOT / "bench" / "objects"


def pg(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "pg"), *args], capture_output=True, text=True, timeout=timeout)


def test_a_served_graph_answers_clients_and_stops_on_sigterm(tmp_path):
    rosproc.isolate_domain()
    records = tmp_path / "records"
    stdout, stderr = tmp_path / "serve.out", tmp_path / "serve.err"
    with open(stdout, "w") as out, open(stderr, "w") as err:
        serve = subprocess.Popen(
            [
                *(str(ROOT / "pg"), "serve", "--quiet", "--logs", str(tmp_path / "logs"), "--out-root", str(records)),
                *("--mesh-root", str(OBJECTS), "--allow-output", str(tmp_path)),
            ],
            stdout=out,
            stderr=err,
            env=dict(os.environ),
        )
    try:
        deadline = time.monotonic() + 180
        while "ready on ROS domain" not in stdout.read_text():
            assert serve.poll() is None, stderr.read_text()[-3000:]
            assert time.monotonic() < deadline, stderr.read_text()[-3000:]
            time.sleep(0.5)
        nodes = rosproc.children(serve.pid)
        assert len(nodes) == 8, nodes

        second = pg("serve", "--quiet")
        assert second.returncode == 4 and "already runs the graph" in second.stderr

        example = subprocess.run(
            [
                sys.executable,
                str(ROOT / "examples" / "cell_controller.py"),
                "--mesh",
                str(OBJECTS / "pallet.stl"),
                "--cancel-after",
                "8",
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert example.returncode == 1, example.stdout + example.stderr
        assert "candidates: " in example.stdout and "feedback: [candidates]" in example.stdout
        assert "design: cancelling" in example.stdout and "error=90" in example.stdout  # CANCELED
        assert (records / "inline" / "design.json").is_file()

        refused = pg("design", str(OBJECTS / "pallet.stl"), "--quick", "--out", "/tmp/pg-not-allowed-here")
        assert refused.returncode == 1 and "PATH_NOT_ALLOWED" in refused.stderr, refused.stderr[-2000:]
        assert "starting the node graph" not in refused.stderr  # the served graph answered
        assert rosproc.children(serve.pid) == nodes  # no node died or restarted

        serve.send_signal(signal.SIGTERM)
        assert serve.wait(timeout=40) == 0, stderr.read_text()[-3000:]
        assert "SIGTERM: stopping the graph" in stderr.read_text()
        time.sleep(1)
        assert not rosproc.alive(nodes)
    finally:
        if serve.poll() is None:
            serve.send_signal(signal.SIGTERM)
            try:
                serve.wait(timeout=40)
            except subprocess.TimeoutExpired:
                serve.kill()
