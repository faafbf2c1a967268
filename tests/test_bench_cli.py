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


def test_the_physics_columns_and_the_papers_table_2(tmp_path):
    """Every evaluation-set object whose note names a Table 2 experiment gets the paper's pickups and angles
    beside the simulated ones; the record's physics block fills pickups, CW, CCW and tilt."""
    manifest = bench_cli.objects_module().load_manifest()["objects"]
    named = {e["name"]: bench_cli.paper_experiment(e) for e in manifest}
    assert named["front_key"] == "10/10, 170, -162, 68" and named["bunny"] == "10/10, 60, -194, 145"
    assert sum(bool(text) for text in named.values()) >= 7
    assert bench_cli.paper_experiment({"note": "D: mug, handle"}) == ""
    record = tmp_path / "design.json"
    physics = {"pickups": 9, "trials_run": 10, "roll_cw_deg": 360.0, "roll_ccw_deg": -35.5, "tilt_deg": 21.0}
    record.write_text(json.dumps({"success": True, "timing": {"physics_s": 7.5}, "physics": physics}))
    found = bench_cli.figures(record)
    assert (found["pickups"], found["cw_deg"], found["ccw_deg"], found["tilt_deg"]) == ("9/10", 360.0, -35.5, 21.0)
    assert found["physics_s"] == 7.5
    row = {"object": "front_key", **found, "paper_pickups_cw_ccw_tilt": named["front_key"]}
    text = bench_cli.write_tables([row], tmp_path)
    assert "| 9/10 | 360 | -35.5 | 21 | 10/10, 170, -162, 68 |" in text


def test_set_reaches_every_goal_and_its_children_and_is_stated(tmp_path):
    """``--set`` goes over the entry's own settings in each goal, travels to the ``--jobs`` children and is
    written under the tables; a bad one is refused before anything runs."""
    args = bench_cli.parse(["--set", "sim.trials=0", "--set", "grasp.mu=0.4", "--quick", "--out", str(tmp_path)])
    entry = next(e for e in bench_cli.objects_module().load_manifest()["objects"] if e.get("params"))
    goal = bench_cli.goal_for(entry, args)
    sent = {item.name: item for item in goal.parameters.overrides}
    assert set(entry["params"]) | {"sim.trials", "grasp.mu"} == set(sent)
    child = bench_cli.child_command(entry, args, tmp_path / "row.json")
    assert child[-5:] == ["--set", "sim.trials=0", "--set", "grasp.mu=0.4", "--quick"]
    text = bench_cli.write_tables([{"object": "a", "success": True}], tmp_path, bench_cli.run_settings(args))
    assert text.endswith("settings: --quick --set sim.trials=0 --set grasp.mu=0.4\n")
    assert json.loads((tmp_path / "bench.json").read_text())["settings"][1] == "--set sim.trials=0"
    refused = pg_bench("--set", "sim.trials=-1", "--only", "pallet")
    assert refused.returncode == 2 and "sim.trials" in refused.stderr


def test_the_topology_columns_show_what_its_cost_grows_with(tmp_path):
    record = tmp_path / "design.json"
    topology = {"grid": [122, 71, 97], "active_voxels": 301234, "iterations": 50, "solves": 50, "solve_s": 170.0}
    record.write_text(json.dumps({"success": True, "timing": {"topology_s": 449.0}, "topology": topology}))
    found = bench_cli.figures(record)
    assert (found["grid"], found["active_voxels"], found["solves"]) == ("122×71×97", 301234, 50)
    text = bench_cli.write_tables([{"object": "bowl", **found}], tmp_path)
    assert "| 449 | 122×71×97 | 301234 | 50 |" in text
    record.write_text(json.dumps({"success": False, "error": {"name": "NO_TRAJECTORY", "message": "none"}}))
    assert bench_cli.figures(record)["grid"] is None
