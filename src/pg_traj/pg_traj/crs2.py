"""Controlled random search with local mutation (NLopt's ``GN_CRS2_LM``, its crs.c) in numba, around the
energy kernel.

Why not NLopt itself: each of its trials picks the simplex's points with Vitter's method A, a sequential scan
of the whole population, and each evaluation is a Python callback. With a trivial objective that is 3 µs per
evaluation at population 100 and 54-58 µs at the paper's 10000: 15-20 % of an evaluation on the hardest
candidates (bench/bench_traj.py prints it). Here the loop, the population and the evaluations all run in one
compiled function, which returns to Python every ``BATCH_TARGET`` seconds or so for progress, cancel and the
time budget.

The algorithm is crs.c's, step for step (Kaelo & Ali 2006; Price 1983):
- the population is x0, then ``population - 1`` points drawn uniformly in the box, in that order;
- a trial reflects one point through the centroid of a simplex: the population's best and n others drawn
  without repetition from the rest, one of which (uniformly chosen) is the reflected one; it is clipped to
  the box. A trial that does not beat the population's worst is followed by a local mutation of it
  (x <- best + w * (best - x), w ~ U(0, 1) per coordinate, clipped), then a fresh trial, and so on;
- a trial that beats the worst replaces it;
- the run stops when the best improves by less than ``rtol`` of its value (NLopt's ``ftol_rel``), or when a
  rejected evaluation (or one of the population's) finds the budget spent: NLopt checks its budget only
  there, so a run may end a few evaluations past it.
The worst (a max-heap keyed (cost, index)) and the best (lowest (cost, index)) are tie-broken as crs.c
orders equal costs, by their place in the population.

``exact_nlopt=True`` draws the simplex as NLopt does (method A) from NLopt's random stream (MT19937 seeded
as ``nlopt.srand(seed)`` does; U(a, b) from ``genrand_res53``; an integer below k as ``genrand_int32() % k``)
and so reproduces an NLopt run exactly: the same evaluations, the same best (a test compares them). The
default draws the same distribution, n distinct points among the others, by Floyd's sampling in O(n^2):
1.1 µs per trial instead of 48 at population 10000, with a different stream.

Every trial is evaluated with the population's worst as its ``cutoff`` (:func:`pg_traj.energy.energy_terms`):
a trial that cannot beat the worst is rejected whatever its exact cost, so its evaluation may stop as soon
as its cost is known to reach it. The decisions, hence the points visited, are those of full evaluations.

The search also stops at the first evaluation with E_g = E_t = E_r = 0 (a collision-free design); that
design, not the population's best, is then the result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from pg_core.errors import ErrorCode, PgError
from pg_traj.energy import Objective, evaluate

ProgressFn = Callable[[int, float, dict, float], None]  # (evaluations, best cost, best terms, elapsed s)
StopFn = Callable[[], bool]

PROGRESS_PERIOD = 0.5  # s between progress calls (the node needs one at least every second)
BATCH_TARGET = 0.05  # s of evaluations between returns to Python (should_stop, progress, the time budget)
BATCH_GROWTH = 4  # most a batch grows from one to the next (the first holds one evaluation)
HISTORY_PERIOD = 100  # evaluations between history entries (improvements are always recorded)

# The run's integer state (``ints``), its float state (``floats``) and the values they take.
I_NEV, I_PHASE, I_WORST, I_BEST, I_CUT, I_STATUS, I_HIST = range(7)
F_EG, F_ET, F_ER, F_L, F_COST = range(5)  # the best's terms
INIT, TRIAL, MUTATE = 0, 1, 2
RUNNING, SOLVED, FTOL, MAXEVAL = 0, 1, 2, 3


@dataclass
class Search:
    """Outcome of one CRS2 run: the best point ``best_x`` and its terms (E_g, E_t, E_r, L, cost), the
    evaluations, those cut short at the cutoff, ``history`` ((evaluations, best cost) at each improvement and
    every ``HISTORY_PERIOD`` evaluations), ``reason`` (why it ended: solved, i.e. stopped at a collision-free
    design, canceled, rtol, max_evals or max_time) and the CPU seconds of the search."""

    best_x: np.ndarray
    best_cost: float = math.inf
    best_terms: dict = field(default_factory=dict)
    evals: int = 0
    cut_short: int = 0
    history: list = field(default_factory=list)
    reason: str = ""
    search_cpu_s: float = math.nan

    @property
    def solved(self) -> bool:
        return self.reason == "solved"

    @property
    def canceled(self) -> bool:
        return self.reason == "canceled"


@nb.njit(cache=True)
def mt_seed(seed):
    """MT19937 state (624 words and the position, in int64) as ``init_genrand(seed)`` sets it."""
    mt = np.empty(625, np.int64)
    mt[0] = seed & 0xFFFFFFFF
    for i in range(1, 624):
        mt[i] = (1812433253 * (mt[i - 1] ^ (mt[i - 1] >> 30)) + i) & 0xFFFFFFFF
    mt[624] = 624
    return mt


@nb.njit(cache=True)
def _u32(mt):
    """MT19937's ``genrand_int32``."""
    if mt[624] >= 624:
        for k in range(624):
            y = (mt[k] & 0x80000000) | (mt[(k + 1) % 624] & 0x7FFFFFFF)
            v = mt[(k + 397) % 624] ^ (y >> 1)
            if y & 1:
                v ^= 0x9908B0DF
            mt[k] = v
        mt[624] = 0
    y = mt[mt[624]]
    mt[624] += 1
    y ^= y >> 11
    y ^= (y << 7) & 0x9D2C5680
    y ^= (y << 15) & 0xEFC60000
    y ^= y >> 18
    return y & 0xFFFFFFFF


@nb.njit(cache=True)
def urand(mt, a, b):
    """Uniform in [a, b) as ``nlopt_urand``: 53 random bits (``genrand_res53``)."""
    hi = _u32(mt) >> 5
    lo = _u32(mt) >> 6
    return a + (b - a) * ((hi * 67108864.0 + lo) * (1.0 / 9007199254740992.0))


@nb.njit(cache=True)
def _iurand(mt, k):
    """An integer in [0, k) as ``nlopt_iurand``."""
    return _u32(mt) % k


@nb.njit(cache=True)
def _worse(f, a, b):
    """Population member a sorts after b: a higher cost, or the same cost and a later place."""
    return f[a] > f[b] or (f[a] == f[b] and a > b)


@nb.njit(cache=True)
def _sift_down(heap, f, i):
    """Restore the max-heap of population indices ``heap`` (keyed by :func:`_worse`) below position i."""
    size = heap.shape[0]
    while True:
        c = 2 * i + 1
        if c >= size:
            return
        if c + 1 < size and _worse(f, heap[c + 1], heap[c]):
            c += 1
        if not _worse(f, heap[c], heap[i]):
            return
        heap[i], heap[c] = heap[c], heap[i]
        i = c


@nb.njit(cache=True)
def floyd_pick(mt, others, n, pick):
    """n distinct integers of [0, others) into ``pick``, each n-subset equally likely (Floyd's algorithm)."""
    for m, j in enumerate(range(others - n, others)):
        t = _iurand(mt, j + 1)
        for q in range(m):
            if pick[q] == t:
                t = j
                break
        pick[m] = t


@nb.njit(cache=True)
def _add_point(x, ps, i, reflect, n):
    if reflect:
        for k in range(n):
            x[k] -= ps[i, k] * (0.5 * n)
    else:
        for k in range(n):
            x[k] += ps[i, k]


@nb.njit(cache=True)
def random_trial(mt, ps, i0, x, lb, ub, exact, pick):
    """crs.c's ``random_trial`` into x: the reflection through the simplex of the best (index i0) and n
    other members; NLopt's method A where ``exact``, else Floyd's sampling."""
    size, n = ps.shape
    for k in range(n):
        x[k] = ps[i0, k]
    jn = _iurand(mt, n)  # which of the n others is reflected
    if exact:
        # Vitter's method A over the members other than i0, in index order (crs.c, step for step).
        left = size - 1
        free = left - n
        i = 0
        i += i == i0
        for q in range(n - 1):
            skip = free / left
            v = urand(mt, 0.0, 1.0)
            while skip > v:
                i += 1
                i += i == i0
                free -= 1
                left -= 1
                skip = (skip * free) / left
            _add_point(x, ps, i, q == jn, n)
            i += 1
            i += i == i0
            left -= 1
        i += _iurand(mt, left)
        i += i == i0
        _add_point(x, ps, i, n - 1 == jn, n)
    else:
        floyd_pick(mt, size - 1, n, pick)
        for q in range(n):
            i = pick[q]
            _add_point(x, ps, i + (i >= i0), q == jn, n)
    for k in range(n):
        x[k] *= 2.0 / n
        x[k] = min(max(x[k], lb[k]), ub[k])


@nb.njit(cache=True)
def _mutate(mt, ps, i0, x, lb, ub):
    for k in range(x.shape[0]):
        w = urand(mt, 0.0, 1.0)
        x[k] = min(max(ps[i0, k] * (1 + w) - w * x[k], lb[k]), ub[k])


@nb.njit(cache=True)
def _set_terms(floats, e_g, e_t, e_r, reg, cost):
    floats[F_EG], floats[F_ET], floats[F_ER], floats[F_L], floats[F_COST] = e_g, e_t, e_r, reg, cost


@nb.njit(cache=True)
def _set_best(ints, floats, i, e_g, e_t, e_r, reg, cost):
    ints[I_BEST] = i
    _set_terms(floats, e_g, e_t, e_r, reg, cost)


@nb.njit(cache=True)
def advance(
    ints, floats, mt, ps, f, heap, x, pick, hist, lb, ub, inputs, chunks, stop_at, max_evals, rtol, exact
):  # fmt: skip
    """Run the search on until ``stop_at`` evaluations or its end (``ints[I_STATUS]`` no longer RUNNING).

    ``ps`` (population, n) and ``f`` the population and its costs, ``heap`` its indices as a max-heap, ``x``
    the trial (the solution once SOLVED), ``pick`` scratch, ``hist`` (rows: evaluations, best cost) gets
    ``ints[I_HIST]`` rows (at most one per evaluation). ``floats`` holds the best's terms (the population's
    best, ``ints[I_BEST]``, until SOLVED), so its cost is also NLopt's ``minf``, the value rtol compares.
    ``inputs`` and ``chunks``: the energy kernel's (:attr:`pg_traj.energy.Objective.inputs`)."""
    size, n = ps.shape
    while ints[I_STATUS] == RUNNING and ints[I_NEV] < stop_at:
        phase = ints[I_PHASE]
        worst = ints[I_WORST]
        cutoff = math.inf
        if phase == INIT:
            i = ints[I_NEV]
            if i > 0:  # ps[0] is x0
                for k in range(n):
                    ps[i, k] = urand(mt, lb[k], ub[k])
            x[:] = ps[i]
        else:
            if phase == TRIAL:
                random_trial(mt, ps, ints[I_BEST], x, lb, ub, exact, pick)
            else:
                _mutate(mt, ps, ints[I_BEST], x, lb, ub)
            cutoff = f[worst]
        e_g, e_t, e_r, reg, cost, complete = evaluate(x, inputs, cutoff, chunks)
        nev = ints[I_NEV] + 1
        ints[I_NEV] = nev
        ints[I_CUT] += not complete
        before = floats[F_COST]
        if phase == INIT:
            i = nev - 1
            f[i] = cost
            if i == 0 or cost < f[ints[I_BEST]]:
                _set_best(ints, floats, i, e_g, e_t, e_r, reg, cost)
            if nev == size:
                for p in range(size // 2 - 1, -1, -1):
                    _sift_down(heap, f, p)
                ints[I_PHASE] = TRIAL
                ints[I_WORST] = heap[0]
            if nev >= max_evals:
                ints[I_STATUS] = MAXEVAL
        elif complete:  # below the worst: it takes the worst's place
            ps[worst] = x
            f[worst] = cost
            _sift_down(heap, f, 0)
            b = ints[I_BEST]
            if cost < f[b] or (cost == f[b] and worst < b):
                _set_best(ints, floats, worst, e_g, e_t, e_r, reg, cost)
            if cost < before and abs(cost - before) < rtol * (abs(cost) + abs(before)) * 0.5:
                ints[I_STATUS] = FTOL
            ints[I_PHASE] = TRIAL
            ints[I_WORST] = heap[0]
        elif nev >= max_evals:
            ints[I_STATUS] = MAXEVAL
        else:
            ints[I_PHASE] = MUTATE if phase == TRIAL else TRIAL
        if complete and e_g == 0.0 and e_t == 0.0 and e_r == 0.0:
            _set_terms(floats, e_g, e_t, e_r, reg, cost)
            ints[I_STATUS] = SOLVED
        h = ints[I_HIST]
        if floats[F_COST] < before or ints[I_STATUS] == SOLVED or nev % HISTORY_PERIOD == 0:
            hist[h, 0], hist[h, 1] = nev, floats[F_COST]
            ints[I_HIST] = h + 1


_REASONS = {SOLVED: "solved", FTOL: "rtol", MAXEVAL: "max_evals"}


def crs2_lm(
    objective: Objective,
    population: int,
    max_evals: int,
    rtol: float,
    seed: int,
    max_time: float = 0.0,
    progress: ProgressFn | None = None,
    should_stop: StopFn | None = None,
    exact_nlopt: bool = False,
) -> Search:
    """Minimise ``objective`` over its box from x = 0 (see the module docstring); ``max_time`` s of wall
    clock (0: none), checked between batches as ``should_stop`` is. ``progress`` is called at most every
    ``PROGRESS_PERIOD`` s and once at the end."""
    n = objective.dimension
    if population < n + 1:
        raise PgError(
            ErrorCode.BAD_PARAMETER, f"the CRS2 population ({population}) must exceed the {n} search dimensions"
        )
    lb, ub = objective.lower.astype(float), objective.upper.astype(float)
    start = time.monotonic()
    ints = np.zeros(7, np.int64)
    floats = np.full(5, math.inf)
    mt = mt_seed(int(seed))
    ps = np.zeros((population, n))  # row 0: x0 = 0, the start design
    f = np.full(population, math.inf)
    heap = np.arange(population, dtype=np.int64)
    x, pick = np.zeros(n), np.zeros(n, np.int64)
    batch, cap = 1, 1
    hist = np.zeros((cap, 2))
    if nb.get_num_threads() != objective.threads:  # the count is per calling thread
        nb.set_num_threads(objective.threads)
    args = (mt, ps, f, heap, x, pick)
    tail = (lb, ub, objective.inputs, objective.threads)
    # The first call compiles (or loads) the kernels: not on the search's clock.
    advance(ints, floats, *args, hist, *tail, 0, max_evals, rtol, exact_nlopt)
    cpu, deadline = time.process_time(), time.monotonic() + max_time
    next_progress = time.monotonic() + PROGRESS_PERIOD
    history, reason = [], ""
    while True:
        if cap < batch:
            cap = batch
            hist = np.zeros((cap, 2))
        ints[I_HIST] = 0
        t = time.monotonic()
        advance(ints, floats, *args, hist, *tail, ints[I_NEV] + batch, max_evals, rtol, exact_nlopt)
        now = time.monotonic()
        history.extend((int(e), float(c)) for e, c in hist[: ints[I_HIST]])
        status = int(ints[I_STATUS])
        if status != RUNNING:
            reason = _REASONS[status]
            break
        if max_time > 0 and now >= deadline:
            reason = "max_time"
            break
        if progress is not None and now >= next_progress:
            next_progress = now + PROGRESS_PERIOD
            progress(int(ints[I_NEV]), float(floats[F_COST]), _terms(floats), now - start)
        if should_stop is not None and should_stop():
            reason = "canceled"
            break
        grown = batch * BATCH_TARGET / max(now - t, 1e-6)
        batch = max(1, min(int(grown), BATCH_GROWTH * batch))
    out = Search(
        best_x=x.copy() if reason == "solved" else ps[ints[I_BEST]].copy(),
        best_cost=float(floats[F_COST]),
        best_terms=_terms(floats),
        evals=int(ints[I_NEV]),
        cut_short=int(ints[I_CUT]),
        history=history,
        reason=reason,
        search_cpu_s=time.process_time() - cpu,
    )
    if progress is not None:
        progress(out.evals, out.best_cost, out.best_terms, time.monotonic() - start)
    return out


def _terms(floats: np.ndarray) -> dict:
    return {
        "E_g": float(floats[F_EG]),
        "E_t": float(floats[F_ET]),
        "E_r": float(floats[F_ER]),
        "L": float(floats[F_L]),
        "cost": float(floats[F_COST]),
    }
