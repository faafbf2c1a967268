"""A grasp given by hand: the user's three contacts, put on the surface and held to what sampled ones must meet.

A user who knows where the object should be held (the paper's authors gave one ring its GC by hand) names
three points; they are moved onto the nearest point of the surface (at most :data:`CONTACT_TOLERANCE` away),
take the normal of the face there, and must pass what the sampler demands of its own contacts (above the
contact floor, off the bolt columns, a finger tip on the offset surface that a path from the flange reaches)
and of its GCs (stable under gravity, a contact-breaking motion). A contact that fails is refused with what
it failed and the parameter that decides it, rather than handed to a trajectory search that cannot succeed.

Base frame, metres, as in :mod:`pg_grasp.pipeline`.
"""

from __future__ import annotations

import numpy as np
import trimesh

from pg_core.errors import ErrorCode, PgError
from pg_grasp.sampling import ContactMasks, FingerModel, SurfacePoints

CONTACT_TOLERANCE = 0.001  # m: how far from the surface a given point may lie (it is moved onto the surface)
MIN_SEPARATION = 0.002  # m between any two given contacts: three fingers need three places


def surface_contacts(mesh: trimesh.Trimesh, contacts: np.ndarray) -> SurfacePoints:
    """The given ``contacts`` (3, 3) moved onto ``mesh`` (base frame) with the outward normals of their faces;
    PgError(BAD_CONTACTS) when one lies farther than :data:`CONTACT_TOLERANCE` from the surface or two lie
    closer than :data:`MIN_SEPARATION` to each other."""
    nearest, distance, faces = trimesh.proximity.closest_point(mesh, np.asarray(contacts, dtype=float))
    for index in np.flatnonzero(distance > CONTACT_TOLERANCE):
        raise PgError(
            ErrorCode.BAD_CONTACTS,
            f"contact {index + 1} lies {1000 * distance[index]:.1f} mm from the object's surface (at most "
            f"{1000 * CONTACT_TOLERANCE:g} mm): give points on the surface, in the mesh's own frame and unit",
        )
    for first in range(3):
        for second in range(first + 1, 3):
            gap = float(np.linalg.norm(nearest[first] - nearest[second]))
            if gap < MIN_SEPARATION:
                raise PgError(
                    ErrorCode.BAD_CONTACTS,
                    f"contacts {first + 1} and {second + 1} lie {1000 * gap:.1f} mm apart (at least "
                    f"{1000 * MIN_SEPARATION:g} mm): a grasp needs three distinct contacts",
                )
    return SurfacePoints(nearest, mesh.face_normals[faces], np.asarray(faces))


def check_reachable_contacts(
    contacts: SurfacePoints, masks: ContactMasks, floor_z: float, floor_clearance: float, finger: FingerModel
) -> None:
    """PgError(BAD_CONTACTS) naming the first given contact that fails one of the sampler's contact filters
    (:func:`pg_grasp.sampling.contact_filter`, whose ``masks`` these are) and the setting that decides it."""
    for index in range(len(contacts)):
        where = f"contact {index + 1} at {np.round(1000 * contacts.points[index], 1).tolist()} mm (base frame)"
        height = float(contacts.points[index, 2] - floor_z)
        if not masks.above_floor[index]:
            reason = (
                f"lies {1000 * height:.1f} mm above the floor, under grasp.contact_floor_clearance "
                f"({1000 * floor_clearance:g} mm)"
            )
        elif not masks.off_bolts[index]:
            reason = f"lies in a column of the flange's bolts (topopt.bolt_keep_out {1000 * finger.bolt_keep_out:g} mm)"
        elif not masks.tipped[index]:
            reason = (
                f"has no finger tip {1000 * finger.offset:g} mm off the surface (traj.offset) at least "
                f"{1000 * finger.floor_clearance:g} mm above the floor (traj.skeleton_floor_clearance)"
            )
        elif not masks.connected[index]:
            reason = "cannot be reached: no collision-free path from the flange leads to its finger tip"
        else:
            continue
        raise PgError(ErrorCode.BAD_CONTACTS, f"{where} {reason}")
