"""Benchmark of trajectory workers on other hosts, the hosts being network namespaces on one bridge
(tests/netns.py; root only), DDS over UDP only (tests/data/fastdds_netns.xml), so that every message between
hosts crosses a veth link.

Sections:

- ``remote``: one design (``--quick`` on the pallet, ``traj.successes`` 3) with two local trajectory workers,
  against the same with one local worker and one on another host, ``--repeats`` times each, alternating: the
  stages' seconds (medians) and, per trajectory job, what the path to its worker costs (the orchestrator's
  seconds from goal to result minus the worker's own search seconds).
- ``scaling``: every candidate of the same design tried (``traj.successes`` set past their count), by N
  workers spread over ``ceil(N / 2)`` other hosts (``--workers 0`` on the design's host): candidates tried per
  minute of the trajectory stage, for N = 1, 2, 4, 8.

    sudo ./pg exec -- python bench/bench_hosts.py                  # both sections
    sudo ./pg exec -- python bench/bench_hosts.py --sections scaling --counts 1,2,4
"""

from __future__ import annotations

import argparse
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

import netns  # noqa: E402  (the tests' helper, found through the path above)

PG = str(ROOT / "pg")
PROFILE = ROOT / "tests" / "data" / "fastdds_netns.xml"
MESH = ROOT / "bench" / "objects" / "pallet.stl"
BUDGETS = ["--quick", "--set", "sim.trials=0", "--set", "topopt.voxel=0.004", "--set", "topopt.iterations=12"]


def wait_for(path: Path, text: str, timeout: float, proc) -> None:
    deadline = time.monotonic() + timeout
    while not (path.is_file() and text in path.read_text(errors="replace")):
        if proc.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"no '{text}' in {path}:\n{path.read_text()[-2000:] if path.is_file() else ''}")
        time.sleep(0.2)


def one_design(work: Path, local: int, remote: list[int], successes: int, env: dict[str, str]) -> dict:
    """A design on host "cell" with ``local`` workers of its own and ``remote[i]`` workers on host i: its
    record's timing, counts and trajectory jobs."""
    names = ["cell", *(f"host{index}" for index in range(len(remote)))]
    out = work / "design"
    with netns.Hosts(names) as hosts:
        procs = []
        for name, count in zip(names[1:], remote, strict=True):
            command = [PG, "worker", "--traj", str(count), "--network", "subnet", "--quiet"]
            command += ["--logs", str(work / f"{name}.logs")]
            procs.append((hosts.start(name, command, work / f"{name}.out", env), work / f"{name}.out"))
        for proc, log in procs:
            wait_for(log, "pg worker: ready", 300, proc)
        command = [PG, "design", str(MESH), "--workers", str(local), "--network", "subnet", "--out", str(out)]
        command += [*BUDGETS, "--set", f"traj.successes={successes}"]
        design = hosts.start("cell", command, work / "design.out", env)
        if design.wait(timeout=1800) != 0:
            raise RuntimeError((work / "design.out").read_text()[-3000:])
    record = json.loads((out / "design.json").read_text())
    return {"timing": record["timing"], "counts": record["counts"], "jobs": record["trajectory_jobs"]}


def remote_section(args: argparse.Namespace, env: dict[str, str]) -> None:
    rows: dict[str, list[dict]] = {"2 local": [], "1 local + 1 remote": []}
    for repeat in range(args.repeats):
        for label, local, remote in (("2 local", 2, []), ("1 local + 1 remote", 1, [1])):
            with tempfile.TemporaryDirectory(prefix="pg-bench-hosts-") as work:
                result = one_design(Path(work), local, remote, 3, env)
            rows[label].append(result)
            hosts = sorted({job["host"] for job in result["jobs"]})
            print(f"  {label} #{repeat}: {result['timing']['total_s']:.1f} s, hosts {hosts}", file=sys.stderr)
    print(f"\n## One design, 2 local workers against 1 local + 1 remote ({args.repeats} runs each, medians)\n")
    print("| workers | total s | candidates s | trajectory s | topology s | tried | remote jobs | path per job s |")
    print("|---|---|---|---|---|---|---|---|")
    medians = {}
    for label, results in rows.items():
        timing = [r["timing"] for r in results]

        def median(key: str, timing=timing) -> float:
            return statistics.median(t.get(key, 0.0) for t in timing)

        tried = statistics.median(r["counts"]["candidates_tried"] for r in results)
        jobs = [job for r in results for job in r["jobs"] if not job.get("lost")]
        remote_jobs = sum(job["host"] == "host0" for job in jobs) / len(results)
        overhead = {
            where: [
                job["seconds"] - job["worker_seconds"]
                for job in jobs
                if (job["host"] == "host0") == (where == "remote")
            ]
            for where in ("local", "remote")
        }
        shown = " / ".join(f"{statistics.median(v):.2f}" if v else "-" for v in overhead.values())
        medians[label] = median("total_s")
        print(
            f"| {label} | {median('total_s'):.1f} | {median('candidates_s'):.1f} | {median('trajectory_s'):.1f} | "
            f"{median('topology_s'):.1f} | {tried:g} | {remote_jobs:g} | {shown} |"
        )
    cost = medians["1 local + 1 remote"] / medians["2 local"] - 1.0
    print(f"\ntotal with the remote worker against two local ones: {cost * 100:+.1f} %")
    print("(path per job: goal to result at the orchestrator minus the worker's search, local / remote, median)")


def scaling_section(args: argparse.Namespace, env: dict[str, str]) -> None:
    print("\n## Candidates per minute against trajectory workers (all on other hosts, two per host)\n")
    print("| workers | hosts | candidates tried | trajectory s | candidates / min | jobs per host |")
    print("|---|---|---|---|---|---|")
    for count in args.counts:
        spread = [2] * (count // 2) + ([1] if count % 2 else [])
        with tempfile.TemporaryDirectory(prefix="pg-bench-hosts-") as work:
            result = one_design(Path(work), 0, spread, 1000, env)
        tried, seconds = result["counts"]["candidates_tried"], result["timing"]["trajectory_s"]
        per_host: dict[str, int] = {}
        for job in result["jobs"]:
            per_host[job["host"]] = per_host.get(job["host"], 0) + 1
        shown = ", ".join(f"{host} {n}" for host, n in sorted(per_host.items()))
        print(f"| {count} | {math.ceil(count / 2)} | {tried} | {seconds:.1f} | {tried / seconds * 60:.1f} | {shown} |")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sections", default="remote,scaling")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--counts", type=lambda text: [int(n) for n in text.split(",")], default=[1, 2, 4, 8])
    args = parser.parse_args()
    why_not = netns.unavailable()
    if why_not:
        print(f"bench_hosts: network namespaces cannot be made here: {why_not}", file=sys.stderr)
        return 2
    env = {**os.environ, "FASTRTPS_DEFAULT_PROFILES_FILE": str(PROFILE), "PYTHONUNBUFFERED": "1"}
    env["ROS_DOMAIN_ID"] = "77"  # the graph lock is a file on the shared disk: keep clear of this host's graphs
    print(f"bench_hosts on {os.cpu_count()} cores, {time.strftime('%Y-%m-%d %H:%M')}, domain {env['ROS_DOMAIN_ID']}")
    sections = {"remote": remote_section, "scaling": scaling_section}
    for name in args.sections.split(","):
        sections[name](args, env)
    return 0


if __name__ == "__main__":
    sys.exit(main())
