"""Contact-point sampling, the contact filter and random grasp configurations (GCs).

Points and normals are in the frame of the mesh given (the pipeline passes the object in the robot base frame,
metres). Normals are the outward unit normals of the faces the points lie on (meshes from
``pg_core.mesh.validate`` have consistently outward faces).

The contact filter keeps a point only where the finger that the trajectory stage (pg_traj) will build can end
at it, judged with that stage's model (:class:`FingerModel`): pg_traj tests collisions against the object
offset outward by ``offset`` and ends each finger at the contact moved out along its normal onto that offset
surface (the *tip*); its initial skeleton is the shortest path from the flange origin that keeps a clearance
from the offset surface and stays ``floor_clearance`` above the floor. Here the offset surface is stood for by
the points ``offset`` from the object itself (a clearance of ``offset`` more in the path grid), which keeps
pg_traj's collision world out of this package.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from pg_core.flange import in_bolt_columns
from pg_core.freespace import SKELETON_CLEARANCE, SKELETON_VOXEL, FreeSpace, SourceField
from pg_core.params import TopoptParams, TrajParams
from pg_core.transforms import invert, transform_points

# pg_traj's skeleton grid (pg_core.freespace SKELETON_VOXEL, SKELETON_CLEARANCE), m: 2 mm voxels keeping 1 mm
# from its offset surface, which FreeSpace raises to half a voxel diagonal (sqrt(3) mm). Its voxel centres lie
# (k + 1/2) voxels above its raised floor, so the lowest free ones, the first at or above that clearance, are
# 3 mm above it. pg_traj joins a tip to the free voxels within its FreeSpace reach (the blocked band + 2 voxels,
# 7.96 mm there). pg_grasp's grid has its own voxel and its free room begins at another depth: on a flat face up
# to half a voxel (the surface voxel's centre) plus a voxel (the lattice step) past the band, so the end
# segment of :meth:`FingerModel.end_reach` runs to the full reach of pg_grasp's grid from the surface (less the
# offset: the tip lies that far out), which on a 2 mm grid is pg_traj's own. Of 4518 points with a tip sampled
# on front_key, toy_103, bowl, top_key, bunny and mug (1000 each, seed 7), pg_traj joins 4377; this filter
# joins 7 of the others and turns away 117 of those (100 on toy_103). The former end, half a voxel diagonal and
# the sample spacing past the band, turned away 373 (140 of 756 on front_key: its tunnel ceiling, whose free
# room there begins 7.8 mm down, 0.07 mm past that end) and joined 1 of the others.
SKELETON_PATH_CLEARANCE = max(SKELETON_CLEARANCE, math.sqrt(3.0) / 2.0 * SKELETON_VOXEL)
SKELETON_FLOOR_GAP = (math.ceil(SKELETON_PATH_CLEARANCE / SKELETON_VOXEL - 0.5) + 0.5) * SKELETON_VOXEL
# pg_traj's tip is the first crossing of its offset surface walking out from the contact along the normal. Here
# the walk tries these multiples of the offset and takes the first point at least (1 - TIP_TOLERANCE) * offset
# from the object; past 4 offsets (pg_traj's own limit, less its mesh-size allowance) the contact has no tip:
# it sits in a crease or a gap narrower than the offset (pg_traj's tip lands up to 22 mm from such contacts in
# the top key's chamber). The 2 % absorbs round-off and the facets of curved surfaces (the distance drops to
# offset * cos θ at a concave dihedral angle θ: 2 % at 11°); the walk steps over sharper creases.
TIP_WALK = (1.0, 1.25, 1.5, 2.0, 3.0, 4.0)
TIP_TOLERANCE = 0.02
# Rays from a surface point start this far out (m), past the float32 round-off of the ray caster (embree).
RAY_START = 1e-5

_TRAJ = TrajParams()
_TOPOPT = TopoptParams()


def bolt_keep_out_radius(topopt: TopoptParams) -> float:
    """Radius (m) about each bolt axis where no contact can be held: pg_topopt keeps the head's column clear
    (grown by half a voxel in its design grid) and needs the contact's own voxel in the design, so a contact
    must lie a voxel outside the head's radius (toy_416 at paper settings: a contact 3.4 mm from a bolt axis
    lost its pad to the column and the design failed touches_contacts by 2.17 mm)."""
    return float(topopt.bolt_head_diameter) / 2.0 + float(topopt.voxel)


@dataclass(frozen=True)
class FingerModel:
    """The finger pg_traj builds to a contact, as far as the contact filter needs it. Metres.

    ``offset``: outward offset of the object in pg_traj's collision tests (``traj.offset``); the finger tip lies
    on the offset surface, along the contact's normal (:func:`finger_tips`). ``floor_clearance``: height above
    the floor that the tip keeps (``traj.skeleton_floor_clearance``). The skeleton's path from the flange origin
    keeps ``clearance`` from the offset surface (``offset + clearance`` from the object) and runs through free
    room at least ``floor_gap`` above ``floor_clearance``; its straight end, from that free room to the tip, is
    at most :meth:`end_reach` long. The defaults of those two are those of pg_traj's skeleton grid.
    ``bolt_circle`` (diameter) and ``bolt_keep_out`` (radius, 0: none): the flange's bolt axes, around which
    pg_topopt's body is kept clear, so that no contact can lie within ``bolt_keep_out`` of one (tool0 at the
    grasp, :func:`bolt_keep_out_radius`).
    """

    offset: float = _TRAJ.offset
    floor_clearance: float = _TRAJ.skeleton_floor_clearance
    clearance: float = SKELETON_PATH_CLEARANCE
    floor_gap: float = SKELETON_FLOOR_GAP
    bolt_circle: float = _TOPOPT.bolt_circle_diameter
    bolt_keep_out: float = bolt_keep_out_radius(_TOPOPT)

    @classmethod
    def from_params(cls, traj: TrajParams, topopt: TopoptParams) -> FingerModel:
        """The model for the trajectory parameters ``traj`` (its offset and skeleton floor clearance) and the
        topology parameters ``topopt`` (the bolt pattern and voxel)."""
        return cls(
            offset=float(traj.offset),
            floor_clearance=float(traj.skeleton_floor_clearance),
            bolt_circle=float(topopt.bolt_circle_diameter),
            bolt_keep_out=bolt_keep_out_radius(topopt),
        )

    def end_reach(self, space: FreeSpace) -> float:
        """Longest straight end (m) of a path of ``space`` (built by :meth:`free_space`) to a tip: the space's
        reach, within which a free voxel lies of any exposed surface point, less the offset (the tip lies that
        far out)."""
        return max(space.reach - self.offset, 0.0)

    def free_space(
        self, mesh: trimesh.Trimesh, floor_z: float, voxel: float, margin: float, include: np.ndarray
    ) -> FreeSpace:
        """Free space of the skeleton's paths around ``mesh`` (base frame): its free voxels keep ``offset +
        clearance`` from the object and ``floor_clearance + floor_gap`` from the floor plane ``z = floor_z``, as
        pg_traj's grid does around its offset surface with its floor raised by ``floor_clearance``.

        FreeSpace keeps one clearance from both the object and its floor, so its floor is shifted by the
        difference. Where FreeSpace raises the clearance to half a (coarsened) voxel diagonal the floor margin
        grows with it.
        """
        return FreeSpace(
            mesh,
            floor_z=floor_z + self.floor_clearance + self.floor_gap - self.offset - self.clearance,
            voxel=voxel,
            margin=margin,
            clearance=self.offset + self.clearance,
            include=include,
        )


@dataclass
class SurfacePoints:
    """Points on the object's surface: ``points`` (N, 3) m, ``normals`` (N, 3) outward unit, ``faces`` (N,)."""

    points: np.ndarray
    normals: np.ndarray
    faces: np.ndarray

    def __len__(self) -> int:
        return len(self.points)

    def subset(self, keep: np.ndarray) -> SurfacePoints:
        return SurfacePoints(self.points[keep], self.normals[keep], self.faces[keep])


def sample_surface(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> SurfacePoints:
    """``n`` points uniformly distributed over the surface by area, with their faces' outward normals."""
    area = mesh.area_faces
    faces = rng.choice(len(area), size=n, p=area / area.sum())
    # Uniform barycentric coordinates: fold the unit square onto the triangle.
    u, v = rng.random(n), rng.random(n)
    flip = u + v > 1.0
    u[flip], v[flip] = 1.0 - u[flip], 1.0 - v[flip]
    tri = mesh.triangles[faces]
    points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    return SurfacePoints(points, np.asarray(mesh.face_normals[faces], dtype=float), faces)


def finger_tips(
    mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray, offset: float
) -> tuple[np.ndarray, np.ndarray]:
    """``(tips (N, 3), found (N,))``: each point on ``mesh`` moved out along its outward unit normal onto the
    surface ``offset`` (m) from the object: the first of ``TIP_WALK`` times the offset that lies that far (within
    ``TIP_TOLERANCE``) before the normal's ray meets the object again. ``found`` is False, and the tip ``offset``
    along the normal, where none does."""
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    normals = np.asarray(normals, dtype=float).reshape(-1, 3)
    tips = points + offset * normals
    found = np.zeros(len(points), dtype=bool)
    if offset <= 0 or len(points) == 0:
        found[:] = offset <= 0
        return tips, found
    # Where the ray along the normal meets the object again (a facing wall): the walk stops short of it.
    origins = points + RAY_START * normals
    _, ray, loc = mesh.ray.intersects_id(origins, normals, multiple_hits=False, return_locations=True)
    wall = np.full(len(points), np.inf)
    if len(ray):
        wall[ray] = np.einsum("ij,ij->i", loc - origins[ray], normals[ray]) + RAY_START
    todo = np.arange(len(points))
    for step in TIP_WALK:
        todo = todo[step * offset < wall[todo]]
        if len(todo) == 0:
            break
        trial = points[todo] + step * offset * normals[todo]
        _, dist, _ = mesh.nearest.on_surface(trial)
        ok = dist >= (1.0 - TIP_TOLERANCE) * offset
        tips[todo[ok]] = trial[ok]
        found[todo[ok]] = True
        todo = todo[~ok]
    return tips, found


def joined(field: SourceField, points: np.ndarray, reach: float, normals: np.ndarray | None = None) -> np.ndarray:
    """(K,) True where a collision-free path joins the field's source to each point (K, 3, base frame): the
    straight segment, or a grid path ending in a segment of at most ``reach`` (m) to the point that, with
    ``normals`` (K, 3), arrives from the side each normal points to.

    :meth:`SourceField.connected` with the end segment's length set by the caller (FreeSpace's own reach
    there), so that a finger is joined as far from its free room as pg_traj's grid joins it; never beyond
    FreeSpace's reach, so that :meth:`SourceField.paths` draws the path to every point joined here. The side
    condition stands for pg_traj's test of that segment against the offset surface, on which its tip lies: a
    segment leaving the tip inward runs inside that surface (e.g. from a tip under a flat bottom up to free
    room beside the object), though it misses the object itself.
    """
    space = field.space
    points = np.asarray(points, dtype=float).reshape(-1, 3)
    normals = None if normals is None else np.asarray(normals, dtype=float).reshape(-1, 3)
    out = space.visible(np.repeat(field.source[None], len(points), axis=0), points)
    if normals is not None:
        out &= np.einsum("ij,ij->i", field.source - points, normals) >= 0
    rest = np.flatnonzero(~out)
    reached = np.flatnonzero(np.isfinite(field.dist))
    if len(rest) == 0 or len(reached) == 0:
        return out
    near = cKDTree(space.centres[reached]).query_ball_point(points[rest], min(reach, space.reach))
    sizes = np.array([len(n) for n in near])
    if sizes.sum() == 0:
        return out
    pi = np.repeat(rest, sizes)
    node = reached[np.concatenate([np.asarray(n, dtype=np.int64) for n in near if len(n)])]
    if normals is not None:
        outward = np.einsum("ij,ij->i", space.centres[node] - points[pi], normals[pi]) >= 0
        pi, node = pi[outward], node[outward]
    seg = np.linalg.norm(space.centres[node] - points[pi], axis=1)
    order = np.lexsort((seg, pi))  # nearest voxels first, point by point
    pi, node = pi[order], node[order]
    rank = np.arange(len(pi)) - np.searchsorted(pi, pi)
    lo, batch = 0, 8
    while True:
        sel = np.flatnonzero((rank >= lo) & (rank < lo + batch) & ~out[pi])
        if len(sel) == 0:
            return out
        out[pi[sel[space.visible(space.centres[node[sel]], points[pi[sel]])]]] = True
        lo += batch
        batch *= 4


@dataclass
class ContactMasks:
    """Nested masks (N,) of the sampled points that may be contacts; each implies the one before.

    ``above_floor``: the point lies the contact floor clearance above the floor. ``off_bolts``: and outside the
    bolt columns (:attr:`FingerModel.bolt_keep_out`; all of ``above_floor`` when no flange pose is given).
    ``tipped``: a finger tip on the
    offset surface along its normal exists (:func:`finger_tips`) and lies the finger model's
    ``floor_clearance`` above the floor. ``connected``: a path of the skeleton's free space joins the flange
    origin to that tip. ``tips`` (N, 3): the tips, base frame.
    """

    above_floor: np.ndarray
    off_bolts: np.ndarray
    tipped: np.ndarray
    connected: np.ndarray
    tips: np.ndarray


def contact_filter(
    samples: SurfacePoints,
    mesh: trimesh.Trimesh,
    floor_z: float,
    floor_clearance: float,
    finger: FingerModel,
    field: SourceField | None,
    T_base_flange: np.ndarray | None = None,
) -> ContactMasks:
    """Which of ``samples`` (on ``mesh``, base frame) the finger pg_traj builds can end at.

    ``floor_z``: the floor plane's height (m, base frame); ``floor_clearance`` (m): the least height of a
    contact above it. ``field``: paths from the flange origin through ``finger.free_space(...)``; the
    ``connected`` step is skipped (equal to ``tipped``) when it is None. ``T_base_flange`` (4, 4): the flange at
    the grasp, for the bolt columns (skipped when None).
    """
    points = samples.points
    above = points[:, 2] >= floor_z + floor_clearance
    off_bolts = above.copy()
    if T_base_flange is not None and finger.bolt_keep_out > 0.0:
        local = transform_points(invert(T_base_flange), points)
        off_bolts &= ~in_bolt_columns(local, finger.bolt_circle, finger.bolt_keep_out)
    tips = points + finger.offset * samples.normals
    tipped = off_bolts.copy()
    if off_bolts.any():
        tips[off_bolts], found = finger_tips(mesh, points[off_bolts], samples.normals[off_bolts], finger.offset)
        tipped[off_bolts] = found & (tips[off_bolts, 2] >= floor_z + finger.floor_clearance)
    connected = tipped.copy()
    if field is not None and tipped.any():
        connected[tipped] = joined(field, tips[tipped], finger.end_reach(field.space), samples.normals[tipped])
    return ContactMasks(above, off_bolts, tipped, connected, tips)


class TripleSampler:
    """Draws distinct triples of distinct point indices in [0, n_points), uniformly at random, batch after
    batch, never repeating a triple (as a set) across batches.

    ``support`` (n_points,) bool: draw only triples holding at least one of these indices, uniformly among
    them (the pipeline passes the points whose surface faces along gravity: a GC without one cannot be
    stable, see :mod:`pg_grasp.stability`, so the triples it draws are the stable candidates of uniform
    draws with the hopeless ones skipped). None: every triple.
    """

    def __init__(self, n_points: int, rng: np.random.Generator, support: np.ndarray | None = None) -> None:
        self.n_points = n_points
        self.rng = rng
        self.support = None if support is None else np.asarray(support, dtype=bool).reshape(n_points)
        unsupported = 0 if self.support is None else n_points - int(self.support.sum())
        self.total = math.comb(n_points, 3) - math.comb(unsupported, 3)
        self._seen: set[tuple[int, int, int]] = set()

    @property
    def drawn(self) -> int:
        return len(self._seen)

    def _every(self) -> np.ndarray:
        """(total, 3) every triple that may be drawn, each sorted: those with k = 1, 2, 3 supporting indices."""
        if self.support is None:
            return _combinations(np.arange(self.n_points), 3)
        sup, uns = np.flatnonzero(self.support), np.flatnonzero(~self.support)
        parts = []
        for k in (1, 2, 3):
            a, b = _combinations(sup, k), _combinations(uns, 3 - k)
            parts.append(np.concatenate([np.repeat(a, len(b), axis=0), np.tile(b, (len(a), 1))], axis=1))
        return np.sort(np.concatenate(parts), axis=1)

    def _keep(self, rows: np.ndarray) -> np.ndarray:
        return rows if self.support is None else rows[self.support[rows].any(axis=1)]

    def draw(self, m: int) -> np.ndarray:
        """(m', 3) int: the next ``m`` new triples in draw order (fewer when the triples run out)."""
        left = self.total - len(self._seen)
        if m >= left:
            every = self._every()
            fresh = np.array([tuple(t) not in self._seen for t in every.tolist()], dtype=bool)
            out = every[fresh][self.rng.permutation(int(fresh.sum()))]
            self._seen.update(map(tuple, out.tolist()))
            return out
        # Uniform triples, those without a supporting index rejected: each kept triple is equally likely.
        extra = 1.0 if self.support is None else 1.2 * math.comb(self.n_points, 3) / self.total
        out: list[np.ndarray] = []
        while len(out) < m:
            for row in self._keep(_ordered_distinct(self.n_points, math.ceil(extra * (m - len(out))), self.rng)):
                key = tuple(sorted(int(x) for x in row))
                if key not in self._seen:
                    self._seen.add(key)
                    out.append(row)
                    if len(out) == m:
                        break
        return np.array(out, dtype=np.int64).reshape(-1, 3)


def draw_triples(n_points: int, n_triples: int, rng: np.random.Generator) -> np.ndarray:
    """(M, 3) int: distinct triples of distinct point indices, uniformly at random, in draw order.

    M = ``n_triples``, or every triple (shuffled) when fewer exist.
    """
    return TripleSampler(n_points, rng).draw(n_triples)


def _combinations(items: np.ndarray, k: int) -> np.ndarray:
    """(C(len(items), k), k) int: the k-subsets of ``items`` in lexicographic order (one empty row for k = 0)."""
    if k == 0:
        return np.zeros((1, 0), dtype=np.int64)
    return np.array(list(itertools.combinations(items.tolist(), k)), dtype=np.int64).reshape(-1, k)


def _ordered_distinct(n: int, m: int, rng: np.random.Generator) -> np.ndarray:
    """(m, 3) triples of distinct indices in [0, n): each ordered triple equally likely."""
    i = rng.integers(0, n, m)
    j = rng.integers(0, n - 1, m)
    j += j >= i
    k = rng.integers(0, n - 2, m)
    lo, hi = np.minimum(i, j), np.maximum(i, j)
    k += k >= lo
    k += k >= hi
    return np.stack([i, j, k], axis=1)
