"""GC candidate generation: sample, keep the stable and reachable GCs, rank them.

``generate_candidates(scene, params)`` runs the paper's stage "GC Candidates Generation" on a
:class:`pg_core.scene.Scene`. Everything is in the robot base frame (Z up, floor ``z = scene.floor_z``,
gravity -Z), metres; forces are newtons per newton of object weight.

Steps (timed separately): ``freespace`` (voxel grid and shortest paths from the flange origin, FFO, kept as
far from the object and the floor as pg_traj keeps its fingers, see :class:`pg_grasp.sampling.FingerModel`),
``sampling`` (surface points; drop those near the floor, those with no finger tip on pg_traj's collision
surface clear of the floor, and those whose tip is not joined to the FFO), ``stability`` (random
triples of the points kept, partial force closure), ``reachability`` (contact-breaking motion),
``ranking`` (partial minimum wrench, finger length, Pareto fronts, contact forces of the returned GCs).
A grasp given by hand (``scene.contacts_object``) replaces the sampling and the draws by that one GC, held to
the same filters and checks (:mod:`pg_grasp.given`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import trimesh

from pg_core.errors import ErrorCode, PgError
from pg_core.freespace import SourceField
from pg_core.params import GraspParams, ParamError, params_from_dict
from pg_core.scene import Scene
from pg_core.transforms import transform_points
from pg_grasp.given import check_reachable_contacts, surface_contacts
from pg_grasp.ranking import finger_lengths, rank_candidates
from pg_grasp.reachability import reachability
from pg_grasp.sampling import (
    ContactMasks,
    FingerModel,
    SurfacePoints,
    TripleSampler,
    contact_filter,
    sample_surface,
)
from pg_grasp.stability import (
    contact_forces,
    contact_wrenches,
    gravity_target,
    least_norm_coefficients,
    partial_min_wrench,
    stable_mask,
    supporting,
)

# The path grid extends this far (m), and at least PATH_MARGIN_VOXELS voxels, beyond the object and the FFO.
PATH_MARGIN = 0.01
PATH_MARGIN_VOXELS = 3
# Default path voxel: this fraction of the shortest side of the object's bounding box (the authors' choice).
PATH_VOXEL_FRACTION = 1.0 / 50.0
# Partial minimum wrench (per N of weight) at or below which a stable GC counts as fragile (ranked last):
# above round-off of the hull distances, far below any disturbance that matters.
FRAGILE_WRENCH = 1e-9
# GCs per chunk of the slower loops, between which progress is reported and cancellation checked.
CHUNK = 250

Progress = Callable[[str, float], None]
ShouldStop = Callable[[], bool]


@dataclass
class GraspCandidate:
    """One ranked GC. Base frame, metres; forces in N per N of object weight."""

    contacts: np.ndarray  # (3, 3) contact points
    normals: np.ndarray  # (3, 3) outward unit normals of the object at the contacts
    stable: bool
    partial_min_wrench: float  # per N of weight, torque / torque_scale; inf = force closure
    finger_length: float  # m, longest of the paths from the FFO to the three finger tips
    rank: int  # 0 = best
    front: int  # Pareto front, 0 = non-dominated
    contact_forces: np.ndarray  # (3, 3) force applied to the object at each contact (least-norm solution)


@dataclass
class CandidateSet:
    """The ranked candidates (best first, at most ``max_returned``), the counts per step and the timings.

    ``counts``: ``points`` sampled, ``points_above_floor``, ``points_off_bolts`` (outside the bolt columns at the
    grasp), ``points_with_tip`` (a finger tip on pg_traj's
    collision surface, above the floor), ``points_connected`` (that tip to the FFO), ``points_supporting`` (of
    those, on a surface facing down: a GC needs one), ``sampled`` (GCs drawn, each with a supporting point),
    ``stable``, ``reachable``, ``robust`` (reachable with a partial minimum wrench above
    ``FRAGILE_WRENCH``; the fragile rest are ranked after them, see :mod:`pg_grasp.ranking`), ``returned``.
    ``timing_s``: seconds per step and ``total``. ``info``: the derived settings used (``torque_scale`` m,
    ``path_voxel`` m, ``center_mass`` base frame, ``finger``: the finger model's fields, m).
    """

    candidates: list[GraspCandidate]
    counts: dict[str, int]
    timing_s: dict[str, float]
    info: dict[str, object] = field(default_factory=dict)


def validated(params: GraspParams) -> GraspParams:
    """``params`` checked against the ranges of :mod:`pg_core.params`; PgError(BAD_PARAMETER) otherwise."""
    if not isinstance(params, GraspParams):
        raise PgError(ErrorCode.BAD_PARAMETER, f"grasp parameters must be GraspParams, got {type(params).__name__}")
    try:
        return params_from_dict({"grasp": dataclasses.asdict(params)}).grasp
    except ParamError as exc:
        raise PgError(ErrorCode.BAD_PARAMETER, str(exc)) from exc


def _contact_points(
    mesh: trimesh.Trimesh,
    scene: Scene,
    p: GraspParams,
    finger: FingerModel,
    field: SourceField,
    rng: np.random.Generator,
) -> tuple[SurfacePoints, ContactMasks]:
    """Surface points and their filter masks, drawn in batches of ``p.n_points`` until that many pass the
    contact filter or ``p.point_batches`` batches are drawn (the authors' "draw seeds in batches until enough
    survive": one batch leaves 55-80 % of its points on the evaluation set, and objects whose contacts are in
    a cavity need the ones a single batch misses)."""
    parts: list[tuple[SurfacePoints, ContactMasks]] = []
    kept = 0
    for _ in range(p.point_batches):
        batch = sample_surface(mesh, p.n_points, rng)
        masks = contact_filter(
            batch, mesh, scene.floor_z, p.contact_floor_clearance, finger, field, scene.T_base_flange
        )
        parts.append((batch, masks))
        kept += int(masks.connected.sum())
        if kept >= p.n_points:
            break

    def joined(kind: type, i: int):
        return kind(*(np.concatenate([getattr(part[i], f.name) for part in parts]) for f in dataclasses.fields(kind)))

    return joined(SurfacePoints, 0), joined(ContactMasks, 1)


def validated_finger(finger: FingerModel) -> FingerModel:
    """``finger`` checked against the ranges of the trajectory parameters it comes from; PgError(BAD_PARAMETER)
    otherwise."""
    if not isinstance(finger, FingerModel):
        raise PgError(ErrorCode.BAD_PARAMETER, f"the finger model must be a FingerModel, got {type(finger).__name__}")
    try:
        params_from_dict({"traj": {"offset": finger.offset, "skeleton_floor_clearance": finger.floor_clearance}})
    except ParamError as exc:
        raise PgError(ErrorCode.BAD_PARAMETER, f"finger model: {exc}") from exc
    for name in ("clearance", "floor_gap", "bolt_circle", "bolt_keep_out"):
        value = getattr(finger, name)
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
            raise PgError(ErrorCode.BAD_PARAMETER, f"finger model: {name} must be a length ≥ 0 m, got {value!r}")
    return finger


class _Steps:
    """Timing, progress and cancellation of the pipeline's steps."""

    def __init__(self, progress: Progress | None, should_stop: ShouldStop | None) -> None:
        self.progress = progress
        self.should_stop = should_stop
        self.timing: dict[str, float] = {}
        self._name = ""
        self._t = 0.0

    def start(self, name: str) -> None:
        self.check()
        self._name, self._t = name, time.perf_counter()
        self.report(0.0)

    def done(self) -> None:
        self.timing[self._name] = time.perf_counter() - self._t
        self.report(1.0)

    def report(self, fraction: float) -> None:
        if self.progress is not None:
            self.progress(self._name, float(fraction))

    def check(self) -> None:
        if self.should_stop is not None and self.should_stop():
            raise PgError(
                ErrorCode.CANCELED, f"candidate generation canceled{' during ' + self._name if self._name else ''}"
            )

    def chunked(self, fn: Callable[[slice], np.ndarray], n: int) -> np.ndarray:
        """``fn`` over slices of ``range(n)``, concatenated, reporting progress and checking cancellation."""
        parts = []
        for lo in range(0, n, CHUNK):
            self.check()
            parts.append(fn(slice(lo, min(lo + CHUNK, n))))
            self.report(min(lo + CHUNK, n) / n)
        return np.concatenate(parts) if parts else np.zeros(0)


def bounding_radius(vertices: np.ndarray, centre: np.ndarray) -> float:
    """Largest distance (m) from ``centre`` to the object's vertices: the default torque scale."""
    return float(np.linalg.norm(vertices - centre, axis=1).max())


def _torque_scale(p: GraspParams, mesh: trimesh.Trimesh, com: np.ndarray) -> float:
    """``p.torque_scale`` (m), or the object's bounding radius about its centre of mass when that is 0."""
    return p.torque_scale if p.torque_scale > 0 else bounding_radius(mesh.vertices, com)


def generate_candidates(
    scene: Scene,
    params: GraspParams,
    finger: FingerModel | None = None,
    progress: Progress | None = None,
    should_stop: ShouldStop | None = None,
) -> CandidateSet:
    """Ranked GC candidates for ``scene`` (see the module docstring).

    ``finger``: the finger the trajectory stage will build (:class:`pg_grasp.sampling.FingerModel`: the
    collision offset, the floor clearance of its tip, how its path keeps clear and the bolt columns it keeps
    out of, metres); build it with ``FingerModel.from_params(params.traj, params.topopt)`` from the same
    request's parameters. A contact is kept only when such a finger can end at it, and finger lengths run to
    its tips. None: ``FingerModel()``, the defaults of ``Params().traj`` and ``Params().topopt``.

    ``params.n_candidates`` GCs are drawn. With ``params.min_stable`` > 0, further batches of that size are
    drawn (never repeating a triple) while fewer than that many GCs are stable, up to ``params.max_draws`` in
    all: the authors' "collect GCs until enough pass" for objects whose stable grasps are rare (a hole, a
    handle), where 3000 uniform draws may hold none.

    Raises PgError: BAD_PARAMETER, DEGENERATE_MESH (no volume, so no centre of mass), NO_STABLE_CANDIDATE,
    NO_REACHABLE_CANDIDATE (with the counts in the message), CANCELED.
    """
    p = validated(params)
    finger = validated_finger(FingerModel() if finger is None else finger)
    min_stable, max_draws = p.min_stable, p.max_draws
    steps = _Steps(progress, should_stop)
    t_total = time.perf_counter()
    mesh = scene.mesh
    if not mesh.volume > 0:
        raise PgError(ErrorCode.DEGENERATE_MESH, f"the object encloses no volume ({mesh.volume:.3g} m³)")
    com = np.asarray(mesh.center_mass, dtype=float)
    g = scene.gravity_dir
    ffo = scene.ffo
    rng_points, rng_triples, rng_reach = (np.random.default_rng(s) for s in np.random.SeedSequence(p.seed).spawn(3))
    counts: dict[str, int] = {}

    steps.start("freespace")
    sides = mesh.bounds[1] - mesh.bounds[0]
    voxel = p.path_voxel if p.path_voxel > 0 else PATH_VOXEL_FRACTION * float(sides.min())
    space = finger.free_space(mesh, scene.floor_z, voxel, max(PATH_MARGIN, PATH_MARGIN_VOXELS * voxel), ffo[None])
    field_ffo = space.from_source(ffo)
    steps.done()
    if scene.contacts_object is not None:
        candidate_set = _given_candidate(scene, mesh, com, p, finger, steps, field_ffo, rng_reach)
        candidate_set.info["path_voxel"] = space.voxel
        candidate_set.timing_s["total"] = time.perf_counter() - t_total
        return candidate_set

    steps.start("sampling")
    samples, masks = _contact_points(mesh, scene, p, finger, field_ffo, rng_points)
    points = samples.subset(masks.connected)
    tips = masks.tips[masks.connected]
    n_above, n_off, n_tipped = (int(m.sum()) for m in (masks.above_floor, masks.off_bolts, masks.tipped))
    counts.update(
        points=len(samples),
        points_above_floor=n_above,
        points_off_bolts=n_off,
        points_with_tip=n_tipped,
        points_connected=len(points),
    )
    if len(points) < 3:
        counts.update(sampled=0, stable=0, reachable=0)
        raise PgError(
            ErrorCode.NO_STABLE_CANDIDATE,
            f"only {len(points)} of {len(samples)} surface points can be contacts ({n_above} lie "
            f"{p.contact_floor_clearance} m above the floor, {n_off} of those lie {finger.bolt_keep_out:.4f} m off the "
            f"flange's bolt axes, {n_tipped} of those have a finger tip on the "
            f"{finger.offset} m offset surface {finger.floor_clearance} m above the floor, {len(points)} of those "
            f"tips are joined to the flange keeping {finger.offset + finger.clearance:.4f} m from the object): "
            f"no GC of 3 points; {_counts_text(counts)}",
        )
    steps.done()

    steps.start("stability")
    torque_scale = _torque_scale(p, mesh, com)
    target = gravity_target(g)
    # A triple without a supporting contact is never stable: none is drawn.
    support = supporting(points.normals, g)
    counts["points_supporting"] = int(support.sum())
    if not support.any():
        counts.update(sampled=0, stable=0, reachable=0)
        raise PgError(
            ErrorCode.NO_STABLE_CANDIDATE,
            f"no GC is stable under gravity: none of the {len(points)} contact points lies on a surface facing "
            f"down, the only ones that can carry the weight (sides and tops have no friction); {_counts_text(counts)}",
        )
    sampler = TripleSampler(len(points), rng_triples, support)
    budget = max(max_draws, p.n_candidates)
    found: list[np.ndarray] = []
    while sampler.drawn < budget:
        batch = sampler.draw(min(p.n_candidates, budget - sampler.drawn))
        if len(batch) == 0:  # every triple of the points (with a supporting one) has been drawn
            break
        w = contact_wrenches(points.points[batch], points.normals[batch], com, p.mu, g, p.cone_sides, torque_scale)
        found.append(batch[steps.chunked(lambda s, w=w: stable_mask(w[s], target)[0], len(batch)).astype(bool)])
        if sum(map(len, found)) >= min_stable:
            break
    triples = np.concatenate(found) if found else np.zeros((0, 3), dtype=np.int64)
    counts["sampled"] = sampler.drawn
    counts["stable"] = len(triples)
    steps.done()
    if len(triples) == 0:
        counts["reachable"] = 0
        raise PgError(ErrorCode.NO_STABLE_CANDIDATE, f"no GC is stable under gravity; {_counts_text(counts)}")
    contacts, normals = points.points[triples], points.normals[triples]
    wrenches = contact_wrenches(contacts, normals, com, p.mu, g, p.cone_sides, torque_scale)

    steps.start("reachability")
    idx = np.flatnonzero(_reachable(contacts, normals, p, rng_reach))
    counts["reachable"] = len(idx)
    steps.done()
    if len(idx) == 0:
        raise PgError(ErrorCode.NO_REACHABLE_CANDIDATE, f"no stable GC is reachable; {_counts_text(counts)}")

    steps.start("ranking")
    wrench = steps.chunked(lambda s: partial_min_wrench(wrenches[idx[s]], target), len(idx))
    steps.check()
    length = finger_lengths(field_ffo, tips, triples[idx])
    counts["robust"] = int((wrench > FRAGILE_WRENCH).sum())
    order, front = rank_candidates(wrench, length, FRAGILE_WRENCH)
    order = order[: p.max_returned]
    top = idx[order]
    _, k = least_norm_coefficients(wrenches[top], target)
    forces = contact_forces(k, normals[top], p.mu, g, p.cone_sides)
    steps.done()

    candidates = [
        GraspCandidate(
            contacts=contacts[t].copy(),
            normals=normals[t].copy(),
            stable=True,
            partial_min_wrench=float(wrench[o]),
            finger_length=float(length[o]),
            rank=r,
            front=int(front[o]),
            contact_forces=forces[r],
        )
        for r, (t, o) in enumerate(zip(top, order))
    ]
    counts["returned"] = len(candidates)
    steps.timing["total"] = time.perf_counter() - t_total
    info = {
        "torque_scale": torque_scale,
        "path_voxel": space.voxel,
        "center_mass": com.tolist(),
        "finger": dataclasses.asdict(finger),
    }
    return CandidateSet(candidates, counts, steps.timing, info)


def _reachable(contacts: np.ndarray, normals: np.ndarray, p: GraspParams, rng: np.random.Generator) -> np.ndarray:
    """(M,) bool: which GCs (contacts and outward normals (M, 3, 3), base frame) have a contact-breaking motion
    within ``p.theta_max_deg`` (:func:`pg_grasp.reachability.reachability` at the stage's settings)."""
    found = reachability(
        contacts,
        normals,
        math.radians(p.theta_max_deg),
        starts=p.reach_starts,
        iterations=p.reach_iters,
        tol=p.reach_tol,
        rng=rng,
    )
    return found.reachable


def _given_candidate(
    scene: Scene,
    mesh: trimesh.Trimesh,
    com: np.ndarray,
    p: GraspParams,
    finger: FingerModel,
    steps: _Steps,
    field_ffo: SourceField,
    rng_reach: np.random.Generator,
) -> CandidateSet:
    """The one GC of a grasp given by hand (``scene.contacts_object``, see :mod:`pg_grasp.given`): its contacts
    on the surface, through the sampler's contact filters, stable and reachable, with its wrench, finger length
    and contact forces as a sampled GC gets them."""
    g = scene.gravity_dir
    steps.start("sampling")
    given = surface_contacts(mesh, transform_points(scene.T_base_object, scene.contacts_object))
    floor_clearance = p.contact_floor_clearance
    masks = contact_filter(given, mesh, scene.floor_z, floor_clearance, finger, field_ffo, scene.T_base_flange)
    check_reachable_contacts(given, masks, scene.floor_z, floor_clearance, finger)
    steps.done()

    steps.start("stability")
    torque_scale = _torque_scale(p, mesh, com)
    target = gravity_target(g)
    contacts, normals = given.points[None], given.normals[None]
    wrenches = contact_wrenches(contacts, normals, com, p.mu, g, p.cone_sides, torque_scale)
    if not stable_mask(wrenches, target)[0][0]:
        raise PgError(
            ErrorCode.NO_STABLE_CANDIDATE,
            f"the given contacts do not hold the object under gravity at grasp.mu = {p.mu}: no contact forces "
            "within their friction cones balance its weight (one contact must lie on a surface facing down, "
            "and the others keep it from turning)",
        )
    steps.done()

    steps.start("reachability")
    if not _reachable(contacts, normals, p, rng_reach)[0]:
        raise PgError(
            ErrorCode.NO_REACHABLE_CANDIDATE,
            f"no motion of the gripper leaves all three given contacts at once within grasp.theta_max_deg = "
            f"{p.theta_max_deg:g}°: a gripper holding the object there could not be slid in",
        )
    steps.done()

    steps.start("ranking")
    wrench = float(partial_min_wrench(wrenches, target)[0])
    length = float(finger_lengths(field_ffo, masks.tips, np.array([[0, 1, 2]]))[0])
    _, coefficients = least_norm_coefficients(wrenches, target)
    forces = contact_forces(coefficients, normals, p.mu, g, p.cone_sides)
    steps.done()
    candidate = GraspCandidate(
        contacts=given.points.copy(),
        normals=given.normals.copy(),
        stable=True,
        partial_min_wrench=wrench,
        finger_length=length,
        rank=0,
        front=0,
        contact_forces=forces[0],
    )
    names = ("points", "points_above_floor", "points_off_bolts", "points_with_tip", "points_connected")
    counts = dict.fromkeys(names, 3) | {"points_supporting": int(supporting(given.normals, g).sum())}
    counts |= {"sampled": 1, "stable": 1, "reachable": 1, "robust": int(wrench > FRAGILE_WRENCH), "returned": 1}
    info = {"torque_scale": torque_scale, "center_mass": com.tolist(), "finger": dataclasses.asdict(finger)}
    return CandidateSet([candidate], counts | {"given": 1}, steps.timing, info | {"given": True})


def _counts_text(counts: dict[str, int]) -> str:
    return ", ".join(f"{k} {v}" for k, v in counts.items())
