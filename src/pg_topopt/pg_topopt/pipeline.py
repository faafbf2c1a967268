"""The topology stage end to end: swept volume → SIMP → refined body with mount → files and checks.

Inputs are in the robot base frame (contacts, normals, contact forces at the grasp) or the flange frame
``tool0`` (skeleton); the design, the files and the result are in the flange frame. Units: metres,
newtons, kilograms, seconds inside; the STL and 3MF files are in millimetres.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh
from threadpoolctl import threadpool_limits

from pg_core.errors import ErrorCode, PgError
from pg_core.params import Params, spec
from pg_core.robot import default_robot
from pg_core.scene import Scene
from pg_core.transforms import invert, transform_points, transform_vectors
from pg_topopt import export, mount, refine, simp, swept

GRAVITY = 9.81  # m/s²
BYTES_PER_VOXEL = 2500  # peak memory per voxel of the design box: 2.1 kB measured (bench/bench_topopt.py)
BASE_BYTES = 3e8  # the imports (numpy, scipy, trimesh, manifold3d, numba, pinocchio): 230 MB measured
GRASP_POSE_TOLERANCE = 1e-3  # m (and rad): the last keyframe must put the flange where the scene's grasp has it


@dataclass
class GripperResult:
    """The designed gripper (flange frame ``tool0``, metres) and the record of how it was made."""

    mesh: trimesh.Trimesh | None
    pads: trimesh.Trimesh | None
    paths: dict[str, Path] = field(default_factory=dict)
    mass_kg: float = 0.0
    volume_m3: float = 0.0
    voxel: float = 0.0
    bbox: np.ndarray | None = None  # (2, 3) m
    grid_shape: tuple[int, int, int] = (0, 0, 0)
    active_voxels: int = 0  # of the grid, those the optimiser may fill
    dofs: int = 0
    iterations: int = 0
    seconds_per_solve: float = 0.0
    solve_seconds: list[float] = field(default_factory=list)
    cg_iterations: list[int] = field(default_factory=list)
    history: list[tuple[int, float, float, float]] = field(default_factory=list)
    checks: dict = field(default_factory=dict)
    error: str = ""
    stopped: bool = False
    timings: dict[str, float] = field(default_factory=dict)  # s per step
    stages: list = field(default_factory=list)  # (grid shape, DOFs, iterations) per SIMP resolution


def _validate(contacts, normals, forces, keyframes, skeleton, params: Params) -> tuple[np.ndarray, ...]:
    arrays = []
    for name, a, shape in (
        ("contacts", contacts, (3, 3)),
        ("normals", normals, (3, 3)),
        ("contact_forces", forces, (3, 3)),
    ):
        a = np.asarray(a, dtype=float)
        if a.shape != shape or not np.all(np.isfinite(a)):
            raise PgError(
                ErrorCode.BAD_PARAMETER, f"{name} must be 3×3 finite numbers (one row per contact), got shape {a.shape}"
            )
        arrays.append(a)
    kf = np.asarray(keyframes, dtype=float)
    if kf.ndim != 2 or kf.shape[1] != 6 or kf.shape[0] < 2 or not np.all(np.isfinite(kf)):
        raise PgError(
            ErrorCode.BAD_PARAMETER, f"keyframes must be n×6 finite joint values with n ≥ 2, got shape {kf.shape}"
        )
    sk = np.asarray(skeleton, dtype=float)
    if sk.ndim != 3 or sk.shape[0] != 3 or sk.shape[2] != 3 or sk.shape[1] < 2 or not np.all(np.isfinite(sk)):
        raise PgError(
            ErrorCode.BAD_PARAMETER,
            f"skeleton must be 3×m×3 finite points (3 fingers, m ≥ 2 joints), got shape {sk.shape}",
        )
    lo, hi = spec("topopt", "voxel")["range"]
    v = params.topopt.voxel
    if not (lo <= v <= hi):
        raise PgError(
            ErrorCode.BAD_PARAMETER, f"voxel size {v * 1000:.3g} mm is outside [{lo * 1000:g}, {hi * 1000:g}] mm"
        )
    return (*arrays, kf, sk)


def design_box(skeleton: np.ndarray, contacts_f: np.ndarray, spec_m: mount.MountSpec, margin: float, voxel: float):
    """Grid of the design domain: the skeleton, contacts and plate with ``margin``, z ≥ 0 (flange frame)."""
    r = spec_m.diameter / 2
    pts = np.vstack([skeleton.reshape(-1, 3), contacts_f, [[-r, -r, 0.0], [r, r, spec_m.thickness]]])
    lo = pts.min(axis=0) - margin
    hi = pts.max(axis=0) + margin
    lo[2] = 0.0  # nodes on the flange face carry the support
    hi[2] = max(hi[2], spec_m.thickness + voxel)
    shape = tuple(int(n) for n in np.ceil((hi - lo) / voxel - 1e-9).astype(int))
    return swept.VoxelGrid(lo, voxel, shape)


def memory_estimate(shape: tuple[int, int, int]) -> float:
    """Bytes the stage needs for a design box of ``shape`` voxels."""
    return BASE_BYTES + float(np.prod(shape)) * BYTES_PER_VOXEL


def segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) from (…, 3) points to the segment a–b."""
    ab = b - a
    t = np.clip(((points - a) @ ab) / max(float(ab @ ab), 1e-30), 0.0, 1.0)
    return np.linalg.norm(points - a - t[..., None] * ab, axis=-1)


def skeleton_mask(centres: np.ndarray, skeleton: np.ndarray, radius: float) -> np.ndarray:
    """Voxels whose centre is within ``radius`` of a finger segment."""
    out = np.zeros(centres.shape[:-1], dtype=bool)
    for finger in skeleton:
        for a, b in itertools.pairwise(finger):
            out |= segment_distance(centres, a, b) <= radius
    return out


def _nearest_voxel(centres: np.ndarray, allowed: np.ndarray, p: np.ndarray) -> tuple[int, int, int] | None:
    idx = np.argwhere(allowed)
    if len(idx) == 0:
        return None
    d = np.linalg.norm(centres[allowed] - p, axis=1)
    return tuple(idx[int(np.argmin(d))])


def build_domain(
    grid: swept.VoxelGrid,
    void: np.ndarray,
    skeleton: np.ndarray,
    contacts_f: np.ndarray,
    loads_f: np.ndarray,
    spec_m: mount.MountSpec,
    skeleton_radius: float,
) -> simp.Domain:
    """SIMP domain: active = not forced void; solid = dilated skeleton, plate and contact voxels; support =
    flange-face nodes of the plate; loads at the contacts."""
    c = grid.centres()
    active = ~void
    # At least half a voxel diagonal, so that the dilated fingers form a face-connected chain of voxels.
    radius = max(skeleton_radius, 0.87 * grid.voxel)
    solid = (skeleton_mask(c, skeleton, radius) | mount.plate_mask(c, spec_m)) & active
    for p in contacts_f:  # the load sits on material
        v = _nearest_voxel(c, active, p)
        if v is not None:
            solid[v] = True
    n = np.array(grid.shape) + 1
    nodes = grid.origin + grid.voxel * np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), axis=-1)
    fixed = mount.support_mask(nodes, spec_m, tol=grid.voxel / 4)
    return simp.Domain(grid.voxel, grid.origin.copy(), active, solid, fixed, contacts_f, loads_f)


def design_gripper(
    scene: Scene,
    contacts: np.ndarray,
    normals: np.ndarray,
    contact_forces: np.ndarray,
    keyframes: np.ndarray,
    skeleton: np.ndarray,
    params: Params,
    out_dir: str | Path,
    progress: simp.Progress | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> GripperResult:
    """Design the gripper for one grasp and trajectory and write its files to ``out_dir``.

    ``contacts``/``normals`` (3, 3): base frame at the grasp; ``contact_forces`` (3, 3): force the gripper
    exerts on the object, N per N of object weight (base frame); ``keyframes`` (n, 6) rad, approach first,
    grasp last; ``skeleton`` (3, m, 3): flange frame, m. Raises :class:`PgError` for invalid input or a
    domain over the memory budget. When ``should_stop()`` turns true the optimisation ends early: the
    result then holds the unrefined surface of the best design so far, no files, ``stopped`` set.
    """
    with threadpool_limits(limits=1, user_api="blas"):  # idle BLAS threads would starve the numba kernels
        return _design(
            scene, contacts, normals, contact_forces, keyframes, skeleton, params, Path(out_dir), progress, should_stop
        )


def _design(scene, contacts, normals, contact_forces, keyframes, skeleton, params, out_dir, progress, should_stop):
    topopt = params.topopt
    t0 = time.perf_counter()
    timings: dict[str, float] = {}
    contacts, normals, contact_forces, keyframes, skeleton = _validate(
        contacts, normals, contact_forces, keyframes, skeleton, params
    )
    robot = default_robot()
    T_grasp = robot.fk(keyframes[-1])
    gap = float(np.linalg.norm(T_grasp[:3, 3] - scene.T_base_flange[:3, 3]))
    turn = float(np.arccos(np.clip((np.trace(T_grasp[:3, :3].T @ scene.T_base_flange[:3, :3]) - 1) / 2, -1.0, 1.0)))
    if gap > GRASP_POSE_TOLERANCE or turn > GRASP_POSE_TOLERANCE:
        raise PgError(
            ErrorCode.BAD_PARAMETER,
            f"the last keyframe puts the flange {gap * 1000:.1f} mm and {np.degrees(turn):.2f}° away from the scene's "
            "grasp pose",
        )
    spec_m = mount.MountSpec.from_params(topopt)
    T_flange_base = invert(scene.T_base_flange)
    contacts_f = transform_points(T_flange_base, contacts)
    # The object pushes on the gripper with the opposite of the force the gripper exerts on it.
    loads_f = -transform_vectors(T_flange_base, contact_forces) * topopt.object_mass * GRAVITY
    grid = design_box(skeleton, contacts_f, spec_m, topopt.margin, topopt.voxel)
    need = memory_estimate(grid.shape)
    if need > topopt.memory_budget:
        raise PgError(
            ErrorCode.DOMAIN_TOO_LARGE,
            f"design box {grid.shape[0]}×{grid.shape[1]}×{grid.shape[2]} voxels of {topopt.voxel * 1000:g} mm "
            "needs about "
            f"{need / 1e9:.2f} GB, over the memory budget of {topopt.memory_budget / 1e9:.2f} GB",
        )

    # Swept volume: samples close enough for the voxels (half a voxel) and for the exact cut (2× tolerance).
    t = time.perf_counter()
    hull = scene.mesh.convex_hull.vertices
    step = min(topopt.voxel / 2, max(2 * topopt.swept_tolerance, 1e-4))
    traj = swept.sample_trajectory(keyframes, hull, step, robot)
    T_fo = traj.T_flange_object(scene.T_base_object)
    # The grid reaches as far as any later "near the object" test looks (refine: 2 voxels + the pads).
    sdf = swept.object_sdf(
        scene.mesh_object, min(topopt.voxel / 2, 0.001), pad=3 * topopt.voxel + topopt.contact_sphere_radius
    )
    void = (
        swept.object_swept(grid, sdf, T_fo)
        | swept.floor_swept(grid, traj.T_base_flange, scene.floor_z)
        | swept.behind_flange(grid)
        | mount.clearance_mask(grid.centres(), spec_m, grow=topopt.voxel / 2)
    )
    domain = build_domain(grid, void, skeleton, contacts_f, loads_f, spec_m, topopt.skeleton_radius)
    timings["swept"] = time.perf_counter() - t

    t = time.perf_counter()
    try:
        res = simp.optimize(domain, simp.SimpSettings.from_params(topopt), progress, should_stop)
    except ValueError as exc:
        raise PgError(ErrorCode.TOPOLOGY_FAILED, f"topology optimisation failed: {exc}") from exc
    timings["simp"] = time.perf_counter() - t
    out = GripperResult(
        mesh=None,
        pads=None,
        voxel=topopt.voxel,
        grid_shape=grid.shape,
        active_voxels=int(domain.active.sum()),
        dofs=res.stages[-1][1] if res.stages else 0,
        iterations=res.iterations,
        seconds_per_solve=float(np.mean(res.solve_seconds)) if res.solve_seconds else 0.0,
        solve_seconds=res.solve_seconds,
        cg_iterations=res.cg_iterations,
        history=res.history,
        stopped=res.stopped,
        timings=timings,
        stages=res.stages,
    )
    if res.stopped:
        out.mesh = refine.density_surface(res.density, grid.origin, grid.voxel)
        out.error = f"stopped after {res.iterations} iterations: unrefined surface of the best design so far"
        timings["total"] = time.perf_counter() - t0
        return out

    t = time.perf_counter()
    try:
        ref = refine.refine(
            res.density,
            grid.origin,
            grid.voxel,
            contacts_f,
            topopt.contact_sphere_radius,
            skeleton,
            topopt.skeleton_radius,
            spec_m, scene.mesh_object,
            sdf, T_fo, traj.T_base_flange, scene.floor_z, topopt.swept_tolerance,
        )  # fmt: skip
    except ValueError as exc:
        raise PgError(ErrorCode.TOPOLOGY_FAILED, f"refinement failed: {exc}") from exc
    if ref.body.is_empty():
        raise PgError(ErrorCode.TOPOLOGY_FAILED, "the refined body is empty")
    body = refine.to_trimesh(ref.body)
    spheres = refine.contact_spheres(contacts_f, topopt.contact_sphere_radius)
    pads = refine.to_trimesh(ref.body ^ spheres)
    rest = refine.to_trimesh(ref.body - spheres)
    timings["refine"] = time.perf_counter() - t

    t = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    out.paths = {
        "stl": export.write_stl_mm(body, out_dir / "gripper.stl", "body"),
        "pads_stl": export.write_stl_mm(pads, out_dir / "gripper_pads.stl", "contact pads"),
        "3mf": export.write_3mf_mm(rest, pads, out_dir / "gripper.3mf"),
    }
    props = export.mass_properties(body, topopt.density)
    out.mesh, out.pads = body, pads
    out.mass_kg, out.volume_m3, out.bbox = props.mass_kg, props.volume_m3, props.bbox
    timings["export"] = time.perf_counter() - t

    # The check samples the trajectory twice as densely as the cut did, at the poses near the body.
    t = time.perf_counter()
    check_traj = swept.sample_trajectory(keyframes, hull, step / 2, robot)
    T_check = check_traj.T_flange_object(scene.T_base_object)
    near = refine.near_samples(np.asarray(body.vertices), sdf, T_check, 2 * sdf.spacing)
    out.checks = export.check_design(
        body, contacts_f, scene.mesh_object, sdf, T_check[near], topopt.swept_tolerance, spec_m
    )
    out.checks["stl_printable"] = export.stl_is_printable(out.paths["stl"])
    out.checks["pieces_after_booleans"] = ref.pieces
    out.checks["load_offsets_m"] = [float(x) for x in (res.load_offsets if res.load_offsets is not None else [])]
    required = ("watertight", "single_body", "touches_contacts", "within_tolerance", "holes_clear", "stl_printable")
    out.checks["ok"] = all(out.checks[k] for k in required)
    failed = [k for k in required if not out.checks[k]]
    if failed:
        out.error = "checks failed: " + ", ".join(_failed_check_text(k, out.checks, topopt) for k in failed)
    timings["check"] = time.perf_counter() - t
    timings["total"] = time.perf_counter() - t0
    return out


def _failed_check_text(name: str, checks: dict, topopt) -> str:
    """A failed check with the figures that failed it (mm), for the error message."""
    if name == "touches_contacts":
        gaps = ", ".join(f"{1000 * d:.2f}" for d in checks["contact_distance_m"])
        return f"touches_contacts (contacts {gaps} mm from the body, limit {1000 * export.TOUCH:g} mm)"
    if name == "within_tolerance":
        return (
            f"within_tolerance (cuts {1000 * checks['max_intrusion_m']:.2f} mm into the object, "
            f"allowed {1000 * topopt.swept_tolerance:.2f} mm)"
        )
    return name
