"""Parts held only near the floor: the lower contact and skeleton floors that let a finger reach their holds.

The default floors (``grasp.contact_floor_clearance`` 1 cm, ``traj.skeleton_floor_clearance`` 7.5 mm) keep
the fingers well clear of the table, and on a part whose down-facing surfaces all lie within about 15 mm of
the floor (a flat part with undercut edges, a block on a low pedestal) they leave no contact that can carry
the weight. The paper's authors gave such parts a 1 mm contact floor and a lower skeleton floor by hand;
:func:`low_hold_floors` works both out from the part's geometry, so that the candidate stage can try again
with them (and say that it did).

Heights are metres above the floor, base frame, Z up; a surface faces down when its outward normal has a
component of at least :data:`FACING_DOWN` along gravity (steeper faces give a contact almost no friction to
lift with, see :func:`pg_grasp.stability.friction_coefficients`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from pg_core.errors import ErrorCode
from pg_core.params import GraspParams, Params, TrajParams
from pg_grasp.sampling import SKELETON_FLOOR_GAP, SKELETON_PATH_CLEARANCE

LOW_CONTACT_FLOOR = 0.001  # m: the contact floor the paper's authors gave parts held near the floor
LOWEST_SKELETON_FLOOR = 0.0005  # m: below this a finger would scrape the table
SLOT_MARGIN = 0.001  # m: room kept between a finger's free path and the hold above it
FACING_DOWN = 0.17  # cos 80°: the least downward component of a hold's normal


@dataclass(frozen=True)
class FloorChange:
    """One parameter the candidate stage changes for a low hold: its dotted name, the value it had and the
    one it gets (m)."""

    name: str
    before: float
    after: float

    def to_record(self) -> dict[str, object]:
        return {"parameter": self.name, "from": self.before, "to": self.after}


@dataclass(frozen=True)
class LowHolds:
    """What :func:`low_hold_floors` found: the highest down-facing point of the part above the floor (m), the
    floor changes that let a finger reach it (empty when none would: see ``reason``) and why."""

    hold_top: float
    changes: tuple[FloorChange, ...]
    reason: str

    def overrides(self) -> dict[str, float]:
        """The changes as parameter overrides (dotted name → value)."""
        return {change.name: change.after for change in self.changes}


def highest_hold(mesh: trimesh.Trimesh, floor_z: float, gravity_dir: np.ndarray) -> float:
    """Height (m) above the floor of the highest point of any face of ``mesh`` (base frame) that faces down;
    0 when none does."""
    down = mesh.face_normals @ np.asarray(gravity_dir, dtype=float) >= FACING_DOWN
    if not down.any():
        return 0.0
    tops = mesh.vertices[mesh.faces[down]][:, :, 2].max(axis=1)
    return float(tops.max() - floor_z)


def low_hold_floors(
    mesh: trimesh.Trimesh, floor_z: float, gravity_dir: np.ndarray, grasp: GraspParams, traj: TrajParams
) -> LowHolds | None:
    """The floors a finger needs to reach the highest down-facing surface of ``mesh`` (base frame), or None
    when the given floors are not what keeps it out (the hold stands above them, or the part has none).

    A contact on the hold must lie above the contact floor: that floor drops to :data:`LOW_CONTACT_FLOOR`.
    The finger's tip sits ``traj.offset`` below a contact on a horizontal underside, and its path reaches it
    through free room at least ``SKELETON_FLOOR_GAP`` above the skeleton floor and
    ``SKELETON_PATH_CLEARANCE`` below the offset surface: the skeleton floor drops until that room fits
    under the hold with :data:`SLOT_MARGIN` to spare, never below :data:`LOWEST_SKELETON_FLOOR`.
    """
    hold_top = highest_hold(mesh, floor_z, gravity_dir)
    if hold_top <= LOW_CONTACT_FLOOR:
        return None
    room_top = hold_top - traj.offset - SKELETON_PATH_CLEARANCE - SLOT_MARGIN
    skeleton_floor = room_top - SKELETON_FLOOR_GAP
    needs_contact = hold_top < grasp.contact_floor_clearance + SLOT_MARGIN
    needs_skeleton = skeleton_floor < traj.skeleton_floor_clearance
    if not (needs_contact or needs_skeleton):
        return None
    where = f"the part's highest down-facing surface lies {1000 * hold_top:.1f} mm above the floor"
    if skeleton_floor < LOWEST_SKELETON_FLOOR:
        need = traj.offset + SKELETON_PATH_CLEARANCE + SLOT_MARGIN + SKELETON_FLOOR_GAP + LOWEST_SKELETON_FLOOR
        return LowHolds(
            hold_top, (), f"{where}: a finger needs a hold at least {1000 * need:.1f} mm up to get under it"
        )
    changes = []
    if needs_contact:
        changes.append(FloorChange("grasp.contact_floor_clearance", grasp.contact_floor_clearance, LOW_CONTACT_FLOOR))
    if needs_skeleton:
        changes.append(FloorChange("traj.skeleton_floor_clearance", traj.skeleton_floor_clearance, skeleton_floor))
    return LowHolds(hold_top, tuple(changes), where)


def floors_to_retry(
    code: int, mesh: trimesh.Trimesh, floor_z: float, gravity_dir: np.ndarray, params: Params
) -> LowHolds | None:
    """What the candidate stage should do after failing with ``code`` at ``params``: the lower floors of
    :func:`low_hold_floors` (its ``changes`` empty when no floor would do, ``reason`` saying why), or None
    when a retry is not for it to decide: another failure than NO_STABLE_CANDIDATE, ``grasp.low_hold_retry``
    off, or floors already set away from their defaults (a user's choice is kept)."""
    if code != ErrorCode.NO_STABLE_CANDIDATE or not params.grasp.low_hold_retry:
        return None
    chosen = (
        params.grasp.contact_floor_clearance != GraspParams().contact_floor_clearance
        or params.traj.skeleton_floor_clearance != TrajParams().skeleton_floor_clearance
    )
    if chosen:
        return None
    return low_hold_floors(mesh, floor_z, gravity_dir, params.grasp, params.traj)
