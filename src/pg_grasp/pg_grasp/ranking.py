"""Ranking of grasp configurations: estimated finger length, Pareto fronts, order.

Two objectives: the partial minimum wrench (higher is better, see :mod:`pg_grasp.stability`) and the
estimated finger length (shorter is better): the longest of the three shortest collision-free paths from the
flange origin to the finger tips, i.e. the contacts moved out onto pg_traj's offset surface
(:class:`pg_core.freespace.SourceField`, :class:`pg_grasp.sampling.FingerModel`). GCs are split into Pareto fronts by
non-dominated sorting (front 0 = not dominated by any other GC), and ordered by front, then by finger length,
then by wrench (higher first).

One deliberate addition to the paper: GCs whose partial minimum wrench is zero (stable, but any disturbance,
however small, breaks them — e.g. one friction contact and two frictionless ones span only 5 of the 6 wrench
dimensions) are *fragile*; :func:`rank_candidates` sorts them into fronts after all the others, so a short
finger alone cannot put a grasp that drops the object at the first jolt at the top of the list.
"""

from __future__ import annotations

import numpy as np

from pg_core.freespace import SourceField


def finger_lengths(field: SourceField, points: np.ndarray, triples: np.ndarray) -> np.ndarray:
    """(M,) metres: for each triple of indices into ``points`` (N, 3, base frame) the longest shortest path
    from the field's source to its three points; inf if one is not connected."""
    used, inverse = np.unique(triples.ravel(), return_inverse=True)
    lengths = field.length_to(points[used])
    return lengths[inverse].reshape(triples.shape).max(axis=1)


def pareto_fronts(wrench: np.ndarray, length: np.ndarray) -> np.ndarray:
    """(M,) front index (0 = non-dominated) maximising ``wrench`` and minimising ``length``.

    GC a dominates b when it is no worse in both and better in one. Repeatedly peels off the GCs dominated by
    none of those left (fast non-dominated sorting, O(M^2) memory and time: 3000 GCs take a few ms).
    """
    w = np.asarray(wrench, dtype=float)
    ln = np.asarray(length, dtype=float)
    no_worse = (w[:, None] >= w[None, :]) & (ln[:, None] <= ln[None, :])
    better = (w[:, None] > w[None, :]) | (ln[:, None] < ln[None, :])
    dominates = no_worse & better  # [a, b]: a dominates b
    count = dominates.sum(axis=0)
    front = np.full(len(w), -1, dtype=np.int64)
    level = 0
    current = np.flatnonzero(count == 0)
    while len(current):
        front[current] = level
        count = count - dominates[current].sum(axis=0)
        count[front >= 0] = -1
        current = np.flatnonzero(count == 0)
        level += 1
    return front


def rank_order(wrench: np.ndarray, length: np.ndarray, front: np.ndarray) -> np.ndarray:
    """Indices of the GCs best first: by front, then shorter finger, then higher wrench, then index."""
    idx = np.arange(len(front))
    return np.lexsort((idx, -np.asarray(wrench, dtype=float), np.asarray(length, dtype=float), front))


def rank_candidates(wrench: np.ndarray, length: np.ndarray, min_wrench: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(order, front)``: GC indices best first and each GC's front (0..).

    GCs with ``wrench > min_wrench`` are sorted into fronts 0..F-1, the fragile rest into fronts F.. after them.
    """
    w = np.asarray(wrench, dtype=float)
    ln = np.asarray(length, dtype=float)
    robust = w > min_wrench
    front = np.zeros(len(w), dtype=np.int64)
    front[robust] = pareto_fronts(w[robust], ln[robust])
    offset = int(front[robust].max()) + 1 if robust.any() else 0
    front[~robust] = offset + pareto_fronts(w[~robust], ln[~robust])
    return rank_order(w, ln, front), front
