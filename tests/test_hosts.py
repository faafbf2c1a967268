"""Trajectory workers and a topology server on other hosts, the hosts being network namespaces on one bridge
(tests/netns.py): a design whose only workers are remote succeeds; a host that starts its workers mid-design
takes candidates, and its topology server designs the gripper; a host that drops off the network mid-design
loses its candidate to another host, which finishes it; a host on another ROS domain is never used. DDS runs
over UDP only with a short lease (tests/data/fastdds_netns.xml), so every message crosses the veth "network"
and a vanished host leaves the graph within seconds."""

from __future__ import annotations

import os
import time
from pathlib import Path

import netns
import pytest
import rosproc
import trimesh

from pg_core.record import read_record

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]
PG = str(ROOT / "pg")
PROFILE = ROOT / "tests" / "data" / "fastdds_netns.xml"
FASTER = ["--set", "topopt.voxel=0.004", "--set", "topopt.iterations=12", "--set", "sim.trials=0"]
WHY_NOT = netns.unavailable()


def wait_for(path: Path, text: str, timeout: float, proc=None) -> None:
    deadline = time.monotonic() + timeout
    while not (path.is_file() and text in path.read_text(errors="replace")):
        assert proc is None or proc.poll() is None, f"ended with {proc.returncode}:\n{path.read_text()[-3000:]}"
        assert time.monotonic() < deadline, f"no '{text}' in {path} within {timeout} s:\n{path.read_text()[-3000:]}"
        time.sleep(0.2)


def worker(hosts: netns.Hosts, host: str, tmp: Path, env: dict[str, str], *extra: str):
    command = [PG, "worker", "--traj", "1", *extra, "--network", "subnet", "--quiet"]
    return hosts.start(host, [*command, "--logs", str(tmp / f"{host}.logs")], tmp / f"{host}.out", env)


def traj_log(tmp: Path, host: str) -> Path:
    return tmp / f"{host}.logs" / f"traj_{host}_0_pg_traj.log"


@pytest.mark.skipif(bool(WHY_NOT), reason=f"network namespaces cannot be made here: {WHY_NOT}")
@pytest.mark.timeout(900)
def test_workers_on_other_hosts_serve_join_and_leave_a_design(tmp_path):
    domain = rosproc.isolate_domain()
    env = {**os.environ, "FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE), "PYTHONUNBUFFERED": "1"}
    elsewhere = {**env, "ROS_DOMAIN_ID": str(domain + 1 if domain < 232 else domain - 1)}
    out = tmp_path / "pallet"
    with netns.Hosts(["cell", "hostb", "hostc", "hostd"]) as hosts:
        first = worker(hosts, "hostb", tmp_path, env)
        foreign = worker(hosts, "hostc", tmp_path, elsewhere)  # the same subnet, another ROS domain
        wait_for(tmp_path / "hostb.out", "pg worker: ready", 180, first)
        wait_for(tmp_path / "hostc.out", "pg worker: ready", 180, foreign)
        command = [PG, "design", str(ROOT / "bench/objects/pallet.stl"), "--quick", "--workers", "0", "--no-topopt"]
        command += ["--network", "subnet", "--out", str(out), "--set", "traj.successes=8", *FASTER]
        design = hosts.start("cell", command, tmp_path / "design.out", env)
        wait_for(traj_log(tmp_path, "hostb"), " evaluations, ", 240, design)  # hostb finished a candidate
        worker(hosts, "hostd", tmp_path, env, "--topopt", "1")  # joins while the trajectory stage runs
        wait_for(traj_log(tmp_path, "hostd"), "received", 180, design)
        hosts.unplug("hostb")  # drops off the network holding a candidate
        assert design.wait(timeout=600) == 0, (tmp_path / "design.out").read_text()[-4000:]
        assert first.poll() is None  # unplugged, not dead: the loss was seen over the network

    record = read_record(out)
    assert record["success"] is True
    jobs = record["trajectory_jobs"]
    done = [job for job in jobs if not job.get("lost")]
    lost = [job for job in jobs if job.get("lost")]
    assert {job["host"] for job in done} == {"hostb", "hostd"}, jobs
    assert {job["worker"] for job in done} == {"/traj_hostb_0/pg_traj", "/traj_hostd_0/pg_traj"}
    assert all(job["seconds"] > 0 for job in done)
    # The candidate hostb held when it vanished was handed to hostd and finished there: no rank was lost.
    assert [job["worker"] for job in lost] == ["/traj_hostb_0/pg_traj"], jobs
    assert any(job["rank"] == lost[0]["rank"] and job["host"] == "hostd" for job in done), jobs
    assert record["counts"]["trajectory_jobs_lost"] == 1
    assert "received" not in traj_log(tmp_path, "hostc").read_text()  # another domain: never seen, never asked
    # The topology ran on hostd (the design's host has no server): its files came back and are in the record.
    assert "done:" in (tmp_path / "hostd.logs" / "topopt_hostd_0_pg_topopt.log").read_text()
    assert record["gripper"]["mass_g"] > 0 and trimesh.load(out / "gripper.stl").is_watertight
    assert (out / "gripper_pads.stl").stat().st_size > 0 and (out / "gripper.3mf").stat().st_size > 0
