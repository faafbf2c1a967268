"""``./pg bench`` without running the pipeline: the experiment list, a bad ``--only``, the table's medians
and success count, and the default number of parallel experiments."""

from __future__ import annotations

import json
import subprocess
import sys

from pg_bringup import bench_cli


def pg_bench(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pg_bringup.cli", "bench", *args], capture_output=True, text=True, timeout=60
    )


def test_list_prints_the_manifest_names():
    names = [e["name"] for e in bench_cli.objects_module().load_manifest()["objects"]]
    done = pg_bench("--list")
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == names
    assert len(names) == len(set(names)) >= 10


def test_an_unknown_experiment_is_refused_by_name():
    done = pg_bench("--only", "pallet,no_such_thing")
    assert done.returncode == 2
    assert "no_such_thing" in done.stderr and "pallet" not in done.stderr


def test_the_table_gives_medians_and_the_success_rate(tmp_path):
    rows = [
        {"object": "a", "faces": 12, "tried": 1, "trajectory_s": 30.0, "total_s": 100.0, "success": True},
        {"object": "b", "faces": 40, "tried": 3, "trajectory_s": 90.0, "total_s": 300.0, "success": False,
         "error": "NO_TRAJECTORY: none"},
        {"object": "c", "faces": 20, "tried": 2, "trajectory_s": 60.0, "total_s": 200.0, "success": True},
    ]  # fmt: skip
    text = bench_cli.write_tables(rows, tmp_path)
    saved = json.loads((tmp_path / "bench.json").read_text())
    assert saved["median"]["total_s"] == 200.0 and saved["median"]["faces"] == 20
    assert "| success | 2/3 |" in text
    # The median row: each figure under its own column (the success rate under "success", mass its median).
    rows[0]["mass_g"], rows[2]["mass_g"] = 100.0, 300.0
    median_row = next(line for line in bench_cli.write_tables(rows, tmp_path).splitlines() if "**median**" in line)
    cells = [c.strip() for c in median_row.strip("|").split("|")]
    columns = bench_cli.COLUMNS
    assert len(cells) == len(columns) and cells[columns.index("success")] == "2/3"
    assert cells[columns.index("mass_g")] == "200" and cells[columns.index("total_s")] == "200"
    assert "| trajectory, s per candidate | 30 |" in text  # median 60 s over a median of 2 tried
    assert (tmp_path / "bench.csv").read_text().count("\n") == 4


def test_parallel_experiments_follow_the_core_count(monkeypatch):
    monkeypatch.setattr(bench_cli.os, "cpu_count", lambda: 2)
    assert bench_cli.default_jobs(2) == 1
    monkeypatch.setattr(bench_cli.os, "cpu_count", lambda: 16)
    assert bench_cli.default_jobs(2) == 5
    assert bench_cli.parse(["--jobs", "3"]).jobs == 3
