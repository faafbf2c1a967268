"""Benchmark of the driver's pure parts: ruckig planning time per pick and MCAP recorder throughput.

Sections (each prints its own table; choose with ``--sections``):

- ``planning``: :func:`pg_pick.timing.plan_pick` for a pick with a 4-keyframe insert, the approach from a
  start state, the 10 cm lift (differential IK included) and the retreat, at 125 Hz (UR5 CB3) and 500 Hz
  (UR5e). Keyframes are drawn within the paper's keyframe bounds around the default grasp, one set per
  repeat (seeded). Reports median / p95 / max wall time, and the pick's duration and sample count.
- ``recorder``: :class:`pg_bringup.mcap_io.BagWriter` writing ``sensor_msgs/JointState`` (CDR, 6 joints) and
  ``std_msgs/Float64MultiArray`` messages alternately as fast as it accepts them, zstd and lz4, then
  ``summarize`` of the file. Reports messages/s and MB/s written, and checks that every message was read
  back (no drops).

- ``jitter``: the driver node streaming to the simulated UR5 node in separate processes at 125 Hz and
  500 Hz: p50/p99 of the command period at the driver and at the receiving process, p99 of its deviation
  from the nominal period, the run's duration against the plan's, and the tracking error (needs the
  workspace environment: run it with ``./pg exec -- python bench/bench_driver.py --sections jitter``).

- ``idle``: the whole design graph (:func:`pg_bringup.graph.graph_nodes`, the workspace params, an
  isolated ROS domain) started and left idle, at 125 Hz and 500 Hz: the CPU each process uses over
  ``--idle-window`` s, in % of one core. The simulated UR5 publishes its joint states all the while, the
  driver and the recorder take them: what a design's trajectory workers lose to the rest of the graph.
  Needs the workspace environment, like ``jitter``.

A section is a function ``(args) -> None`` registered in ``SECTIONS``.

    python bench/bench_driver.py [--sections planning recorder] [--repeats 20] [--messages 20000] [--seed 0]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
for pkg in ("pg_core", "pg_traj", "pg_bringup"):
    sys.path.insert(0, str(ROOT / "src" / pkg))

from mcap_ros2._dynamic import serialize_dynamic  # noqa: E402

from pg_bringup.mcap_io import BagWriter, message_definition, summarize  # noqa: E402
from pg_core.params import DriverParams, Params  # noqa: E402
from pg_core.robot import JOINT_NAMES, default_robot  # noqa: E402
from pg_pick.timing import plan_pick  # noqa: E402


def pick_inputs(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """(start state, 4 keyframes ending at the default grasp) within the paper's keyframe bounds."""
    params = Params()
    grasp = np.array(params.scene.grasp_joints)
    bounds = np.deg2rad(params.traj.keyframe_bounds_deg)
    kf = grasp + rng.uniform(-1, 1, (4, 6)) * bounds
    kf[-1] = grasp
    start = kf[0] + rng.uniform(-0.5, 0.5, 6)
    return start, kf


def stats_ms(times: list[float]) -> str:
    t = np.array(times) * 1e3
    return f"{np.median(t):9.2f} {np.percentile(t, 95):9.2f} {t.max():9.2f}"


def bench_planning(args: argparse.Namespace) -> None:
    robot = default_robot()
    print(f"\nruckig planning per pick (approach + 4-keyframe insert + 0.10 m lift + retreat), {args.repeats} picks")
    print(f"{'rate/Hz':>8} {'median/ms':>9} {'p95/ms':>9} {'max/ms':>9} {'pick/s':>8} {'samples':>8}")
    for rate in (125.0, 500.0):
        driver = DriverParams(control_rate=rate)
        rng = np.random.default_rng(args.seed)
        plan_pick(*pick_inputs(rng), driver, robot=robot)  # warm-up (imports, caches)
        times, durations, samples = [], [], []
        for _ in range(args.repeats):
            start, kf = pick_inputs(rng)
            t0 = time.perf_counter()
            traj = plan_pick(start, kf, driver, robot=robot)
            times.append(time.perf_counter() - t0)
            durations.append(traj.duration)
            samples.append(len(traj.t))
        print(f"{rate:8.0f} {stats_ms(times)} {np.mean(durations):8.2f} {np.mean(samples):8.0f}")


def bench_recorder(args: argparse.Namespace) -> None:
    js_type, cmd_type = "sensor_msgs/msg/JointState", "std_msgs/msg/Float64MultiArray"
    enc_js = serialize_dynamic(js_type, message_definition(js_type))[js_type]
    enc_cmd = serialize_dynamic(cmd_type, message_definition(cmd_type))[cmd_type]
    rng = np.random.default_rng(args.seed)
    payloads = []
    for k in range(256):  # a pool of distinct messages, encoded beforehand: the writer is what is timed
        q = rng.uniform(-3, 3, 6).tolist()
        if k % 2 == 0:
            stamp = {"sec": 1_700_000_000 + k, "nanosec": 1000 * k}
            msg = {"header": {"stamp": stamp, "frame_id": ""}, "name": list(JOINT_NAMES), "position": q}
            payloads.append(("/joint_states", enc_js({**msg, "velocity": q, "effort": []})))
        else:
            payloads.append(
                ("/forward_position_controller/commands", enc_cmd({"layout": {"dim": [], "data_offset": 0}, "data": q}))
            )
    n = args.messages
    print(f"\nMCAP recorder (BagWriter, raw CDR, chunk 1 MiB), {n} messages: JointState + Float64MultiArray")
    print(f"{'compression':>11} {'msg/s':>10} {'MB/s':>8} {'file/MB':>8} {'read back':>10} {'summarize/s':>11}")
    with tempfile.TemporaryDirectory() as tmp:
        for compression in ("zstd", "lz4"):
            path = Path(tmp) / f"bench_{compression}.mcap"
            t0 = time.perf_counter()
            with BagWriter(path, compression=compression) as bag:
                bag.add_topic("/joint_states", js_type)
                bag.add_topic("/forward_position_controller/commands", cmd_type)
                written = 0
                for k in range(n):
                    topic, data = payloads[k % len(payloads)]
                    bag.write(topic, data, 1_700_000_000_000_000_000 + k * 4_000_000)
                    written += len(data)
            elapsed = time.perf_counter() - t0
            t1 = time.perf_counter()
            summary = summarize(path)
            t_sum = time.perf_counter() - t1
            ok = "all" if summary.message_count == n else f"{summary.message_count}!"
            print(
                f"{compression:>11} {n / elapsed:10.0f} {written / elapsed / 1e6:8.2f} "
                f"{path.stat().st_size / 1e6:8.2f} {ok:>10} {t_sum:11.2f}"
            )


def bench_jitter(args: argparse.Namespace) -> None:
    """Streaming jitter across processes: the driver node and the simulated UR5 node run as separate
    processes (an isolated ROS domain), a third process sends ExecutePick goals and subscribes to the command
    topic raw, taking each message's source timestamp (set when the driver publishes: the driver's timer
    period) and reception timestamp (set by DDS in the receiving process). Per control rate: one
    stream-mode and one trajectory-mode pick (approach, 3-keyframe insert, 0.10 m lift, retreat) per repeat.
    Needs the workspace environment: ``./pg exec -- python bench/bench_driver.py --sections jitter``."""
    sys.path.insert(0, str(ROOT / "tests"))
    import rosproc
    from std_msgs.msg import Float64MultiArray
    from test_driver_nodes import KEYFRAMES

    from pg_msgs.action import ExecutePick
    from pg_ros.action_client import LockedActionClient
    from pg_ros.convert import keyframes_msg

    rosproc.isolate_domain()
    stream_topic = "/forward_position_controller/commands"
    print(f"\nstreaming across processes (driver → sim_ur5 / this process), {args.jitter_repeats} pick(s) per row")
    print(
        f"{'rate/Hz':>7} {'mode':>10} {'plan/s':>7} {'run/s':>6} {'sent p50/p99 ms':>16} {'recv p50/p99 ms':>16} "
        f"{'|dT| p99 ms':>11} {'track/rad':>9} {'result':>8}"
    )
    for rate in (125.0, 500.0):
        ros_args = ["--ros-args", "-p", f"driver.control_rate:={rate}", "-p", "driver.stale_timeout:=0.5"]
        plan = plan_pick(np.array(DriverParams().sim_initial_joints), KEYFRAMES, DriverParams(control_rate=rate))
        with tempfile.TemporaryDirectory() as tmp:
            sim = rosproc.start([str(rosproc.node_executable("pg_sim", "sim_ur5_node")), *ros_args], Path(tmp) / "s")
            driver = rosproc.start([str(rosproc.node_executable("pg_pick", "driver_node")), *ros_args], Path(tmp) / "d")
            try:
                with rosproc.client_node("bench_jitter") as node:
                    stamps: list[tuple[int, int]] = []

                    def on_command(_data, info, stamps=stamps) -> None:
                        stamps.append((info["source_timestamp"], info["received_timestamp"]))

                    node.create_subscription(
                        Float64MultiArray,
                        stream_topic,
                        on_command,
                        10000,
                        raw=True,
                    )
                    client = LockedActionClient(node, ExecutePick, "/driver/execute_pick")
                    if not client.wait_for_server(timeout_sec=30):
                        raise RuntimeError("the driver did not start:\n" + rosproc.log_text(driver))
                    time.sleep(1.0)  # discovery of the sim by the driver
                    for mode in ("stream", "trajectory"):
                        for _ in range(args.jitter_repeats):
                            first = len(stamps)
                            goal = ExecutePick.Goal(keyframes=keyframes_msg(KEYFRAMES), mode=mode)
                            handle = client.send_goal_answered(goal)
                            result = rosproc.wait_future(handle.get_result_async(), 120, "result").result
                            time.sleep(0.3)
                            got = np.array(stamps[first:], dtype=np.int64).reshape(-1, 2)
                            ok = "ok" if result.success else f"code {result.error.code}"
                            if mode == "stream" and len(got) > 2:
                                sent, recv = np.diff(got[:, 0]) * 1e-6, np.diff(got[:, 1]) * 1e-6
                                dev = np.abs(recv - 1e3 / rate)
                                columns = (
                                    f"{np.median(sent):7.2f}/{np.percentile(sent, 99):<8.2f} "
                                    f"{np.median(recv):7.2f}/{np.percentile(recv, 99):<8.2f} "
                                    f"{np.percentile(dev, 99):11.2f}"
                                )
                            else:
                                columns = f"{'-':>16} {'-':>16} {'-':>11}"
                            print(
                                f"{rate:7.0f} {mode:>10} {plan.duration:7.2f} {result.duration:6.2f} {columns} "
                                f"{result.max_tracking_error:9.2e} {ok:>8}",
                                flush=True,
                            )
            finally:
                rosproc.stop(driver)
                rosproc.stop(sim)


def bench_idle(args: argparse.Namespace) -> None:
    """CPU of the idle design graph per process; see the module docstring."""
    sys.path.insert(0, str(ROOT / "tests"))
    import rosproc
    from bench_recorder import cpu_seconds

    from pg_bringup.design_cli import default_params_file
    from pg_bringup.graph import graph_nodes
    from pg_bringup.supervisor import Supervisor

    rosproc.isolate_domain()
    nodes = graph_nodes(workers=2)
    labels = [n.label for n in nodes]
    print(f"\nidle design graph, CPU % of one core over {args.idle_window:g} s (after {args.idle_settle:g} s)")
    print(f"{'rate/Hz':>7} " + " ".join(f"{label.split('/')[0]:>9}" for label in labels) + f" {'total':>7}")
    for rate in (125.0, 500.0):
        with tempfile.TemporaryDirectory() as tmp:
            rate_args = ["-p", f"driver.control_rate:={rate}"]
            extra = {
                "orchestrator": ["-p", "workers:=2"],
                "recorder": ["-p", f"output:={Path(tmp) / 'idle.mcap'}"],
                "sim_ur5": rate_args,
                "driver": rate_args,
            }
            with Supervisor(nodes, default_params_file(), log_dir=Path(tmp), echo=None, extra_args=extra) as sup:
                time.sleep(args.idle_settle)
                pids = {label: sup.pid(label) for label in labels}
                before = {label: cpu_seconds(pid) for label, pid in pids.items()}
                t0 = time.monotonic()
                time.sleep(args.idle_window)
                elapsed = time.monotonic() - t0
                used = {label: (cpu_seconds(pid) - before[label]) / elapsed for label, pid in pids.items()}
                if not all(sup.running().values()):
                    raise RuntimeError(f"a node stopped during the window: {sup.running()}")
            cells = " ".join(f"{100 * used[label]:9.1f}" for label in labels)
            print(f"{rate:7.0f} {cells} {100 * sum(used.values()):7.1f}", flush=True)


SECTIONS: dict[str, Callable[[argparse.Namespace], None]] = {
    "planning": bench_planning,
    "recorder": bench_recorder,
    "jitter": bench_jitter,
    "idle": bench_idle,
}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sections", nargs="+", choices=sorted(SECTIONS), default=list(SECTIONS))
    parser.add_argument("--repeats", type=int, default=20, help="picks planned per control rate")
    parser.add_argument("--messages", type=int, default=20000, help="messages written per compression")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--jitter-repeats", type=int, default=1, help="picks per rate and mode in 'jitter'")
    parser.add_argument("--idle-settle", type=float, default=20.0, help="s from the graph's start to 'idle''s window")
    parser.add_argument("--idle-window", type=float, default=30.0, help="s over which 'idle' measures the CPU")
    args = parser.parse_args()
    for name in args.sections:
        SECTIONS[name](args)


if __name__ == "__main__":
    main()
