"""``./pg replay``: look at a recorded run, play it back to the graph, or rescue an unfinished one.

- ``./pg replay FILE.mcap`` prints the summary of :func:`pg_bringup.mcap_io.summarize`: every topic with its
  type, message count and mean rate, the duration, and the largest tracking error between the commands
  (streamed positions and/or joint trajectories) and ``/joint_states``.
- ``--publish [--rate R] [--topics T ...]`` then republishes the recorded messages, as their raw CDR bytes,
  with their original spacing in log time divided by ``R`` (2 = twice as fast), e.g. the
  ``/forward_position_controller/commands`` of a run to drive the simulated UR5 again, or everything to a
  viewer. Each topic is published with the QoS its publishers offered in the recording (reliability and
  durability); the replay first waits up to ``--wait`` seconds for every topic to have a subscriber.
- ``--recover PART OUT`` turns the ``.part`` file of a killed recorder into a complete MCAP ``OUT``.
- ``--layout [PATH]`` writes a Foxglove layout for the recording (default ``<name>.foxglove-layout.json``
  next to it): the 3D panel with ``/pg/markers`` and the UR5 in ``base_link``, plots of the joint positions,
  the streamed commands and the pick's progress, and the design record; only the panels and series whose
  topics the recording holds. It is ``config/foxglove-layout.json`` of this package, with the robot's URDF
  filled in: the UR5 of example-robot-data, its meshes as ``file://`` URLs, written to
  ``<cache>/viewer/ur5.urdf`` (``pg_core.cache.cache_dir``) so that the Foxglove desktop app loads it.

Bad input (a missing file, a file that is not an MCAP, a ``.part`` or truncated recording, an unknown
topic) ends with exit code 2 and one line on stderr; a graph problem with exit code 4.
"""

from __future__ import annotations

import argparse
import copy
import json
import struct
import sys
import tempfile
import time
import zlib
from pathlib import Path
from typing import Any

import yaml

from pg_bringup.mcap_io import PART_SUFFIX, iter_messages, recover, summarize
from pg_core.cache import cache_dir
from pg_core.record import LAYOUT_SUFFIX
from pg_core.robot import description_dir, urdf_path

MAGIC = b"\x89MCAP0\r\n"
# s: after a publisher sees its subscribers, their side of the match can lag; a message sent before it
# completes is lost (volatile durability), and a stream missing its first commands looks like a jump.
DISCOVERY_SETTLE = 1.0
LAYOUT_TEMPLATE = "foxglove-layout.json"
URDF_PACKAGE = "package://example-robot-data/"  # how the UR5's URDF names its meshes


class InputError(ValueError):
    """A file or option the replay cannot use; the message is the one line printed."""


def parse(argv: list[str]) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        prog="./pg replay", description="Summarize, republish or recover a recorded run (MCAP, rosbag2 layout)."
    )
    p.add_argument("file", nargs="?", help="a finished recording (.mcap)")
    p.add_argument("--publish", action="store_true", help="republish the recorded messages with their timing")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1: original timing)")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="republish only these topics")
    p.add_argument("--wait", type=float, default=2.0, help="seconds to wait for subscribers before publishing")
    p.add_argument("--recover", nargs=2, metavar=("PART", "OUT"), help="rewrite an unfinished recording as OUT")
    p.add_argument(
        "--layout",
        nargs="?",
        const="",
        metavar="PATH",
        help=f"write a Foxglove layout for the recording (default: <name>{LAYOUT_SUFFIX} next to it)",
    )
    args = p.parse_args(argv)
    if args.recover is None and args.file is None:
        p.error("give a FILE.mcap, or --recover PART OUT")
    if not args.rate > 0:
        p.error(f"--rate must be positive, got {args.rate}")
    return args


def check_recording(path: Path) -> None:
    """Raise InputError unless ``path`` is a finished MCAP file (magic at both ends)."""
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if not path.is_file():
        raise InputError(f"{path} is not a file")
    if path.name.endswith(PART_SUFFIX):
        raise InputError(
            f"{path} is an unfinished recording: recover it first: ./pg replay --recover {path} "
            f"{path.name[: -len(PART_SUFFIX)]}"
        )
    with path.open("rb") as f:
        head = f.read(len(MAGIC))
        f.seek(0, 2)
        size = f.tell()
        f.seek(max(0, size - len(MAGIC)))
        tail = f.read(len(MAGIC))
    if head != MAGIC:
        raise InputError(f"{path} is not an MCAP file")
    if tail != MAGIC or size < 2 * len(MAGIC):
        raise InputError(f"{path} is incomplete (no MCAP footer): recover it: ./pg replay --recover {path} OUT.mcap")


def print_summary(path: Path) -> dict[str, str]:
    """Print the summary; return {topic: type}."""
    try:
        summary = summarize(path)
    except Exception as exc:  # a damaged file: every reader error ends the same way
        raise InputError(f"{path} cannot be read: {type(exc).__name__}: {exc}") from exc
    print(summary.format())
    return {t.topic: t.type for t in summary.topics.values()}


def channel_qos(path: Path) -> dict[str, list[dict]]:
    """{topic: offered QoS profiles} from the channel metadata."""
    from mcap.reader import make_reader

    out: dict[str, list[dict]] = {}
    with path.open("rb") as f:
        summary = make_reader(f).get_summary()
    for channel in summary.channels.values() if summary else ():
        text = channel.metadata.get("offered_qos_profiles", "")
        try:
            profiles = yaml.safe_load(text) if text else []
        except yaml.YAMLError:
            profiles = []
        out[channel.topic] = profiles if isinstance(profiles, list) else []
    return out


def publisher_qos(profiles: list[dict]):
    """Reliable unless every recorded publisher was best effort; transient-local when every one was."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    best_effort = bool(profiles) and all(p.get("reliability") == "best_effort" for p in profiles)
    latched = bool(profiles) and all(p.get("durability") == "transient_local" for p in profiles)
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=100,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def republish(path: Path, types: dict[str, str], topics: list[str] | None, rate: float, wait: float) -> int:
    """Publish the messages of ``topics`` (default all) with their recorded spacing / ``rate``."""
    from pg_bringup.recorder_node import message_class
    from pg_bringup.ros_client import ClientError, RosClient

    chosen = topics or sorted(types)
    unknown = [t for t in chosen if t not in types]
    if unknown:
        raise InputError(f"{', '.join(unknown)} not in {path} (it holds {', '.join(sorted(types))})")
    classes = {}
    for topic in chosen:
        try:
            classes[topic] = message_class(types[topic])
        except LookupError as exc:
            raise InputError(f"cannot republish {topic}: {exc}") from exc
    qos = channel_qos(path)
    try:
        with RosClient("pg_replay") as ros:
            pubs = {t: ros.node.create_publisher(classes[t], t, publisher_qos(qos.get(t, []))) for t in chosen}
            deadline = time.monotonic() + wait
            while time.monotonic() < deadline and any(p.get_subscription_count() == 0 for p in pubs.values()):
                time.sleep(0.02)
            time.sleep(DISCOVERY_SETTLE)
            count, first, start = 0, None, time.monotonic()
            for topic, _type, log_ns, data in iter_messages(path, topics=chosen):
                first = log_ns if first is None else first
                delay = start + (log_ns - first) * 1e-9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
                pubs[topic].publish(bytes(data))
                count += 1
            elapsed = time.monotonic() - start
    except ClientError as exc:
        print(f"pg replay: {exc}", file=sys.stderr)
        return 4
    print(f"published {count} messages on {len(chosen)} topic(s) in {elapsed:.2f} s (rate x{rate:g})")
    return 0


def config_dir() -> Path:
    """This package's ``config`` folder: the source tree's when running from it (what a symlink install
    runs, and current without a rebuild), else the installed share folder."""
    source = Path(__file__).resolve().parents[1] / "config"
    if (source / LAYOUT_TEMPLATE).is_file():
        return source
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("pg_bringup")) / "config"


def viewer_urdf(folder: Path) -> Path:
    """Write the UR5's URDF into ``folder`` with its meshes named by absolute ``file://`` URLs (the
    ``package://example-robot-data`` of the original resolves only where ROS knows that package); return
    its path. Raises FileNotFoundError without example-robot-data."""
    share = description_dir().parents[1]  # .../share/example-robot-data, what the package:// URLs start from
    text = urdf_path().read_text().replace(URDF_PACKAGE, share.as_uri() + "/")
    folder.mkdir(parents=True, exist_ok=True)
    out = folder / "ur5.urdf"
    out.write_text(text)
    return out


def _path_topic(message_path: str) -> str:
    """The topic of a Foxglove message path (``/joint_states.position[0]`` → ``/joint_states``)."""
    return message_path.split(".", 1)[0]


def _prune(tree: Any, panels: set[str]) -> Any:
    """The mosaic ``tree`` of a layout without the panels not in ``panels`` (None when none is left)."""
    if isinstance(tree, str):
        return tree if tree in panels else None
    first, second = _prune(tree["first"], panels), _prune(tree["second"], panels)
    if first is None or second is None:
        return first if second is None else second
    return {**tree, "first": first, "second": second}


def foxglove_layout(template: dict[str, Any], topics: set[str], urdf: Path | None) -> dict[str, Any]:
    """``template`` kept to what a recording with ``topics`` can show: plot series and raw-message panels of
    those topics only (a panel left with none is dropped), the 3D panel's topics likewise; the URDF layer
    reads ``urdf`` (dropped when None)."""
    layout = copy.deepcopy(template)
    panels: dict[str, Any] = {}
    for panel_id, config in layout["configById"].items():
        kind = panel_id.split("!", 1)[0]
        if kind == "Plot":
            config["paths"] = [p for p in config["paths"] if _path_topic(p["value"]) in topics]
            if not config["paths"]:
                continue
        elif kind == "RawMessages" and _path_topic(config["topicPath"]) not in topics:
            continue
        elif kind == "3D":
            config["topics"] = {t: v for t, v in config["topics"].items() if t in topics}
            robot = config["layers"].get("robot")
            if robot is not None and urdf is None:
                del config["layers"]["robot"]
            elif robot is not None:
                robot["filePath"] = str(urdf)
        panels[panel_id] = config
    layout["configById"] = panels
    layout["layout"] = _prune(layout["layout"], set(panels))
    return layout


def write_layout(path: Path, topics: set[str], destination: Path | None) -> Path:
    """Write the Foxglove layout of the recording ``path`` to ``destination`` (default next to it); return
    where it went."""
    out = destination or path.with_name(path.stem + LAYOUT_SUFFIX)
    template = json.loads((config_dir() / LAYOUT_TEMPLATE).read_text())
    try:
        urdf = viewer_urdf(cache_dir() / "viewer")
    except FileNotFoundError as exc:
        print(f"pg replay: the layout shows no robot: {exc}", file=sys.stderr)
        urdf = None
    try:
        out.write_text(json.dumps(foxglove_layout(template, topics, urdf), indent=2, ensure_ascii=False) + "\n")
    except OSError as exc:
        raise InputError(f"cannot write the layout {out}: {exc}") from exc
    return out


def recover_file(part: Path, out: Path) -> None:
    if not part.is_file():
        raise InputError(f"{part}: no such file")
    if out.exists():
        raise InputError(f"{out} exists: choose another name for the recovered file")
    with part.open("rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise InputError(f"{part} is not an MCAP file")
    try:
        report = recover(part, out)
    except (OSError, ValueError, struct.error, zlib.error) as exc:
        raise InputError(f"cannot recover {part}: {type(exc).__name__}: {exc}") from exc
    how = f" (the input ended mid-record: {report.reason})" if report.truncated else ""
    print(f"recovered {report.total} messages on {len(report.messages)} topic(s) into {report.path}{how}")


def summarize_unfinished(part: Path) -> int:
    """The summary of what an unfinished recording (a recorder that was killed) holds, recovered into a
    temporary file; the .part itself is left as it is."""
    with tempfile.TemporaryDirectory(prefix="pg_replay_") as folder:
        recovered = Path(folder) / part.name[: -len(PART_SUFFIX)]
        recover_file(part, recovered)
        print(f"{part} is unfinished; to keep what it holds: ./pg replay --recover {part} OUT.mcap")
        print_summary(recovered)
    return 0


def main(argv: list[str]) -> int:
    args = parse(argv)
    try:
        if args.recover is not None:
            recover_file(Path(args.recover[0]), Path(args.recover[1]))
            if args.file is None:
                return 0
        path = Path(args.file)
        if path.name.endswith(PART_SUFFIX) and path.is_file() and not args.publish and args.layout is None:
            return summarize_unfinished(path)
        check_recording(path)
        types = print_summary(path)
        if args.layout is not None:
            layout = write_layout(path, set(types), Path(args.layout) if args.layout else None)
            print(f"wrote the Foxglove layout {layout} (Foxglove: Layouts > Import from file, then open {path})")
        if args.publish:
            return republish(path, types, args.topics, args.rate, args.wait)
    except InputError as exc:
        print(f"pg replay: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
