"""Every tunable of the pipeline: name, default, unit, valid range and meaning.

The defaults are the paper's ("Implementation and Experimental Setup") unless a field says otherwise.
Parameters live in sections (``scene``, ``grasp``, ``traj``, ``topopt``, ``driver``); in a ROS params
YAML they are nested dictionaries under ``ros__parameters`` (ROS flattens them to ``grasp.mu`` etc.),
so the same file feeds the nodes (``--ros-args --params-file``) and the CLI (:func:`load_params`).
All values are SI (metres, radians, newtons, seconds, kilograms) except where the name says ``_deg``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml


class ParamError(ValueError):
    """A parameter is unknown, of the wrong type or out of its range."""


def _p(default: Any, unit: str, lo: float | None = None, hi: float | None = None, doc: str = ""):
    meta = {"unit": unit, "range": (lo, hi), "doc": doc}
    if isinstance(default, list):
        return field(default_factory=lambda: list(default), metadata=meta)
    return field(default=default, metadata=meta)


@dataclass
class SceneParams:
    """Placement of the object and the grasp pose."""

    standoff: float = _p(0.07, "m", 0.0, 1.0, "gap between the flange and the object's nearest face")
    floor_z: float = _p(0.0, "m", -1.0, 1.0, "height of the floor plane in the robot base frame")
    grasp_joints: list = _p(
        [-math.pi / 2, -2.0, -2.0, 4.0, -math.pi / 2, 0.0],
        "rad",
        -2 * math.pi,
        2 * math.pi,
        "grasp keyframe: flange horizontal, about 8.4 cm above the floor, tool axis along +y",
    )
    grasp_joints_down: list = _p(
        [-math.pi / 2, -1.7372, -1.8697, -1.1055, math.pi / 2, 0.0],
        "rad",
        -2 * math.pi,
        2 * math.pi,
        "grasp keyframe with the tool axis pointing down (objects grasped from above)",
    )
    max_extent: float = _p(1.0, "m", 0.001, 10.0, "largest accepted object size (bounding-box diagonal)")
    min_extent: float = _p(0.005, "m", 0.0001, 1.0, "smallest accepted object size")


@dataclass
class GraspParams:
    """GC candidate generation (pg_grasp)."""

    mu: float = _p(0.5, "1", 0.0, 5.0, "base Coulomb friction coefficient")
    cone_sides: int = _p(8, "1", 3, 64, "sides of the polyhedral friction cone")
    n_points: int = _p(1000, "1", 3, 100000, "surface points per batch; batches are drawn until this many pass")
    point_batches: int = _p(10, "1", 1, 1000, "most batches of n_points drawn until n_points pass the contact filter")
    n_candidates: int = _p(3000, "1", 1, 1000000, "random 3-point GCs drawn per batch")
    min_stable: int = _p(30, "1", 0, 1000000, "draw more batches while fewer GCs are stable (0: one)")
    max_draws: int = _p(300000, "1", 0, 100000000, "most GCs drawn in all when collecting stable ones")
    theta_max_deg: float = _p(80.0, "deg", 0.0, 90.0, "largest angle between a contact's escape velocity and normal")
    contact_floor_clearance: float = _p(0.01, "m", 0.0, 1.0, "contacts must lie this far above the floor")
    low_hold_retry: bool = _p(
        True,
        "1",
        None,
        None,
        "when no GC is stable at the default floors and the part's holds lie near the floor, try once more at the "
        "lower contact and skeleton floors they need (pg_grasp.low_holds; recorded under adjustments)",
    )
    torque_scale: float = _p(
        0.0, "m", 0.0, 10.0, "length that turns torque into force in the wrench metric; 0 = object's bounding radius"
    )
    reach_starts: int = _p(8, "1", 1, 1000, "random starts of the reachability gradient search")
    reach_iters: int = _p(500, "1", 1, 100000, "gradient iterations per start")
    reach_tol: float = _p(1e-9, "1", 0.0, 1.0, "loss below which a GC counts as reachable")
    path_voxel: float = _p(
        0.0, "m", 0.0, 0.1, "voxel of the finger-length path search; 0 = 1/50 of the shortest box side"
    )
    max_returned: int = _p(100, "1", 1, 100000, "ranked candidates returned")
    seed: int = _p(0, "1", 0, 2**31 - 1, "random seed")


@dataclass
class TrajParams:
    """Trajectory + skeleton co-optimization (pg_traj)."""

    n_keyframes: int = _p(4, "1", 2, 16, "keyframes n (first approach, last grasp)")
    finger_joints: int = _p(4, "1", 2, 16, "joints m per finger, FFO and contact included")
    finger_joint_bound: float = _p(0.01, "m", 0.0, 0.1, "box bound of each intermediate finger joint")
    keyframe_bounds_deg: list = _p([5.0, 5.0, 5.0, 45.0, 25.0, 90.0], "deg", 0.0, 360.0, "per-joint deviation bound")
    d_sub: float = _p(0.001, "m", 1e-5, 0.1, "max skeleton motion between samples")
    d_lin: float = _p(0.001, "m", 1e-5, 0.1, "linearity tolerance of traced paths")
    floor_clearance: float = _p(0.05, "m", 0.0, 1.0, "h: the FFO must stay this far above the floor")
    skeleton_floor_clearance: float = _p(0.0075, "m", 0.0, 1.0, "skeleton points must stay this far above the floor")
    lambda1: float = _p(1000.0, "1", 0.0, 1e9, "weight of the floor term E_r")
    lambda2: float = _p(1e-6, "1", 0.0, 1e9, "weight of the trajectory regularizer L")
    population: int = _p(10000, "1", 10, 10000000, "CRS2 population")
    rtol: float = _p(1e-6, "1", 0.0, 1.0, "CRS2 relative tolerance on x")
    max_evals: int = _p(300000, "1", 1, 100000000, "evaluation budget per candidate")
    max_time: float = _p(600.0, "s", 0.0, 1e6, "wall-clock budget per candidate; 0 = none")
    successes: int = _p(3, "1", 1, 1000, "stop after this many successful candidates")
    stage_time: float = _p(
        300.0, "s", 0.0, 1e6, "after this long the stage goes on with the successes it has, if any; 0 = no limit"
    )
    tip_search_evals: int = _p(
        20000, "1", 0, 100000000, "budget of the finger-tip pre-search that screens a candidate (0 = none)"
    )
    tip_search_population: int = _p(1000, "1", 10, 10000000, "CRS2 population of the finger-tip pre-search")
    offset: float = _p(0.002, "m", 0.0, 0.05, "outward offset of the object before collision tests")
    arm_clearance: float = _p(0.0, "m", 0.0, 0.5, "minimum distance between the UR5 links and object/floor")
    contact_sweep: float = _p(
        0.0005, "m", 0.0, 0.01, "deepest the object may pass through a contact point on the way in (cuts its pad)"
    )
    threads: int = _p(
        1, "1", 1, 256, "threads evaluating one candidate; more than 1 only where it has the cores to itself"
    )
    seed: int = _p(0, "1", 0, 2**31 - 1, "random seed")


@dataclass
class TopoptParams:
    """Swept volume, SIMP and refinement (pg_topopt)."""

    voxel: float = _p(0.002, "m", 0.0005, 0.02, "voxel edge")
    margin: float = _p(0.03, "m", 0.0, 0.5, "design box margin around the skeleton")
    youngs_modulus: float = _p(2.0e9, "Pa", 1.0, 1e13, "ABS")
    poisson: float = _p(0.35, "1", 0.0, 0.49, "ABS")
    penal: float = _p(3.0, "1", 1.0, 6.0, "SIMP penalization")
    filter_radius: float = _p(1.8, "voxel", 1.0, 10.0, "density filter radius")
    volume_fraction: float = _p(0.1, "1", 0.001, 1.0, "volume fraction of the design domain")
    iterations: int = _p(50, "1", 1, 1000, "optimality-criteria iterations")
    move: float = _p(0.4, "1", 0.0, 1.0, "OC move limit")
    density: float = _p(1040.0, "kg/m^3", 1.0, 30000.0, "printed material density (ABS)")
    object_mass: float = _p(0.2, "kg", 0.0, 1000.0, "mass of the object, for the contact loads")
    contact_sphere_radius: float = _p(0.004, "m", 0.0, 0.05, "sphere added at each contact")
    skeleton_radius: float = _p(0.003, "m", 0.0, 0.05, "dilation of the skeleton kept solid")
    swept_tolerance: float = _p(0.0005, "m", 0.0, 0.01, "allowed cut into the swept volume")
    mount_diameter: float = _p(0.063, "m", 0.01, 0.5, "ISO 9409-1-50-4-M6 plate diameter")
    mount_thickness: float = _p(0.008, "m", 0.001, 0.1, "plate thickness")
    bolt_circle_diameter: float = _p(0.050, "m", 0.01, 0.5, "bolt circle")
    bolt_hole_diameter: float = _p(0.0066, "m", 0.001, 0.05, "M6 clearance hole")
    bolt_head_diameter: float = _p(0.011, "m", 0.001, 0.05, "counterbore for the bolt heads")
    dowel_diameter: float = _p(0.006, "m", 0.001, 0.05, "dowel pin hole")
    memory_budget: float = _p(8.0e9, "B", 1e6, 1e12, "largest memory the solve may use")
    seed: int = _p(0, "1", 0, 2**31 - 1, "random seed")


@dataclass
class DriverParams:
    """Time-parameterization and streaming (driver)."""

    control_rate: float = _p(125.0, "Hz", 1.0, 10000.0, "125 for a UR5 CB3, 500 for a UR5e")
    max_velocity: float = _p(math.pi, "rad/s", 0.0, 10.0, "per joint (ur_description)")
    max_acceleration: float = _p(5.0, "rad/s^2", 0.0, 100.0, "per joint (ur_moveit_config)")
    max_jerk: float = _p(50.0, "rad/s^3", 0.0, 10000.0, "per joint")
    speed_scaling: float = _p(1.0, "1", 0.0, 1.0, "fraction of the limits used")
    lift_height: float = _p(0.10, "m", 0.0, 1.0, "vertical lift after the grasp")
    stale_timeout: float = _p(0.1, "s", 0.001, 10.0, "joint states older than this stop the motion")
    start_tolerance: float = _p(0.01, "rad", 0.0, 1.0, "allowed gap between robot state and plan start")
    output_mode: str = _p("trajectory", "", None, None, "'trajectory' or 'stream'")
    feedback_rate: float = _p(10.0, "Hz", 1.0, 100.0, "feedback of the pick action (phase, progress, elapsed)")
    state_wait: float = _p(2.0, "s", 0.0, 60.0, "a goal waits this long for a fresh joint state before it is refused")
    start_velocity_tolerance: float = _p(
        0.05, "rad/s", 0.0, 10.0, "the robot must be at rest to start: every joint slower than this"
    )
    goal_tolerance: float = _p(0.005, "rad", 0.0, 1.0, "success: the final joint state this close to the plan's end")
    settle_timeout: float = _p(1.0, "s", 0.0, 60.0, "time after the plan's end to come within goal_tolerance")
    sim_latency: float = _p(0.0, "s", 0.0, 1.0, "simulated UR5: its joint states lag the true state by this")
    sim_noise: float = _p(0.0, "rad", 0.0, 0.1, "simulated UR5: standard deviation of the reported positions' noise")
    sim_max_acceleration: float = _p(
        15.0, "rad/s^2", 0.1, 1000.0, "simulated UR5: the arm's own joint acceleration limit (above the plan's)"
    )
    sim_initial_joints: list = _p(
        [-math.pi / 2, -1.6159, -2.1680, 3.7839, -math.pi / 2, 0.0],
        "rad",
        -2 * math.pi,
        2 * math.pi,
        "simulated UR5 start pose: tool0 as at the grasp pose, 10 cm behind (-y) and 10 cm above it",
    )


@dataclass
class VerifyParams:
    """Independent verification of a finished design (orchestrator)."""

    sample_step: float = _p(0.001, "m", 1e-5, 0.05, "largest flange motion between checked trajectory samples")
    surface_samples: int = _p(20000, "1", 100, 10000000, "points sampled on the gripper and object surfaces")
    max_penetration: float = _p(0.001, "m", 0.0, 0.05, "allowed gripper/object interpenetration along the trajectory")
    contact_distance: float = _p(0.001, "m", 0.0, 0.05, "largest gap between a contact and the gripper at the grasp")
    floor_tolerance: float = _p(0.0, "m", 0.0, 0.05, "allowed depth of the gripper below the floor")
    arm_clearance: float = _p(0.0, "m", 0.0, 0.5, "smallest allowed distance of the UR5 links to object and floor")


@dataclass
class SimParams:
    """Physics check of a finished design in MuJoCo (pg_sim.physics): the paper's pickup trials and post-grasp
    roll and tilt tests."""

    trials: int = _p(
        10, "1", 0, 1000, "pickup trials of the physics check (trial 0: the object placed as designed); 0: no check"
    )
    seed: int = _p(0, "1", 0, 2**31 - 1, "random seed of the placement errors")
    place_xy: float = _p(0.003, "m", 0.0, 0.05, "placement error: uniform within +-this in x and in y")
    place_yaw: float = _p(math.radians(3.0), "rad", 0.0, math.pi, "placement error: uniform yaw within +-this")
    tilt_rate: float = _p(0.5, "rad/s", 0.01, 10.0, "rotation rate of the roll and tilt tests (slow: quasi-static)")
    max_angle: float = _p(2 * math.pi, "rad", 0.0, 4 * math.pi, "the roll and tilt tests stop at this angle")
    timestep: float = _p(0.002, "s", 1e-4, 0.01, "MuJoCo time step")
    settle_time: float = _p(
        2.0, "s", 0.1, 10.0, "hold after the lift; success is judged over its last second (the object may reseat first)"
    )
    drift_tolerance: float = _p(
        0.003, "m", 0.0, 0.1, "success: the object moves less than this relative to the gripper while settling"
    )
    leave_distance: float = _p(
        0.05, "m", 0.0001, 1.0, "roll/tilt: the object has left once its centre moved this far in the gripper"
    )
    body_mu: float = _p(0.3, "1", 0.0, 5.0, "friction of the printed body (ABS) on the object")
    floor_mu: float = _p(0.4, "1", 0.0, 5.0, "friction of the floor (table top) on the object")
    object_density: float = _p(
        1240.0, "kg/m^3", 1.0, 30000.0, "object density (PLA) when the record states no topopt.object_mass"
    )
    twin: bool = _p(
        True, "1", None, None, "the simulated arm carries the design's object in MuJoCo during a pick (/pg/object_pose)"
    )
    threads: int = _p(
        2, "1", 1, 64, "trials and post-grasp tests simulated at once (one MuJoCo model copy each; same numbers)"
    )


@dataclass
class Params:
    """All sections together."""

    scene: SceneParams = field(default_factory=SceneParams)
    grasp: GraspParams = field(default_factory=GraspParams)
    traj: TrajParams = field(default_factory=TrajParams)
    topopt: TopoptParams = field(default_factory=TopoptParams)
    driver: DriverParams = field(default_factory=DriverParams)
    verify: VerifyParams = field(default_factory=VerifyParams)
    sim: SimParams = field(default_factory=SimParams)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """Nested plain dict, e.g. for the design record."""
        return dataclasses.asdict(self)

    def flat(self) -> dict[str, Any]:
        """``{"grasp.mu": 0.5, ...}``: the names the ROS nodes declare."""
        return {f"{s}.{k}": v for s, sec in self.to_dict().items() for k, v in sec.items()}


SECTIONS = ("scene", "grasp", "traj", "topopt", "driver", "verify", "sim")


def spec(section: str, name: str) -> dict[str, Any]:
    """Unit, range and doc of one parameter."""
    sec = getattr(Params(), section)
    for f in dataclasses.fields(sec):
        if f.name == name:
            return dict(f.metadata)
    raise ParamError(f"unknown parameter '{section}.{name}'")


def _check(section: str, f: dataclasses.Field, value: Any, default: Any) -> Any:
    name = f"{section}.{f.name}"
    lo, hi = f.metadata["range"]
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ParamError(f"parameter '{name}' must be true or false, got {value!r}")
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not (isinstance(value, int) or (isinstance(value, float) and value.is_integer())):
            raise ParamError(f"parameter '{name}' must be an integer, got {value!r}")
        value = int(value)
    elif isinstance(default, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ParamError(f"parameter '{name}' must be a number, got {value!r}")
        value = float(value)
    elif isinstance(default, list):
        if not isinstance(value, (list, tuple)) or len(value) != len(default):
            raise ParamError(f"parameter '{name}' must be a list of {len(default)} numbers, got {value!r}")
        value = [float(v) for v in value]
    elif isinstance(default, str):
        if not isinstance(value, str):
            raise ParamError(f"parameter '{name}' must be a string, got {value!r}")
        return value
    vals = value if isinstance(value, list) else [value]
    for v in vals:
        if not math.isfinite(v):
            raise ParamError(f"parameter '{name}' must be finite, got {value!r}")
        if (lo is not None and v < lo) or (hi is not None and v > hi):
            raise ParamError(f"parameter '{name}' = {value!r} is outside [{lo}, {hi}] {f.metadata['unit']}")
    return value


def params_from_dict(data: Mapping[str, Any], base: Params | None = None) -> Params:
    """Apply nested ``{section: {name: value}}`` or flat ``{"section.name": value}`` overrides."""
    base = base or Params()
    out = Params(**{s: dataclasses.replace(getattr(base, s)) for s in SECTIONS})
    nested: dict[str, dict[str, Any]] = {}
    for key, value in data.items():
        if "." in key:
            s, n = key.split(".", 1)
            nested.setdefault(s, {})[n] = value
        elif isinstance(value, Mapping):
            nested.setdefault(key, {}).update(value)
        else:
            raise ParamError(f"parameter '{key}' has no section (expected e.g. 'grasp.{key}')")
    for s, values in nested.items():
        if s not in SECTIONS:
            raise ParamError(f"unknown parameter section '{s}'")
        sec = getattr(out, s)
        defaults = getattr(Params(), s)
        fields = {f.name: f for f in dataclasses.fields(sec)}
        for n, v in values.items():
            if n not in fields:
                raise ParamError(f"unknown parameter '{s}.{n}'")
            setattr(sec, n, _check(s, fields[n], v, getattr(defaults, n)))
    if out.driver.output_mode not in ("trajectory", "stream"):
        raise ParamError(
            f"parameter 'driver.output_mode' must be 'trajectory' or 'stream', got {out.driver.output_mode!r}"
        )
    return out


def ros_parameters(doc: Mapping[str, Any]) -> dict[str, Any]:
    """Merge the ``ros__parameters`` of every node entry of a ROS params YAML document."""
    merged: dict[str, Any] = {}
    for node in doc.values():
        if isinstance(node, Mapping) and "ros__parameters" in node:
            for s, values in node["ros__parameters"].items():
                if isinstance(values, Mapping):
                    merged.setdefault(s, {}).update(values)
    return merged


def load_params(path: str | Path | None = None, overrides: Mapping[str, Any] | None = None) -> Params:
    """Read a ROS params YAML (or the defaults when ``path`` is None), then apply ``overrides``."""
    params = Params()
    if path is not None:
        try:
            doc = yaml.safe_load(Path(path).read_text())
        except OSError as exc:
            raise ParamError(f"cannot read params file '{path}': {exc.strerror}") from exc
        except yaml.YAMLError as exc:
            raise ParamError(f"params file '{path}' is not valid YAML: {exc}") from exc
        if not isinstance(doc, Mapping):
            raise ParamError(f"params file '{path}' holds no mapping")
        params = params_from_dict(ros_parameters(doc), params)
    if overrides:
        params = params_from_dict(overrides, params)
    return params


def params_yaml(params: Params | None = None) -> str:
    """The ROS params YAML for ``params`` (every node reads the ``/**`` entry), one commented line per
    parameter with its unit, range and meaning."""
    params = params or Params()
    lines = [
        "# Parameters of every passive-gripper node and of the CLI (generated by `python -m pg_core.params`",
        "# from pg_core/params.py, which holds the defaults, units and ranges; a test keeps the two equal).",
        "/**:",
        "  ros__parameters:",
    ]
    for section in SECTIONS:
        lines.append(f"    {section}:")
        sec = getattr(params, section)
        for f in dataclasses.fields(sec):
            value = yaml.safe_dump(getattr(sec, f.name), default_flow_style=True, width=1000).strip()
            value = value.removesuffix("...").strip()
            lo, hi = f.metadata["range"]
            rng = f" [{lo}, {hi}]" if lo is not None else ""
            lines.append(f"      {f.name}: {value}  # {f.metadata['unit']}{rng}: {f.metadata['doc']}")
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(params_yaml(), end="")
