"""The co-optimization objective E_g + E_t + λ1·E_r + λ2·L (paper, "Co-Optimization of Trajectory and
Gripper Skeleton").

Representation:
- skeleton G: 3 fingers × m joints in the flange frame ``tool0``, joint 0 the flange origin (FFO), joint
  m−1 the finger tip at the contact; the decision vector moves joints 1 … m−2;
- trajectory T: n keyframes × 6 UR5 joint values (rad), linearly interpolated in joint space, keyframe 0
  the approach pose, keyframe n−1 the grasp pose; the decision vector moves keyframes 1 … n−2;
- x = [finger joint offsets (3·(m−2)·3, m, flange frame), keyframe offsets ((n−2)·6, rad)].

Energies (every collision is :mod:`pg_traj.path_collision`'s inside + wrap-around distance, m):
- the trajectory is first cut into pieces that are linear within ``d_lin`` in Cartesian space: a piece is
  halved while a skeleton joint strays more than ``d_lin`` from the straight interpolation of its end
  positions at ¼, ½ or ¾ of it (the straying of any skeleton point is an affine function of the point, so
  its largest value over the skeleton is at a joint);
- E_g: each piece is sampled so that no skeleton joint (hence no skeleton point) moves more than ``d_sub``
  between samples; E_g is the largest, over the samples, of the summed collision of the three finger
  polylines (inside a piece the joint positions are interpolated between its ends, exact to ``d_lin``);
- E_t: each finger is sampled at most ``d_sub`` apart; each sample point traces the polyline through the
  poses of the linear pieces; E_t is the largest collision of these traced paths;
- E_r: the largest depth, over the E_g samples, of the FFO below ``floor_z + floor_clearance`` (the paper's
  term) — and, folded in here, of any skeleton joint below ``floor_z + skeleton_floor_clearance`` (the
  authors' release keeps the skeleton 7.5 mm above the floor); base frame z;
- L: squared norm of the keyframe part of x (rad²).
All samplings are redone at every evaluation, as the segment lengths change with x.

The whole evaluation is one numba kernel (the profile of a numpy version was dominated by per-call
overhead). Most of its samples are far from the object, and a sample's finger polylines and traced paths
cost grid look-ups and ray casts even when they miss: so each linear piece's sweep of each finger segment
(a bilinear patch, which holds both the E_g finger segments and the E_t traced segments of that piece) is
first tested against the culling grid's distance bound (:func:`_mark_patch`), and only the segments it
cannot show to miss the object are evaluated: a polyline's collision is the sum over its runs of marked
segments, since an unmarked segment lies wholly outside; the others have collision exactly 0, so the
value is the one the full evaluation gives (``cull=False``; a test compares both). The rectangles stop
splitting at ``PATCH_MIN``: finer marking costs more than the free segments it spares, each of which the
grid bounds dismiss in a few look-ups (on the hardest evaluation-set candidates, 2 mm -> 10 mm took
8-20 % off an evaluation). Forward kinematics in the kernel uses the same fixed joint placements as
:meth:`pg_core.robot.UR5.fk_batch` (taken from the robot's Pinocchio model); a test keeps them equal.

The marking, the traced paths and the time samples are each dealt out in ``chunks`` interleaved shares,
one per thread (``traj.threads``; numba's ``prange``): the value does not depend on the count. Threads pay
only where a candidate has the cores to itself, since numba's OpenMP workers spin between evaluations.

An evaluation may be given a ``cutoff``: CRS2 discards any trial whose cost is not below its population's
worst, so the optimizer passes that worst (:mod:`pg_traj.crs2`) and the kernel returns as
soon as the terms found so far (each only grows) add up to it. The cheap terms (L, E_r) come first, then
the collision terms in the order that tends to reach the cutoff soonest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from pg_core.params import TrajParams
from pg_core.robot import UR5, default_robot
from pg_traj.path_collision import (
    WORLD_BOX_HI,
    WORLD_BOX_LO,
    WORLD_GRID,
    WORLD_GRID_ORIGIN,
    WORLD_GRID_STEP,
    CollisionWorld,
    collision_scratch,
    point_bound,
    polyline_collision,
)

MAX_PIECES = 4096  # linear pieces of one trajectory (the subdivision stops refining when it is reached)
MAX_DEPTH = 12  # halvings of one keyframe segment
PATCH_MIN = 0.010  # m: a swept patch this small (ball radius) is evaluated segment by segment, not split
PATCH_STACK = 64  # rectangles pending in one patch's subdivision
FREE_EPS = 1e-6  # m: margin of the free-patch test over the rounding of sample positions
MARK_EPS = 1e-6  # fraction: rectangles mark the samples this close past their edges too


def kinematic_chain(robot: UR5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(6, 4, 4) joint placements in their parents, (6,) rotation axes (0/1/2 = x/y/z), (4, 4) tool0 in the
    last joint: the data of :meth:`UR5.fk_batch`, read from the robot's Pinocchio model."""
    model = robot.model
    placements = np.array([model.jointPlacements[j].homogeneous for j in range(1, 7)])
    names = {"JointModelRX": 0, "JointModelRY": 1, "JointModelRZ": 2}
    axes = np.array([names[model.joints[j].shortname()] for j in range(1, 7)], dtype=np.int64)
    tool = np.array(model.frames[robot.flange_id].placement.homogeneous)
    return placements, axes, tool


@nb.njit(cache=True)
def fk(q, placements, axes, tool, out):
    """tool0 in the base frame for joint values ``q`` (6,), written into ``out`` (4, 4)."""
    _fk_into(q, placements, axes, tool, out, np.empty((4, 4)), np.empty((4, 4)))


@nb.njit(cache=True)
def _fk_into(q, placements, axes, tool, out, t, tmp):
    """:func:`fk` with caller-owned (4, 4) scratch ``t`` and ``tmp`` (the kernels call it hundreds of times
    per evaluation). Only rows 0–2 are multiplied: every factor's bottom row is (0, 0, 0, 1), so the
    product's is too, and rows 0–2 do not depend on it."""
    for r in range(3):
        for c in range(4):
            t[r, c] = 1.0 if r == c else 0.0
    for j in range(6):
        # t ← t · placement_j · rotation(axis_j, q_j)
        p = placements[j]
        for r in range(3):
            for c in range(4):
                tmp[r, c] = t[r, 0] * p[0, c] + t[r, 1] * p[1, c] + t[r, 2] * p[2, c] + t[r, 3] * p[3, c]
        cq = math.cos(q[j])
        sq = math.sin(q[j])
        ax = axes[j]
        i1 = (ax + 1) % 3
        i2 = (ax + 2) % 3
        # Rotation about axis ax mixes columns i1 and i2: new_i1 = c·col_i1 + s·col_i2, new_i2 = −s·col_i1 + c·col_i2.
        for r in range(3):
            a = tmp[r, i1]
            b = tmp[r, i2]
            tmp[r, i1] = cq * a + sq * b
            tmp[r, i2] = -sq * a + cq * b
        t, tmp = tmp, t
    for r in range(3):
        for c in range(4):
            out[r, c] = t[r, 0] * tool[0, c] + t[r, 1] * tool[1, c] + t[r, 2] * tool[2, c] + t[r, 3] * tool[3, c]
    out[3, 0], out[3, 1], out[3, 2], out[3, 3] = 0.0, 0.0, 0.0, 1.0


@nb.njit(cache=True, inline="always")
def _apply(t, p, out):
    for r in range(3):
        out[r] = t[r, 0] * p[0] + t[r, 1] * p[1] + t[r, 2] * p[2] + t[r, 3]


@nb.njit(cache=True)
def _joints_at(t, joints, out):
    for i in range(joints.shape[0]):
        _apply(t, joints[i], out[i])


@nb.njit(cache=True)
def _pose_at(keys, s, u, chain_p, chain_a, chain_t, q, out, fk_t, fk_tmp):
    """tool0 (into ``out``) at fraction u of keyframe segment s, q = keys[s] + u·(keys[s+1] − keys[s])."""
    for j in range(6):
        q[j] = keys[s, j] + u * (keys[s + 1, j] - keys[s, j])
    _fk_into(q, chain_p, chain_a, chain_t, out, fk_t, fk_tmp)


@nb.njit(cache=True)
def _stray(pa, pb, p, f):
    """Largest distance of a joint at ``p`` from the point at fraction f of the line pa → pb."""
    worst = 0.0
    for i in range(p.shape[0]):
        d = 0.0
        for k in range(3):
            d += (p[i, k] - (pa[i, k] + f * (pb[i, k] - pa[i, k]))) ** 2
        worst = max(worst, d)
    return math.sqrt(worst)


@nb.njit(cache=True)
def linearize(keys, joints, d_lin, chain_p, chain_a, chain_t):
    """Joint-space poses (K, 6) and their tool0 transforms (K, 4, 4) cutting the keyframe polyline into
    pieces that move every joint of ``joints`` (J, 3, flange frame) along a line within ``d_lin``.

    A piece [u0, u1] of keyframe segment s (pose q(u) = keys[s] + u·(keys[s+1] − keys[s])) is halved
    while a joint at u = ¼, ½ or ¾ of it strays more than ``d_lin`` from the chord. The fractions are
    dyadic, so each pose is computed once: a half's end and middle are its parent's middle and quarter
    point, carried on the stack with the interval.
    """
    n = keys.shape[0]
    nj = joints.shape[0]
    qs = np.empty((MAX_PIECES + 1, 6))
    ts = np.empty((MAX_PIECES + 1, 4, 4))
    fk_t = np.empty((4, 4))
    fk_tmp = np.empty((4, 4))
    q = np.empty(6)
    t_end = np.empty((4, 4))
    t_mid = np.empty((4, 4))
    t_q1 = np.empty((4, 4))
    t_q3 = np.empty((4, 4))
    pa = np.empty((nj, 3))
    pb = np.empty((nj, 3))
    p_tmp = np.empty((nj, 3))
    qs[0] = keys[0]
    _fk_into(keys[0], chain_p, chain_a, chain_t, ts[0], fk_t, fk_tmp)
    k = 1
    size = MAX_DEPTH + 2
    stack_lo = np.empty(size)
    stack_hi = np.empty(size)
    stack_d = np.empty(size, np.int64)
    stack_end = np.empty((size, 4, 4))  # tool0 at the interval's end
    stack_mid = np.empty((size, 4, 4))  # and at its middle
    for s in range(n - 1):
        # Depth-first halving of [0, 1] on keyframe segment s; pieces are emitted left to right.
        stack_lo[0], stack_hi[0], stack_d[0] = 0.0, 1.0, 0
        _pose_at(keys, s, 1.0, chain_p, chain_a, chain_t, q, stack_end[0], fk_t, fk_tmp)
        _pose_at(keys, s, 0.5, chain_p, chain_a, chain_t, q, stack_mid[0], fk_t, fk_tmp)
        top = 1
        while top > 0:
            top -= 1
            u0, u1, depth = stack_lo[top], stack_hi[top], stack_d[top]
            t_end[:, :] = stack_end[top]
            t_mid[:, :] = stack_mid[top]
            _joints_at(ts[k - 1], joints, pa)
            _joints_at(t_end, joints, pb)
            split = depth < MAX_DEPTH and k < MAX_PIECES - 2
            if split:
                span = u1 - u0
                _pose_at(keys, s, u0 + 0.25 * span, chain_p, chain_a, chain_t, q, t_q1, fk_t, fk_tmp)
                _pose_at(keys, s, u0 + 0.75 * span, chain_p, chain_a, chain_t, q, t_q3, fk_t, fk_tmp)
                stray = 0.0
                _joints_at(t_q1, joints, p_tmp)
                stray = max(stray, _stray(pa, pb, p_tmp, 0.25))
                _joints_at(t_mid, joints, p_tmp)
                stray = max(stray, _stray(pa, pb, p_tmp, 0.5))
                _joints_at(t_q3, joints, p_tmp)
                stray = max(stray, _stray(pa, pb, p_tmp, 0.75))
                split = stray > d_lin
            if split:
                um = 0.5 * (u0 + u1)
                # Right half (popped second): ends where this interval ends, middle at its ¾ point.
                stack_lo[top], stack_hi[top], stack_d[top] = um, u1, depth + 1
                stack_end[top] = t_end
                stack_mid[top] = t_q3
                # Left half: ends at this interval's middle, middle at its ¼ point.
                stack_lo[top + 1], stack_hi[top + 1], stack_d[top + 1] = u0, um, depth + 1
                stack_end[top + 1] = t_mid
                stack_mid[top + 1] = t_q1
                top += 2
            else:
                for j in range(6):
                    qs[k, j] = keys[s, j] + u1 * (keys[s + 1, j] - keys[s, j])
                ts[k] = t_end
                k += 1
    return qs[:k], ts[:k]


@nb.njit(cache=True)
def _compose(a, b, out):
    for r in range(4):
        for c in range(4):
            out[r, c] = a[r, 0] * b[0, c] + a[r, 1] * b[1, c] + a[r, 2] * b[2, c] + a[r, 3] * b[3, c]


@nb.njit(cache=True)
def _finger_samples(skel, d_sub):
    """Points (P, 3) along the fingers, flange frame, at most ``d_sub`` apart; the FFO once (point 0).

    Also returns, per finger segment (F, m − 1), the index of its first point and its count ``ns``: the
    segment from joint j to joint j + 1 holds the points at fractions 1/ns … ns/ns of it."""
    nf, m = skel.shape[0], skel.shape[1]
    seg_first = np.empty((nf, m - 1), np.int64)
    seg_n = np.empty((nf, m - 1), np.int64)
    total = 1
    for f in range(nf):
        for j in range(m - 1):
            length = 0.0
            for k in range(3):
                length += (skel[f, j + 1, k] - skel[f, j, k]) ** 2
            length = math.sqrt(length)
            seg_first[f, j] = total
            seg_n[f, j] = max(1, math.ceil(length / d_sub))
            total += seg_n[f, j]
    out = np.empty((total, 3))
    out[0] = skel[0, 0]
    c = 1
    for f in range(nf):
        for j in range(m - 1):
            ns = seg_n[f, j]
            for i in range(1, ns + 1):
                u = i / ns
                for k in range(3):  # scalars: a row expression would allocate temporaries per point
                    out[c, k] = skel[f, j, k] + u * (skel[f, j + 1, k] - skel[f, j, k])
                c += 1
    return out, seg_first, seg_n


@nb.njit(cache=True, inline="always")
def _bilinear(obj_j, s, ia, ib, u, v, k):
    """Coordinate k of the point at fraction v along the segment joint ia → joint ib, at fraction u of
    linear piece s (object frame): the bilinear patch that piece sweeps with that segment."""
    a = obj_j[s, ia, k] + u * (obj_j[s + 1, ia, k] - obj_j[s, ia, k])
    b = obj_j[s, ib, k] + u * (obj_j[s + 1, ib, k] - obj_j[s, ib, k])
    return a + v * (b - a)


@nb.njit(cache=True)
def _mark_patch(obj_j, s, ia, ib, grid, origin, step, box_lo, box_hi, mark_u, n_u, steps, mark_v, v_first, n_v, ffo):
    """Mark what the patch swept by segment ia → ib over linear piece s may make collide.

    The patch is split into rectangles [u0, u1] × [v0, v1]; a rectangle's points lie in the convex hull of
    its four corners (a bilinear patch lies in the hull of its corners), so in the ball about their mean c
    through the farthest corner, radius R. When the grid's distance bound at c exceeds R and c is outside,
    no point of the rectangle is inside or on the surface: every E_g finger segment (a line u = const) and
    every E_t traced segment (a line v = const) through it misses the object. Rectangles that cannot be
    shown free that way (R below ``PATCH_MIN``, or wholly inside) mark their time samples
    ``mark_u[j]`` (u = j/steps, j < n_u: the segment at that sample) and finger samples
    ``mark_v[v_first + i − 1]`` (v = i/n_v, i = 1 … n_v; v = 0 is ``mark_v[ffo]`` when ffo ≥ 0: the
    sample's traced segment over this piece): only those segments are evaluated.
    """
    stack = np.empty((PATCH_STACK, 4))
    stack[0, 0], stack[0, 1], stack[0, 2], stack[0, 3] = 0.0, 1.0, 0.0, 1.0
    top = 1
    corner = np.empty((4, 3))
    while top > 0:
        top -= 1
        u0, u1, v0, v1 = stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3]
        cx, cy, cz = 0.0, 0.0, 0.0
        for q in range(4):
            u = u0 if q < 2 else u1
            v = v0 if q % 2 == 0 else v1
            for k in range(3):
                corner[q, k] = _bilinear(obj_j, s, ia, ib, u, v, k)
            cx += 0.25 * corner[q, 0]
            cy += 0.25 * corner[q, 1]
            cz += 0.25 * corner[q, 2]
        rad = 0.0
        for q in range(4):
            d = (corner[q, 0] - cx) ** 2 + (corner[q, 1] - cy) ** 2 + (corner[q, 2] - cz) ** 2
            if d > rad:
                rad = d
        rad = math.sqrt(rad)
        r, inside = point_bound(cx, cy, cz, grid, origin, step, box_lo, box_hi)
        if r > rad + FREE_EPS:
            if not inside:
                continue
        elif rad > PATCH_MIN and top + 2 <= PATCH_STACK:
            # Halve the longer side (metres along the patch) and look again.
            du = 0.0
            dv = 0.0
            for k in range(3):
                du = max(du, abs(corner[2, k] - corner[0, k]), abs(corner[3, k] - corner[1, k]))
                dv = max(dv, abs(corner[1, k] - corner[0, k]), abs(corner[3, k] - corner[2, k]))
            if du >= dv:
                um = 0.5 * (u0 + u1)
                stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = u0, um, v0, v1
                stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = um, u1, v0, v1
            else:
                vm = 0.5 * (v0 + v1)
                stack[top, 0], stack[top, 1], stack[top, 2], stack[top, 3] = u0, u1, v0, vm
                stack[top + 1, 0], stack[top + 1, 1], stack[top + 1, 2], stack[top + 1, 3] = u0, u1, vm, v1
            top += 2
            continue
        # Samples on the closed rectangle (widened by MARK_EPS against rounding of j/steps, i/n_v).
        for j in range(max(0, math.ceil(u0 * steps - MARK_EPS)), min(n_u - 1, math.floor(u1 * steps + MARK_EPS)) + 1):
            mark_u[j] = True
        for i in range(max(1, math.ceil(v0 * n_v - MARK_EPS)), min(n_v, math.floor(v1 * n_v + MARK_EPS)) + 1):
            mark_v[v_first + i - 1] = True
        if ffo >= 0 and v0 * n_v <= MARK_EPS:
            mark_v[ffo] = True


class EnergyInputs(NamedTuple):
    """What :func:`energy_terms` takes besides x: the starting design, the robot, the scene and the weights
    (frames and units as in the module docstring)."""

    skeleton: np.ndarray  # (3, m, 3) starting skeleton, flange frame, m
    keyframes: np.ndarray  # (n, 6) starting keyframes, rad
    joint_placements: np.ndarray  # (6, 4, 4), :func:`kinematic_chain`
    joint_axes: np.ndarray  # (6,) int64
    tool_placement: np.ndarray  # (4, 4)
    t_object_base: np.ndarray  # (4, 4) maps base-frame points into the object frame of ``world``
    floor_z: float  # m, base frame
    floor_clearance: float  # m, the flange origin's (E_r)
    skeleton_floor_clearance: float  # m, every skeleton joint's (E_r)
    d_sub: float  # m, largest motion between E_g time samples and spacing of the E_t finger samples
    d_lin: float  # m, tolerance of the linear pieces
    world: tuple  # CollisionWorld.kernel_world
    cull: bool  # skip the segments :func:`_mark_patch` shows to miss the object (same value, faster)
    lambda1: float  # weight of E_r
    lambda2: float  # weight of L


@nb.njit(cache=True, parallel=True)
def energy_terms(
    x, skel0, keys0, joint_placements, joint_axes, tool_placement, t_object_base, floor_z, floor_clearance,
    skeleton_floor_clearance, d_sub, d_lin, world, cull, lambda1, lambda2, cutoff, chunks,
):  # fmt: skip
    """(E_g, E_t, E_r, L, cost, complete) for decision vector ``x``; the arguments between x and ``cutoff`` are
    the fields of :class:`EnergyInputs`, in its order (see :func:`evaluate`).

    ``cost`` = lambda1·E_r + lambda2·L + E_t + E_g. ``cutoff``: the evaluation stops as soon as the cost of
    the terms found so far (each a lower bound of its final value) reaches it; ``complete`` is then False,
    the terms are those lower bounds and ``cost`` ≥ ``cutoff``. With ``cutoff`` = inf every term is exact.
    ``complete`` is True exactly when the full cost is below ``cutoff``, whatever ``chunks`` (the shares the
    work is dealt out in; numba's thread count for the calling thread should match it).
    """
    nf, m = skel0.shape[0], skel0.shape[1]
    n = keys0.shape[0]
    skel = skel0.copy()
    c = 0
    for f in range(nf):
        for j in range(1, m - 1):
            for k in range(3):
                skel[f, j, k] += x[c]
                c += 1
    keys = keys0.copy()
    reg = 0.0
    for i in range(1, n - 1):
        for k in range(6):
            keys[i, k] += x[c]
            reg += x[c] * x[c]
            c += 1
    joints = skel.reshape(nf * m, 3)
    qs, ts = linearize(keys, joints, d_lin, joint_placements, joint_axes, tool_placement)
    n_lin = qs.shape[0]

    # Joint positions at the ends of the linear pieces: base frame (for E_r) and object frame.
    nj = nf * m
    t_lin = np.empty((n_lin, 4, 4))
    base_j = np.empty((n_lin, nj, 3))
    obj_j = np.empty((n_lin, nj, 3))
    for s in range(n_lin):
        _compose(t_object_base, ts[s], t_lin[s])
        _joints_at(ts[s], joints, base_j[s])
        _joints_at(t_lin[s], joints, obj_j[s])

    # Time samples per piece, spaced so the skeleton moves at most d_sub.
    piece_steps = np.empty(max(n_lin - 1, 0), np.int64)
    most = 1
    for s in range(n_lin - 1):
        move = 0.0
        for i in range(nj):
            d = 0.0
            for k in range(3):
                d += (base_j[s + 1, i, k] - base_j[s, i, k]) ** 2
            if d > move:
                move = d
        piece_steps[s] = max(1, math.ceil(math.sqrt(move) / d_sub))
        most = max(most, piece_steps[s] + 1)

    # E_r: within a piece every depth is linear in u, so its largest value over the time samples is at a
    # piece's end, i.e. at one of the poses. The cheap terms come first: they may end the evaluation.
    e_r = 0.0
    for s in range(n_lin):
        e_r = max(e_r, floor_clearance - (ts[s, 2, 3] - floor_z))
        for i in range(nj):
            e_r = max(e_r, skeleton_floor_clearance - (base_j[s, i, 2] - floor_z))
    fixed = lambda1 * e_r + lambda2 * reg
    if fixed >= cutoff:
        return 0.0, 0.0, e_r, reg, fixed, False
    samples, seg_first, seg_n = _finger_samples(skel, d_sub)

    # Which finger segments (per piece, segment and time sample) and traced segments (per piece and finger
    # sample) may collide: all of them without culling. A segment left unmarked is wholly outside, so a
    # polyline's collision is the sum of its runs of marked segments (each run starts and ends outside).
    n_pieces = n_lin - 1
    n_seg = m - 1
    mark_u = np.full((n_pieces, nf * n_seg, most), not cull)
    mark_v = np.full((max(n_pieces, 1), samples.shape[0]), not cull)
    # The work is dealt out in ``chunks`` interleaved shares (one per thread): the patches, the traced paths
    # and the time samples are each independent of the others of their kind.
    if cull:
        for c in nb.prange(chunks):
            _mark_share(c, chunks, obj_j, piece_steps, seg_first, seg_n, nf, m, world, mark_u, mark_v)

    # E_t over the paths traced by finger samples through the linear pieces. Towards a cutoff the likely
    # larger values go first: E_t before E_g (most often the larger term on the evaluation set), the
    # samples from the finger tips back (a tip ends on the object).
    part = np.zeros(chunks)
    for c in nb.prange(chunks):
        part[c] = _traced_max(c, chunks, samples, mark_v, t_lin, world, cutoff - fixed)
    e_t = part.max()
    if fixed + e_t >= cutoff:
        return 0.0, e_t, e_r, reg, fixed + e_t, False

    # E_g over the time samples, from the grasp back.
    order_s, order_j = _time_samples(piece_steps)
    limit = cutoff - fixed - e_t
    for c in nb.prange(chunks):
        part[c] = _fingers_max(c, chunks, order_s, order_j, piece_steps, obj_j, mark_u, nf, m, world, limit)
    e_g = part.max()
    cost = fixed + e_t + e_g
    return e_g, e_t, e_r, reg, cost, cost < cutoff


@nb.njit(cache=True)
def evaluate(x, inputs, cutoff, chunks):
    """:func:`energy_terms` of ``x`` and ``inputs`` (:attr:`Objective.inputs`: the fields of
    :class:`EnergyInputs` in its order, as a plain tuple), for compiled callers (:func:`pg_traj.crs2.advance`)."""
    (
        skeleton, keyframes, joint_placements, joint_axes, tool_placement, t_object_base, floor_z, floor_clearance,
        skeleton_floor_clearance, d_sub, d_lin, world, cull, lambda1, lambda2,
    ) = inputs  # fmt: skip
    return energy_terms(
        x, skeleton, keyframes, joint_placements, joint_axes, tool_placement, t_object_base, floor_z,
        floor_clearance, skeleton_floor_clearance, d_sub, d_lin, world, cull, lambda1, lambda2, cutoff, chunks,
    )  # fmt: skip


@nb.njit(cache=True)
def _mark_share(c, chunks, obj_j, piece_steps, seg_first, seg_n, nf, m, world, mark_u, mark_v):
    """:func:`_mark_patch` for the patches (finger segments) of every ``chunks``-th piece from piece c on
    (whole pieces: the marks of one piece's patches share cache lines)."""
    grid, origin, step, box_lo, box_hi = (
        world[WORLD_GRID],
        world[WORLD_GRID_ORIGIN],
        world[WORLD_GRID_STEP],
        world[WORLD_BOX_LO],
        world[WORLD_BOX_HI],
    )
    n_seg = m - 1
    n_pieces = piece_steps.shape[0]
    for s in range(c, n_pieces, chunks):
        steps = piece_steps[s]
        last = steps + 1 if s == n_pieces - 1 else steps  # the final pose once, at the end
        for f in range(nf):
            for jj in range(n_seg):
                _mark_patch(
                    obj_j, s, f * m + jj, f * m + jj + 1, grid, origin, step, box_lo, box_hi,
                    mark_u[s, f * n_seg + jj], last, steps, mark_v[s], seg_first[f, jj], seg_n[f, jj],
                    0 if f + jj == 0 else -1,
                )  # fmt: skip


@nb.njit(cache=True, inline="always")
def _next_run(marks, start, n):
    """(first, end) of the next run of marked segments at or after segment ``start`` of ``n``: segments
    first … end − 1, i.e. polyline points first … end; (n, n) when none is left."""
    while start < n and not marks[start]:
        start += 1
    end = start
    while end < n and marks[end]:
        end += 1
    return start, end


@nb.njit(cache=True)
def _traced_max(c, chunks, samples, mark_v, t_lin, world, limit):
    """Largest collision (m) of the paths traced through the poses ``t_lin`` (object frame) by every
    ``chunks``-th finger sample, from the last one back; returns as soon as it reaches ``limit``."""
    n_lin = t_lin.shape[0]
    n_pieces = n_lin - 1
    path = np.empty((n_lin, 3))
    scratch = collision_scratch(world)
    best = 0.0
    for i in range(samples.shape[0] - 1 - c, -1, -chunks):
        total = 0.0
        marks = mark_v[:, i]
        s, end = _next_run(marks, 0, n_pieces)
        while s < n_pieces:
            for q in range(s, end + 1):
                _apply(t_lin[q], samples[i], path[q - s])
            inside, wrap = polyline_collision(world, path, end - s + 1, scratch)
            total += inside + wrap
            s, end = _next_run(marks, end, n_pieces)
        if total > best:
            best = total
            if best >= limit:
                break
    return best


@nb.njit(cache=True)
def _time_samples(piece_steps):
    """(piece, step) of every E_g time sample, from the grasp back: u = step / piece_steps[piece]."""
    n_pieces = piece_steps.shape[0]
    total = 1
    for s in range(n_pieces):
        total += piece_steps[s]
    order_s = np.empty(total, np.int64)
    order_j = np.empty(total, np.int64)
    k = 0
    for s in range(n_pieces - 1, -1, -1):
        last = piece_steps[s] + 1 if s == n_pieces - 1 else piece_steps[s]
        for j in range(last):
            order_s[k], order_j[k] = s, j
            k += 1
    return order_s[:k], order_j[:k]


@nb.njit(cache=True)
def _fingers_max(c, chunks, order_s, order_j, piece_steps, obj_j, mark_u, nf, m, world, limit):
    """Largest summed collision (m) of the finger polylines at every ``chunks``-th time sample of
    ``order_s``/``order_j`` from sample c on; returns as soon as it reaches ``limit``.

    Within a piece the joints move on straight lines to within d_lin (that is how the pieces were cut), so
    a sample interpolates the piece's end positions ``obj_j`` instead of running the kinematics again."""
    n_seg = m - 1
    finger = np.empty((m, 3))
    scratch = collision_scratch(world)
    best = 0.0
    for t in range(c, order_s.shape[0], chunks):
        s, j = order_s[t], order_j[t]
        u = j / piece_steps[s]
        total = 0.0
        for f in range(nf):
            marks = mark_u[s, f * n_seg : (f + 1) * n_seg, j]
            jj, end = _next_run(marks, 0, n_seg)
            while jj < n_seg:
                for q in range(jj, end + 1):
                    i = f * m + q
                    for k in range(3):
                        finger[q - jj, k] = obj_j[s, i, k] + u * (obj_j[s + 1, i, k] - obj_j[s, i, k])
                inside, wrap = polyline_collision(world, finger, end - jj + 1, scratch)
                total += inside + wrap
                jj, end = _next_run(marks, end, n_seg)
        if total > best:
            best = total
            if best >= limit:
                break
    return best


@dataclass
class Design:
    """A skeleton and a trajectory: the pair the optimizer searches over."""

    skeleton: np.ndarray  # (3, m, 3) flange frame, m; joint m−1 = finger tip
    keyframes: np.ndarray  # (n, 6) rad; 0 = approach, n−1 = grasp


class Objective:
    """E_g + E_t + λ1·E_r + λ2·L of a starting :class:`Design` moved by x (see the module docstring).

    ``t_base_object`` places the collision world's object frame in the base frame; ``cull`` as in
    :func:`energy_terms` (the same value either way, faster with it).
    """

    def __init__(
        self,
        world: CollisionWorld,
        t_base_object: np.ndarray,
        start: Design,
        params: TrajParams,
        floor_z: float = 0.0,
        robot: UR5 | None = None,
        cull: bool = True,
    ) -> None:
        self.start = Design(
            np.ascontiguousarray(start.skeleton, dtype=float), np.ascontiguousarray(start.keyframes, dtype=float)
        )
        # numba cannot start more threads than its pool holds (NUMBA_NUM_THREADS, the cores by default).
        self.threads = max(1, min(int(params.threads), nb.config.NUMBA_NUM_THREADS))
        m = self.start.skeleton.shape[1]
        n = self.start.keyframes.shape[0]
        self.n_finger = 3 * (m - 2) * 3
        self.n_traj = (n - 2) * 6
        bound = np.concatenate(
            [np.full(self.n_finger, params.finger_joint_bound), np.tile(np.deg2rad(params.keyframe_bounds_deg), n - 2)]
        )
        self.lower, self.upper = -bound, bound
        placements, axes, tool = kinematic_chain(robot or default_robot())
        # A plain tuple: the kernels are faster with it than with the named one (see path_collision).
        self.inputs = tuple(
            EnergyInputs(
                self.start.skeleton,
                self.start.keyframes,
                placements,
                axes,
                tool,
                np.linalg.inv(np.asarray(t_base_object, dtype=float)),
                float(floor_z),
                float(params.floor_clearance),
                float(params.skeleton_floor_clearance),
                float(params.d_sub),
                float(params.d_lin),
                world.kernel_world,
                bool(cull),
                float(params.lambda1),
                float(params.lambda2),
            )
        )

    @property
    def dimension(self) -> int:
        return self.n_finger + self.n_traj

    def terms(self, x: np.ndarray, cutoff: float = math.inf) -> dict[str, float]:
        """E_g, E_t (m), E_r (m), L (rad²), the weighted total ``cost`` and ``complete``.

        ``cutoff``: stop as soon as the cost is known to be at least this (see :func:`energy_terms`); the
        terms are then lower bounds, ``cost`` ≥ ``cutoff`` and ``complete`` is False."""
        if nb.get_num_threads() != self.threads:  # the count is per calling thread
            nb.set_num_threads(self.threads)
        e_g, e_t, e_r, reg, cost, complete = energy_terms(
            np.asarray(x, dtype=float), *self.inputs, float(cutoff), self.threads
        )
        return {"E_g": e_g, "E_t": e_t, "E_r": e_r, "L": reg, "cost": cost, "complete": complete}

    def __call__(self, x: np.ndarray) -> float:
        return self.terms(x)["cost"]

    def design(self, x: np.ndarray) -> Design:
        """The skeleton and keyframes that x stands for."""
        x = np.asarray(x, dtype=float)
        skel = self.start.skeleton.copy()
        skel[:, 1:-1] += x[: self.n_finger].reshape(3, -1, 3)
        keys = self.start.keyframes.copy()
        keys[1:-1] += x[self.n_finger :].reshape(-1, 6)
        return Design(skel, keys)
