"""Load on the graph: many clients at once, and many designs back to back through one served graph.

``clients``: one ``pg_grasp`` node (supervised as the graph runs it); ``--clients`` client nodes in this
process send ``--requests`` GenerateGraspCandidates requests in all, at once (inline mesh: the pallet of
the evaluation set, small budgets so that the queue, not the sampling, is what is measured). Every answer
must be right (OK with candidates); the table gives the latency percentiles, the node's resident memory (VmRSS) before
and after, and whether it restarted.

``designs``: ``./pg serve`` and ``--designs`` ``./pg design --quick`` of the pallet one after the other
through it; per node, VmRSS after the first design and after the last (a leak grows with the count), and
each design's exit code and seconds.

    ./pg exec python bench/bench_load.py [--sections clients designs] [--clients 20] [--requests 200] [--designs 50]
"""

from __future__ import annotations

import argparse
import os
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import trimesh

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
import rosproc  # noqa: E402

from pg_bringup.graph import NodeSpec  # noqa: E402
from pg_bringup.ros_client import default_params_file  # noqa: E402
from pg_bringup.supervisor import Supervisor  # noqa: E402
from pg_msgs.srv import GenerateGraspCandidates  # noqa: E402
from pg_ros.convert import mesh_msg, parameters_msg  # noqa: E402

SMALL = {"grasp.n_points": 200, "grasp.n_candidates": 400, "grasp.max_draws": 20000, "grasp.reach_starts": 2}


def rss_mb(pid: int) -> float:
    """Resident memory of ``pid`` (VmRSS), MB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q * (len(ordered) - 1)))]


def clients_section(args: argparse.Namespace) -> None:
    rosproc.isolate_domain()
    part = trimesh.load(ROOT / "bench" / "objects" / "pallet.stl", force="mesh")  # holds from below: candidates
    request = GenerateGraspCandidates.Request(parameters=parameters_msg(SMALL))
    request.object.mesh = mesh_msg(part)
    with tempfile.TemporaryDirectory() as tmp:
        spec = NodeSpec("pg_grasp", "pg_grasp", "grasp_node")
        with (
            Supervisor([spec], default_params_file(), Path(tmp), echo=None) as sup,
            rosproc.client_node("load") as node,
        ):
            clients = [
                node.create_client(GenerateGraspCandidates, "/generate_grasp_candidates") for _ in range(args.clients)
            ]
            assert all(c.wait_for_service(timeout_sec=60) for c in clients)
            rosproc.wait_future(clients[0].call_async(request), 120, "warm-up answer")  # numba and caches
            before = rss_mb(sup.pid("pg_grasp"))
            latencies: list[float] = []
            wrong: list[str] = []
            lock = threading.Lock()
            per_client = [
                args.requests // args.clients + (k < args.requests % args.clients) for k in range(args.clients)
            ]

            def run(client, count: int) -> None:
                for _ in range(count):
                    start = time.monotonic()
                    response = rosproc.wait_future(client.call_async(request), 600, "answer")
                    with lock:
                        latencies.append(time.monotonic() - start)
                        if len(latencies) % 10 == 0:
                            print(f"  {len(latencies)} answered", file=sys.stderr, flush=True)
                        if response.error.code != 0 or not response.candidates:
                            wrong.append(f"{response.error.code}: {response.error.message}")

            started = time.monotonic()
            threads = [threading.Thread(target=run, args=(c, n)) for c, n in zip(clients, per_client, strict=True)]
            for thread in threads:
                thread.start()
            for thread in threads:
                thread.join()
            wall = time.monotonic() - started
            after = rss_mb(sup.pid("pg_grasp"))
            restarts = sup.restarts("pg_grasp")
    print(f"\n## {args.clients} clients, {args.requests} candidate requests at once (one pg_grasp node)\n")
    print("| answered | wrong | wall s | req/s | latency p50 s | p95 s | max s | RSS before MB | after MB | restarts |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    print(
        f"| {len(latencies)} | {len(wrong)} | {wall:.1f} | {len(latencies) / wall:.2f} | "
        f"{statistics.median(latencies):.2f} | {percentile(latencies, 0.95):.2f} | {max(latencies):.2f} | "
        f"{before:.0f} | {after:.0f} | {restarts} |"
    )
    for line in wrong[:5]:
        print(f"wrong answer: {line}")


def children(pid: int) -> dict[str, int]:
    """The node processes of a ``./pg serve`` (its direct children): label → pid, by their node name."""
    found = {}
    for child in rosproc.children(pid):
        arguments = rosproc.command_line(child).split()
        names = [a.split(":=", 1)[1] for a in arguments if a.startswith("__node:=")]
        spaces = [a.split(":=", 1)[1] for a in arguments if a.startswith("__ns:=")]
        found[(spaces[0].strip("/") + "/" if spaces else "") + (names[0] if names else "?")] = child
    return found


def designs_section(args: argparse.Namespace) -> None:
    rosproc.isolate_domain()
    mesh = ROOT / "bench" / "objects" / "pallet.stl"
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp)
        serve = subprocess.Popen(
            [
                *(str(ROOT / "pg"), "serve", "--quiet", "--logs", str(out / "logs"), "--out-root", str(out)),
                *("--mesh-root", str(mesh.parent), "--allow-output", str(out)),
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            text=True,
        )
        try:
            assert "ready" in serve.stdout.readline()
            rows, rss_first, rss_last = [], {}, {}
            for k in range(args.designs):
                start = time.monotonic()
                run = subprocess.run(
                    [str(ROOT / "pg"), "design", str(mesh), "--quick", "--out", str(out / f"d{k}")],
                    capture_output=True,
                    text=True,
                    timeout=900,
                )
                rows.append((k, run.returncode, time.monotonic() - start))
                sizes = {label: rss_mb(pid) for label, pid in children(serve.pid).items()}
                if k == 0:
                    rss_first = sizes
                rss_last = sizes
        finally:
            serve.send_signal(signal.SIGTERM)
            serve.wait(timeout=60)
    seconds = [s for _, _, s in rows]
    print(f"\n## {args.designs} designs (--quick, pallet) back to back through one ./pg serve\n")
    print(f"exit codes: {sorted({c for _, c, _ in rows})}; seconds per design: median {statistics.median(seconds):.1f}")
    print("\n| node | RSS after design 1 MB | RSS after the last MB | growth MB |")
    print("|---|---|---|---|")
    for label in sorted(rss_first):
        first, last = rss_first[label], rss_last.get(label, float("nan"))
        print(f"| {label} | {first:.0f} | {last:.0f} | {last - first:+.0f} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sections", nargs="+", default=["clients", "designs"], choices=["clients", "designs"])
    parser.add_argument("--clients", type=int, default=20)
    parser.add_argument("--requests", type=int, default=200)
    parser.add_argument("--designs", type=int, default=50)
    args = parser.parse_args(argv)
    print(f"bench_load on {os.cpu_count()} cores, {time.strftime('%Y-%m-%d %H:%M')}")
    if "clients" in args.sections:
        clients_section(args)
    if "designs" in args.sections:
        designs_section(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
