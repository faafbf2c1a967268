"""SIMP topology optimisation of compliance under a volume fraction, on a voxel grid.

Formulation (all in the flange frame ``tool0``, SI units):

* Design variables ``x_e ∈ [0, 1]`` on the free active voxels. Physical density ``ρ = H(x) / H(1)``: the
  density filter (Bruns & Tortorelli) with the cone kernel ``max(0, r − d)``, ``r = filter_radius`` voxels,
  normalised over active voxels only. Forced-solid voxels (dilated skeleton, mount plate) have ``ρ = 1``;
  forced-void voxels (swept volume, floor, bolt clearances) are not part of the mesh at all ("inactive").
* Stiffness ``E(ρ) = E_min + ρ^p (E0 − E_min)``, ``E_min = 1e-6 E0``; 8-node hexahedra (:mod:`fem`).
* ``minimise c = fᵀu  s.t.  K(ρ) u = f,  Σ_active ρ_e ≤ V* = volume_fraction · N_active``
  (N_active: voxels of the design box minus the forced void; forced solids count towards the volume).
* Update: optimality criteria, ``x ← clip(x (−∂c/∂x / λ ∂V/∂x)^½, x ± move, 0, 1)``, λ by bisection
  (the filtered volume is linear in x, so the bisection needs no filtering).
* Solve: CG preconditioned by geometric multigrid (:mod:`multigrid`), warm-started from the last solution.
* Continuation: the penalty ramps from 1 to ``p`` over the first half of the iterations, and large grids
  first run on a 2× coarser grid, whose result seeds the fine grid.

Loads are forces (N) at contact points, each shared by the nodes of the active voxel nearest to its
point; the support fixes all DOFs of the given nodes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from pg_topopt.fem import element_energy, hex_stiffness, make_operator, point_loads
from pg_topopt.multigrid import MultigridPCG, choose_levels, padded_shape

# Void stiffness / solid. top88's 1e-9 gave the same design and CG counts on the bench box, but a solid island
# floating in 1e-9 void left the multigrid-preconditioned spectrum down at 1e-8 (measured); 1e-6 is safer.
E_MIN_RATIO = 1e-6
CG_RTOL = 1e-3  # relative residual per solve: 1e-5 gave the same design (compliance within 3e-5), 1.7x slower
COARSE_START = 60000  # active voxels above which the first stage runs on a 2× coarser grid

Progress = Callable[[int, float, float, float, float], None]  # iteration, compliance J, volume fraction, change, s


@dataclass
class Domain:
    """The discretised problem at one resolution; node (0, 0, 0) at ``origin`` (flange frame, metres)."""

    voxel: float  # m
    origin: np.ndarray  # (3,) m
    active: np.ndarray  # (nx, ny, nz) bool: may hold material
    solid: np.ndarray  # (nx, ny, nz) bool: forced solid (subset of active)
    fixed: np.ndarray  # (nx+1, ny+1, nz+1) bool: nodes fixed in x, y and z
    load_points: np.ndarray  # (k, 3) m
    load_forces: np.ndarray  # (k, 3) N, applied to the structure
    volume_reference: int | None = None  # voxels the volume fraction refers to (default: the active ones)

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(s) for s in self.active.shape)


@dataclass
class SimpSettings:
    """The numbers of :class:`pg_core.params.TopoptParams` that SIMP uses."""

    youngs_modulus: float = 2.0e9
    poisson: float = 0.35
    penal: float = 3.0
    filter_radius: float = 1.8
    volume_fraction: float = 0.1
    iterations: int = 50
    move: float = 0.4
    ramp: bool = True  # penalty continuation 1 → penal
    coarse_start: int = COARSE_START

    @classmethod
    def from_params(cls, p) -> SimpSettings:
        return cls(p.youngs_modulus, p.poisson, p.penal, p.filter_radius, p.volume_fraction, p.iterations, p.move)


@dataclass
class SimpResult:
    """Physical density of the kept design (on the fine domain), its compliance and the run's record."""

    density: np.ndarray  # (nx, ny, nz) in [0, 1], 0 outside the active set
    compliance: float  # J
    history: list[tuple[int, float, float, float]] = field(default_factory=list)  # (it, J, volfrac, change)
    solve_seconds: list[float] = field(default_factory=list)
    cg_iterations: list[int] = field(default_factory=list)
    stages: list[tuple[tuple[int, int, int], int, int]] = field(default_factory=list)  # (shape, dofs, iterations)
    active: np.ndarray | None = None  # the active set after removing voxels not connected to the support
    load_offsets: np.ndarray | None = None  # (k,) m from each load point to the node that took it
    stopped: bool = False

    @property
    def iterations(self) -> int:
        return len(self.history)


def filter_kernel(radius: float) -> np.ndarray:
    """Cone weights ``max(0, r − d)`` on the voxel offsets within ``radius`` voxels."""
    n = int(np.ceil(radius)) - 1 if float(radius).is_integer() else int(np.floor(radius))
    ax = np.arange(-n, n + 1)
    d = np.sqrt(sum(g**2 for g in np.meshgrid(ax, ax, ax, indexing="ij")))
    return np.maximum(0.0, radius - d)


def connected_to_support(active: np.ndarray, fixed: np.ndarray) -> np.ndarray:
    """Active voxels face-connected to a voxel that has a fixed node (others would float: singular K)."""
    labels, _ = ndimage.label(active)  # 6-connectivity: face neighbours are rigidly joined
    touches = np.zeros_like(active)
    for dx in (0, 1):
        for dy in (0, 1):
            for dz in (0, 1):
                nx, ny, nz = active.shape
                touches |= fixed[dx : dx + nx, dy : dy + ny, dz : dz + nz]
    keep = np.unique(labels[touches & active])
    return np.isin(labels, keep[keep > 0])


def coarsen_domain(d: Domain) -> Domain:
    """The same problem on voxels twice as large: a coarse voxel is active if at least half its children
    are (or any is solid), solid if any child is; coarse node I is fixed if fine node 2I is."""
    shape = tuple(int(-(-s // 2)) for s in d.shape)
    pad = [(0, 2 * s - n) for s, n in zip(shape, d.shape)]

    def blocks(a: np.ndarray) -> np.ndarray:
        a = np.pad(a, pad)
        return a.reshape(shape[0], 2, shape[1], 2, shape[2], 2).sum(axis=(1, 3, 5))

    solid = blocks(d.solid) > 0
    active = (blocks(d.active) >= 4) | solid
    fixed_f = np.pad(d.fixed, [(0, 2 * s + 1 - n) for s, n in zip(shape, d.fixed.shape)])
    fixed = fixed_f[::2, ::2, ::2][: shape[0] + 1, : shape[1] + 1, : shape[2] + 1]
    ref = None if d.volume_reference is None else round(d.volume_reference / 8)
    return Domain(2 * d.voxel, d.origin.copy(), active, solid, fixed, d.load_points, d.load_forces, ref)


def near_material(d: Domain, rho_coarse: np.ndarray, threshold: float = 0.02, reach: int = 4) -> Domain:
    """``d`` with its active set cut to the voxels within ``reach`` voxels of where the coarse design has
    material (ρ > ``threshold``), plus the forced solids. Far voxels are void in the coarse design and
    stiffen nothing; dropping them makes the fine solves several times cheaper. The volume fraction still
    refers to the full active set."""
    near = prolong_design(rho_coarse > threshold, d.shape)
    ball = ndimage.generate_binary_structure(3, 1)
    near = ndimage.binary_dilation(near, ball, iterations=reach)
    active = d.active & (near | d.solid)
    ref = int(d.active.sum()) if d.volume_reference is None else d.volume_reference
    return Domain(d.voxel, d.origin, active, d.solid & active, d.fixed, d.load_points, d.load_forces, ref)


def prolong_design(x_coarse: np.ndarray, fine_shape: tuple[int, int, int]) -> np.ndarray:
    """Each coarse voxel's value to its 8 children."""
    x = np.repeat(np.repeat(np.repeat(x_coarse, 2, 0), 2, 1), 2, 2)
    return x[: fine_shape[0], : fine_shape[1], : fine_shape[2]]


class _Stage:
    """The fixed parts of one resolution: active set, filter, loads, element matrix, operator layout.

    Arrays are padded with inactive voxels to a shape the multigrid hierarchy can halve; ``crop`` undoes it.
    """

    def __init__(self, d: Domain, s: SimpSettings) -> None:
        self.d = d
        self.s = s
        self.levels = choose_levels(d.shape, int(d.active.sum()))
        self.shape = padded_shape(d.shape, self.levels)
        pad = [(0, p - n) for p, n in zip(self.shape, d.shape)]
        fixed = np.pad(d.fixed, pad)
        self.active = connected_to_support(np.pad(d.active, pad), fixed)
        if not self.active.any():
            raise ValueError("no design voxel is connected to the support (is the mount inside the swept volume?)")
        self.solid = np.pad(d.solid, pad) & self.active
        self.free = self.active & ~self.solid
        self.ijk = np.argwhere(self.active)
        self.ke = hex_stiffness(1.0, s.poisson, d.voxel)  # unit modulus
        fixed_dofs = np.repeat(fixed.reshape(-1, 1), 3, axis=1)
        self.layout = make_operator(self.shape, self.ijk, fixed_dofs, ke=self.ke, weights=np.ones(len(self.ijk)))
        nodes_ok = self.layout.free.all(axis=1)
        self.f, self.load_offsets = point_loads(
            self.shape, d.voxel, d.origin, self.layout.ijk, nodes_ok, d.load_points, d.load_forces
        )
        self.kernel = filter_kernel(s.filter_radius)
        self.filter_sums = ndimage.correlate(self.active.astype(float), self.kernel, mode="constant")
        self.filter_sums[~self.active] = 1.0
        self.n_active = int(self.active.sum()) if d.volume_reference is None else int(d.volume_reference)
        self.target = s.volume_fraction * self.n_active
        self.grid_ijk = tuple(self.layout.ijk.T)  # operator element order → grid
        self.dv = self.filter_adjoint(np.ones(self.shape))
        self.solid_volume = float(self.physical(np.zeros(self.shape)).sum())  # what the solids give
        self.u = None
        self.mg: MultigridPCG | None = None

    def pad(self, a: np.ndarray) -> np.ndarray:
        return np.pad(a, [(0, p - n) for p, n in zip(self.shape, a.shape)])

    def crop(self, a: np.ndarray) -> np.ndarray:
        nx, ny, nz = self.d.shape
        return a[:nx, :ny, :nz]

    def physical(self, x: np.ndarray) -> np.ndarray:
        """Filtered density with the forced solids at 1 and zero off the active set."""
        xa = np.where(self.free, x, 0.0) + self.solid
        rho = ndimage.correlate(xa, self.kernel, mode="constant") / self.filter_sums
        rho = np.where(self.solid, 1.0, rho)
        return np.where(self.active, rho, 0.0)

    def filter_adjoint(self, g: np.ndarray) -> np.ndarray:
        """Hᵀ applied to a sensitivity with respect to the free voxels' ρ (the solids' ρ is fixed)."""
        out = ndimage.correlate(np.where(self.free, g / self.filter_sums, 0.0), self.kernel, mode="constant")
        return np.where(self.free, out, 0.0)

    def solve(self, rho: np.ndarray, penal: float) -> tuple[float, np.ndarray, float, int]:
        """Compliance (J), ∂c/∂ρ (grid), solve seconds and CG iterations at density ``rho``."""
        e0 = self.s.youngs_modulus
        r = rho[self.grid_ijk]
        op = self.layout
        op.weights = e0 * (E_MIN_RATIO + (1 - E_MIN_RATIO) * r**penal)
        t0 = time.perf_counter()
        if self.mg is None:
            self.mg = MultigridPCG(op, self.levels)
        else:
            self.mg.update()
        u, info = self.mg.solve(self.f, self.u, rtol=CG_RTOL, maxiter=500)
        seconds = time.perf_counter() - t0
        self.u = u
        energy = element_energy(u, op.enodes, self.ke)
        dc = np.zeros(self.shape)
        dc[self.grid_ijk] = -penal * (1 - E_MIN_RATIO) * e0 * r ** (penal - 1) * energy
        return float(np.sum(self.f * u)), dc, seconds, info.iterations

    @property
    def dofs(self) -> int:
        return self.layout.n_free


def _oc_update(x: np.ndarray, dc: np.ndarray, st: _Stage, move: float) -> np.ndarray:
    """Optimality-criteria step; λ by bisection (in log λ) on the filtered volume, which is linear in x."""
    free = st.free
    budget = st.target - st.solid_volume
    xf, dcf, dvf = x[free], np.maximum(-dc[free], 0.0), np.maximum(st.dv[free], 1e-12)
    lo_x, hi_x = np.maximum(0.0, xf - move), np.minimum(1.0, xf + move)
    scale = float(np.max(dcf / dvf, initial=0.0))
    if scale <= 0.0 or budget <= float(dvf @ lo_x):
        xnew = lo_x
    else:
        lo, hi = np.log(scale) - 60.0, np.log(scale) + 5.0
        for _ in range(40):  # 65 e-folds / 2^40: far below any useful precision
            lam = 0.5 * (lo + hi)
            xnew = np.clip(xf * np.sqrt(dcf / (np.exp(lam) * dvf)), lo_x, hi_x)
            if float(dvf @ xnew) > budget:
                lo = lam
            else:
                hi = lam
        xnew = np.clip(xf * np.sqrt(dcf / (np.exp(hi) * dvf)), lo_x, hi_x)
    out = np.zeros_like(x)
    out[free] = xnew
    return out


def optimize(
    domain: Domain,
    settings: SimpSettings,
    progress: Progress | None = None,
    should_stop: Callable[[], bool] | None = None,
) -> SimpResult:
    """Run SIMP on ``domain`` (with a coarse first stage when it is large); see the module docstring.

    ``progress`` is called after every iteration; when ``should_stop()`` turns true the loop ends and
    the best design so far is returned (``stopped`` set). The kept design is the fine-grid iterate of
    lowest compliance at full penalty (compliances at other penalties or grids are not comparable),
    else the latest iterate brought to the fine grid.
    """
    t_start = time.perf_counter()
    total = settings.iterations
    plan: list[tuple[Domain, int]] = [(domain, total)]
    if int(domain.active.sum()) > settings.coarse_start and total >= 4:
        # Most iterations where a solve costs an eighth; the fine grid then refines the shape found there.
        n_fine = max(2, round(0.3 * total))
        plan = [(coarsen_domain(domain), total - n_fine), (domain, n_fine)]
    ramp_len = max(1, total // 2) if settings.ramp else 0
    result = SimpResult(density=np.zeros(domain.shape), compliance=float("inf"))
    x_prev: np.ndarray | None = None  # latest design variables, unpadded, at the previous stage's grid
    rho_prev: np.ndarray | None = None
    best: tuple[float, np.ndarray] | None = None
    it = 0
    st = None
    for k, (d, n_iter) in enumerate(plan):
        if x_prev is not None:
            d = near_material(d, rho_prev)
        st = _Stage(d, settings)
        start = settings.volume_fraction if x_prev is None else st.pad(prolong_design(x_prev, d.shape))
        x = np.where(st.free, start, 0.0)
        result.stages.append((d.shape, st.dofs, n_iter))
        rho = st.physical(x)
        for _ in range(n_iter):
            penal = settings.penal if not ramp_len else min(settings.penal, 1 + (settings.penal - 1) * it / ramp_len)
            c, dc, sec, cg_its = st.solve(rho, penal)
            result.solve_seconds.append(sec)
            result.cg_iterations.append(cg_its)
            if k == len(plan) - 1 and penal >= settings.penal and (best is None or c < best[0]):
                best = (c, st.crop(rho).copy())
            x_new = _oc_update(x, st.filter_adjoint(dc), st, settings.move)
            change = float(np.abs(x_new - x)[st.free].max(initial=0.0))
            vol = float(rho.sum() / max(st.n_active, 1))
            result.history.append((it, c, vol, change))
            it += 1
            if progress:
                progress(it, c, vol, change, time.perf_counter() - t_start)
            x = x_new
            rho = st.physical(x)
            if should_stop and should_stop():
                result.stopped = True
                break
        x_prev, rho_prev = st.crop(x), st.crop(rho)
        if result.stopped:
            break
    if st.d.voxel != domain.voxel:  # stopped during the coarse stage: bring the design to the fine grid
        st = _Stage(near_material(domain, rho_prev), settings)
        rho = st.physical(np.where(st.free, st.pad(prolong_design(x_prev, domain.shape)), 0.0))
    result.active, result.load_offsets = st.crop(st.active), st.load_offsets
    if best is not None:
        result.compliance, result.density = best
    else:
        result.density = st.crop(rho)
        result.compliance = result.history[-1][1] if result.history else float("inf")
    return result
