"""Benchmark of the recorder NODE across processes: messages/s it records over DDS without drops.

Per case, in an isolated ROS domain: the recorder node starts as its own process exactly as the graph
starts it (:func:`pg_bringup.graph.graph_nodes`'s ``recorder`` spec, the workspace params file, default
topics and actions), then a publisher process (``bench/recorder_load.py``, reliable keep-last 10 like the
product's publishers) waits for the recorder to subscribe and publishes its topics at fixed rates for
``--duration`` s. Once the publisher's messages are all acknowledged and the recorder has gone idle
(it has taken what DDS queued for it), the recorder is stopped with SIGINT as the supervisor stops it, and
the MCAP it wrote is read back (``mcap`` reader, no decoding: each message's index sits at a fixed CDR
offset). Per topic: sent, recorded, dropped (%), duplicates; per case: the recorder's CPU % (of one core,
``/proc/<pid>/stat`` utime+stime) idle (matched, before publishing) and from the first message until it is
idle again, the CPU µs per recorded message above the idle use, its peak RSS (``VmHWM``), and whether the
publisher kept its schedule (lag p99).

Cases (``--cases``): ``js`` JointState (6 joints) at each of ``--js-rates``; ``markers`` MarkerArray of
``--markers`` line strips (~72 kB) at each of ``--marker-rates``; ``mesh`` one triangle-list marker of
``--mesh-triangles`` triangles (~288 kB) at each of ``--mesh-rates``; ``mixed`` joint states + stream
commands at ``--mixed-rate`` each and action feedback at 10 Hz (a UR5e pick). The last table gives, per
message kind, the highest rate recorded without a drop. ``--pub-depth`` sets the publisher's history (above
~10 kHz a keep-last 10 publisher overwrites samples before DDS delivers them: drops that are not the
recorder's); ``--recorder SCRIPT`` runs another recorder program with the same arguments (e.g. the node of
an earlier commit, for before/after figures on the same machine load).

    ./pg exec python bench/bench_recorder.py [--duration 3] [--js-rates 125 500 1000 2000 5000] [--cases js mixed]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import struct
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
for pkg in ("pg_core", "pg_bringup"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

import rosproc  # noqa: E402
from mcap.reader import make_reader  # noqa: E402

from pg_bringup.graph import graph_nodes  # noqa: E402
from pg_bringup.supervisor import clean_shared_memory, executable_path  # noqa: E402

LOAD = Path(__file__).resolve().parent / "recorder_load.py"
TICK = os.sysconf("SC_CLK_TCK")


@dataclass
class TopicResult:
    topic: str
    kind: str
    rate: float
    size: int
    sent: int
    recorded: int
    unique: int
    lag_p99_ms: float

    @property
    def dropped(self) -> int:
        return self.sent - self.unique

    @property
    def drop_pct(self) -> float:
        return 100.0 * self.dropped / self.sent if self.sent else 0.0


@dataclass
class CaseResult:
    name: str
    topics: list[TopicResult]
    idle_pct: float
    cpu_pct: float
    us_per_msg: float
    peak_rss_mb: float
    load_cpu_pct: float
    span_s: float
    drain_s: float
    acked: bool


def cpu_seconds(pid: int) -> float:
    """utime + stime of a process, s (/proc/<pid>/stat fields 14 and 15)."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK


def peak_rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def wait_line(proc: subprocess.Popen, want: str, timeout: float, log: Path) -> None:
    """Read the publisher's stdout up to the line ``want`` (its protocol, see recorder_load)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            proc.wait()
            raise RuntimeError(f"the publisher ended before '{want}':\n{log.read_text()}")
        if line.strip() == want:
            return
    raise TimeoutError(f"the publisher did not print '{want}' within {timeout} s")


def wait_idle(pid: int, window: float = 0.3, busy: float = 0.1, cap: float = 20.0) -> float:
    """Wait until the process uses under ``busy`` of a core over ``window`` s (it has drained its queues;
    its 10 Hz graph scan keeps it above zero). Returns the seconds waited."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < cap:
        c0 = cpu_seconds(pid)
        time.sleep(window)
        if cpu_seconds(pid) - c0 < busy * window:
            break
    return time.monotonic() - t0


def recorder_command(output: Path, executable: Path | None = None) -> list[str]:
    """The recorder process as the graph starts it, writing to ``output`` (``executable``: another program
    given the same arguments, to compare a variant)."""
    from pg_bringup.ros_client import default_params_file

    spec = next(n for n in graph_nodes() if n.name == "recorder")
    program = [sys.executable, str(executable)] if executable else [str(executable_path(spec))]
    return [*program, *spec.ros_args(str(default_params_file())), "-p", f"output:={output}"]


def read_back(path: Path, offsets: dict[str, int]) -> dict[str, tuple[int, int]]:
    """Per topic of ``offsets``: (messages recorded, distinct indices among them)."""
    seqs: dict[str, list[int]] = {t: [] for t in offsets}
    with path.open("rb") as f:
        for _schema, channel, message in make_reader(f).iter_messages():
            if channel.topic in seqs:
                seqs[channel.topic].append(struct.unpack_from("<I", message.data, offsets[channel.topic])[0])
    return {t: (len(s), len(set(s))) for t, s in seqs.items()}


def run_case(name: str, streams: list[str], args: argparse.Namespace, tmp: Path) -> CaseResult:
    output = tmp / f"{name}.mcap"
    rec = rosproc.start(recorder_command(output, args.recorder), tmp / f"{name}_recorder.log")
    result_file = tmp / f"{name}_load.json"
    cmd = [sys.executable, str(LOAD), "--duration", str(args.duration), "--result", str(result_file)]
    cmd += [
        "--markers",
        str(args.markers),
        "--mesh-triangles",
        str(args.mesh_triangles),
        "--depth",
        str(args.pub_depth),
    ]
    for s in streams:
        cmd += ["--stream", s]
    load_log = tmp / f"{name}_load.log"
    with load_log.open("w") as err:  # a file, not a pipe: nothing reads stderr while it runs
        load = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True, env=dict(os.environ))
    try:
        wait_line(load, "READY", 60, load_log)
        i0, s0 = cpu_seconds(rec.pid), time.monotonic()
        wait_line(load, "START", 10, load_log)
        c0, t0 = cpu_seconds(rec.pid), time.monotonic()
        idle = (c0 - i0) / (t0 - s0)
        wait_line(load, "END", args.duration * 10 + 30, load_log)
        load.wait(timeout=30)
        if load.returncode != 0:
            raise RuntimeError(f"publisher failed: {load_log.read_text()}")
        drain = wait_idle(rec.pid)
        cpu, wall = cpu_seconds(rec.pid) - c0, time.monotonic() - t0
        rss = peak_rss_mb(rec.pid)
        rec.send_signal(signal.SIGINT)
        rec.wait(timeout=30)
    finally:
        for proc in (load, rec):
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        rosproc.stop(rec)
    if rec.returncode != 0 or not output.exists():
        raise RuntimeError(f"the recorder did not close {output} (rc {rec.returncode}):\n{rosproc.log_text(rec)}")
    report = json.loads(result_file.read_text())
    counts = read_back(output, {t: v["seq_offset"] for t, v in report["topics"].items()})
    topics = [
        TopicResult(t, v["kind"], v["rate"], v["bytes"], v["sent"], *counts[t], v["lag_p99_ms"])
        for t, v in report["topics"].items()
    ]
    recorded = sum(t.recorded for t in topics)
    return CaseResult(
        name,
        topics,
        100.0 * idle,
        100.0 * cpu / wall,
        1e6 * (cpu - idle * wall) / max(recorded, 1),
        rss,
        100.0 * report["cpu_s"] / report["span_s"],
        report["span_s"],
        drain,
        report["acked"],
    )


def cases(args: argparse.Namespace) -> list[tuple[str, list[str]]]:
    out = []
    if "js" in args.cases:
        out += [(f"js_{r:g}", [f"joint_states:{r:g}"]) for r in args.js_rates]
    if "markers" in args.cases:
        out += [(f"markers_{r:g}", [f"markers:{r:g}"]) for r in args.marker_rates]
    if "mesh" in args.cases:
        out += [(f"mesh_{r:g}", [f"mesh:{r:g}"]) for r in args.mesh_rates]
    if "mixed" in args.cases:
        r = args.mixed_rate
        out.append((f"mixed_{r:g}", [f"joint_states:{r:g}", f"commands:{r:g}", "feedback:10"]))
    return out


def print_tables(results: list[CaseResult]) -> None:
    print(
        "\n| case | topic | bytes | rate/Hz | sent | recorded | dropped | drop % | dup | pub lag p99/ms "
        "| rec idle CPU % | rec CPU % | CPU µs/msg | peak RSS/MB | drain/s |"
    )
    print("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for c in results:
        for k, t in enumerate(c.topics):
            per_case = (
                f"{c.idle_pct:.0f} | {c.cpu_pct:.0f} | {c.us_per_msg:.0f} | {c.peak_rss_mb:.0f} | {c.drain_s:.1f}"
                if k == 0
                else " | | | |"
            )
            print(
                f"| {c.name if k == 0 else ''} | {t.topic} | {t.size} | {t.rate:g} | {t.sent} | {t.recorded} "
                f"| {t.dropped} | {t.drop_pct:.2f} | {t.recorded - t.unique} | {t.lag_p99_ms:.1f} | {per_case} |"
            )
    best: dict[str, float] = {}
    worst_fail: dict[str, float] = {}
    for c in results:
        for t in c.topics:
            key = f"{t.kind} ({'mixed' if len(c.topics) > 1 else 'alone'})"
            if t.dropped == 0:
                best[key] = max(best.get(key, 0.0), t.rate)
            else:
                worst_fail[key] = min(worst_fail.get(key, float("inf")), t.rate)
    print("\n| message kind | highest rate tested without drops/Hz | lowest rate with drops/Hz |")
    print("|---|---:|---:|")
    for key in sorted(set(best) | set(worst_fail)):
        fail = worst_fail.get(key)
        print(f"| {key} | {best.get(key, 0.0):g} | {'-' if fail is None else f'{fail:g}'} |")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    names = ["js", "markers", "mesh", "mixed"]
    parser.add_argument("--cases", nargs="+", choices=names, default=names)
    parser.add_argument("--duration", type=float, default=3.0, help="s of publishing per case")
    parser.add_argument("--js-rates", type=float, nargs="+", default=[125, 500, 1000, 2000, 5000])
    parser.add_argument("--marker-rates", type=float, nargs="+", default=[10, 100])
    parser.add_argument("--mesh-rates", type=float, nargs="+", default=[10, 50])
    parser.add_argument("--mixed-rate", type=float, default=500.0, help="Hz of joint states and of commands")
    parser.add_argument("--markers", type=int, default=100, help="markers per MarkerArray")
    parser.add_argument("--mesh-triangles", type=int, default=4000, help="triangles of the mesh marker")
    parser.add_argument("--pub-depth", type=int, default=10, help="publisher history depth (product: 10)")
    parser.add_argument("--recorder", type=Path, help="a Python script run instead of the graph's recorder node")
    args = parser.parse_args(argv)
    rosproc.isolate_domain()
    load = os.getloadavg()
    rmw = os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")
    print(f"recorder node over DDS ({rmw}), {args.duration:g} s per case, ", end="")
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    results = []
    with tempfile.TemporaryDirectory(prefix="bench_recorder_") as tmp:
        for name, streams in cases(args):
            t = time.monotonic()
            results.append(run_case(name, streams, args, Path(tmp)))
            clean_shared_memory()
            print(f"  {name}: {time.monotonic() - t:.1f} s", file=sys.stderr, flush=True)
    print_tables(results)
    load = os.getloadavg()
    print(f"\nload average after: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}")
    if not all(c.acked for c in results):
        print("note: some publisher messages were not acknowledged within 10 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
