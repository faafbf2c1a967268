"""Command-line options that describe an object and parameter overrides (shared by the CLI commands)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pg_core.errors import ErrorCode, PgError
from pg_core.params import ParamError, Params, load_params
from pg_core.transforms import xyzrpy_to_matrix
from pg_msgs.msg import ObjectSpec
from pg_ros.convert import object_spec


def add_object_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("mesh", help="object mesh file (STL, OBJ, PLY, OFF, GLB) or CAD part (STEP: .step, .stp)")
    parser.add_argument(
        "--pose",
        nargs=6,
        type=float,
        metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
        help="object pose in the robot base frame (metres, radians); default: on the floor in front of the flange",
    )
    parser.add_argument(
        "--units",
        default="auto",
        choices=["auto", "m", "cm", "mm", "in"],
        help="unit of the mesh (not needed for STEP, which declares its own unit: the file's declaration wins)",
    )
    parser.add_argument("--up", default="z", choices=["z", "y"], help="axis that points up in the file")
    parser.add_argument("--rest-pose", action="store_true", help="put the object in its most stable resting pose")
    parser.add_argument("--down", action="store_true", help="grasp from above (tool axis pointing down)")
    parser.add_argument(
        "--contacts",
        type=Path,
        metavar="FILE",
        help="grasp at these three points instead of sampled ones: a text file of three lines 'x y z' (or a JSON "
        "list of three [x, y, z]), in the mesh's own frame and unit; normals are taken from the mesh",
    )
    parser.add_argument("--params", type=Path, help="ROS params YAML (default: the workspace's config/params.yaml)")
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override one parameter, e.g. --set grasp.mu=0.3 (repeatable)",
    )


def overrides(args: argparse.Namespace) -> dict[str, Any]:
    """``--set`` pairs as a dict (values parsed as YAML scalars/lists); raises ParamError on bad syntax."""
    out: dict[str, Any] = {}
    for item in args.set:
        if "=" not in item:
            raise ParamError(f"--set expects NAME=VALUE, got '{item}'")
        name, value = item.split("=", 1)
        out[name.strip()] = yaml.safe_load(value)
    return out


def cli_params(args: argparse.Namespace) -> Params:
    """The parameters the command runs with: params file, then --set (validated here, before any node call)."""
    return load_params(args.params, overrides(args))


def request_overrides(args: argparse.Namespace, sections: tuple[str, ...]) -> dict[str, Any]:
    """What a request must carry so the node uses the CLI's parameters: with --params every value of the
    file's ``sections`` (a running node may have been started with another file), then --set."""
    out: dict[str, Any] = {}
    if args.params:
        out = {k: v for k, v in cli_params(args).flat().items() if k.split(".", 1)[0] in sections}
    out.update(overrides(args))
    return out


def spec_from_args(args: argparse.Namespace) -> ObjectSpec:
    pose = None
    if args.pose is not None:
        pose = xyzrpy_to_matrix(np.array(args.pose[:3]), np.array(args.pose[3:]))
    return object_spec(
        mesh_path=str(Path(args.mesh).resolve()),
        units="" if args.units == "auto" else args.units,
        pose=pose,
        up=args.up,
        rest=args.rest_pose,
        down=args.down,
        contacts=None if args.contacts is None else read_contacts(args.contacts),
    )


def read_contacts(path: Path) -> np.ndarray:
    """The (3, 3) points of a ``--contacts`` file: three lines of x y z (spaces or commas; ``#`` starts a
    comment) or a JSON list of three [x, y, z]. PgError(BAD_CONTACTS) naming the file when it holds anything
    else; FILE_NOT_FOUND when it cannot be read."""
    try:
        text = Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise PgError(ErrorCode.FILE_NOT_FOUND, f"--contacts {path}: cannot be read ({exc})") from exc
    try:
        if text.lstrip().startswith("["):
            rows = json.loads(text)
        else:
            lines = (line.split("#", 1)[0].replace(",", " ").split() for line in text.splitlines())
            rows = [[float(value) for value in line] for line in lines if line]
        points = np.array(rows, dtype=float)
    except (ValueError, TypeError) as exc:
        raise PgError(ErrorCode.BAD_CONTACTS, f"--contacts {path}: not three points x y z ({exc})") from exc
    if points.shape != (3, 3) or not np.isfinite(points).all():
        raise PgError(
            ErrorCode.BAD_CONTACTS, f"--contacts {path}: expected three finite points x y z, got {points.tolist()}"
        )
    return points
