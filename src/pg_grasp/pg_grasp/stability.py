"""Static stability of 3-point grasp configurations under gravity (partial force closure) and the partial
minimum wrench.

Conventions (all vectors in the robot base frame):

- ``normals`` are the object's OUTWARD unit normals at the contacts. A gripper can only push, so the force
  it applies to the object at contact i lies in the Coulomb cone around ``-n_i`` (into the object):
  ``f_i = a (-n_i + t)`` with ``a >= 0``, ``t`` tangential, ``|t| <= mu_i``. The cone is approximated by
  ``q`` edges ``d_ij = -n_i + mu_i (cos phi_j t1_i + sin phi_j t2_i)``, each with unit normal component.
- ``mu_i = max(0, n_i . g) mu`` with ``g`` the unit gravity direction: a contact under the object (normal
  pointing down, along gravity) has the full friction, a side or top contact none (the paper's choice:
  gravity does not press the gripper onto a top-facing contact).
- Wrenches are about the object's centre of mass ``com``: ``w_ij = [d_ij, (c_i - com) x d_ij / L]``, where
  ``L`` (m) is the torque scale that makes torques commensurable with forces (the pipeline's default is the
  object's bounding radius about the centre of mass).
- Gravity is a unit force along ``g`` at the centre of mass: the contact forces must supply
  ``b = [-g, 0]``. A GC is *stable* (in partial force closure) iff ``k_ij >= 0`` exist with
  ``sum_ij k_ij w_ij = b``. Forces are then in newtons per newton of object weight.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import nnls
from scipy.spatial import ConvexHull, QhullError

# Relative residual of the non-negative least-squares fit below which the gravity wrench counts as reached.
STABLE_TOL = 1e-8
# Weight of the equilibrium rows in least_norm_coefficients, and the relative equilibrium error accepted there.
PENALTY = 1e5
EQUALITY_TOL = 1e-6
# Hull facets with |offset| below this pass through the origin (edges are unit vectors).
FACET_TOL = 1e-9


def tangent_frames(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit tangents (..., 3) each, orthogonal to the unit ``normals`` (..., 3) and to each other."""
    n = np.asarray(normals, dtype=float)
    # Cross with the coordinate axis least aligned with n: never near-parallel.
    axis = np.eye(3)[np.argmin(np.abs(n), axis=-1)]
    t1 = np.cross(n, axis)
    t1 /= np.linalg.norm(t1, axis=-1, keepdims=True)
    t2 = np.cross(n, t1)
    return t1, t2


def friction_coefficients(normals: np.ndarray, mu: float, gravity_dir: np.ndarray) -> np.ndarray:
    """(...,) ``mu_i = max(0, n_i . g) mu`` for outward ``normals`` (..., 3) and unit gravity ``gravity_dir``."""
    return np.maximum(0.0, np.asarray(normals) @ np.asarray(gravity_dir, dtype=float)) * mu


def supporting(normals: np.ndarray, gravity_dir: np.ndarray) -> np.ndarray:
    """(...,) True where a contact can push the object against gravity: its outward normal has a component
    along gravity (the surface faces down). The others push sideways or down and, with ``mu_i`` = 0 there,
    have no friction to lift with, so a GC without a supporting contact is never stable."""
    return np.asarray(normals) @ np.asarray(gravity_dir, dtype=float) > 0.0


def cone_edges(normals: np.ndarray, mu: float, gravity_dir: np.ndarray, sides: int) -> np.ndarray:
    """(..., q, 3) edges of each contact's polyhedral friction cone (force directions into the object)."""
    n = np.asarray(normals, dtype=float)
    t1, t2 = tangent_frames(n)
    mu_i = friction_coefficients(n, mu, gravity_dir)[..., None, None]
    phi = 2.0 * np.pi * np.arange(sides) / sides
    ring = np.cos(phi)[:, None] * t1[..., None, :] + np.sin(phi)[:, None] * t2[..., None, :]
    return -n[..., None, :] + mu_i * ring


def contact_wrenches(
    contacts: np.ndarray,
    normals: np.ndarray,
    com: np.ndarray,
    mu: float,
    gravity_dir: np.ndarray,
    sides: int,
    torque_scale: float,
) -> np.ndarray:
    """(M, 6, 3q) wrench matrix of each GC: columns ``w_ij`` (contact i, cone edge j) about ``com``.

    ``contacts``/``normals`` (M, 3, 3) base frame; ``torque_scale`` L in metres (> 0).
    """
    edges = cone_edges(normals, mu, gravity_dir, sides)  # (M, 3, q, 3)
    arm = (np.asarray(contacts) - np.asarray(com))[:, :, None, :]
    torque = np.cross(np.broadcast_to(arm, edges.shape), edges) / torque_scale
    w = np.concatenate([edges, torque], axis=-1)  # (M, 3, q, 6)
    return w.reshape(len(w), -1, 6).transpose(0, 2, 1)


def gravity_target(gravity_dir: np.ndarray) -> np.ndarray:
    """(6,) the wrench ``b = [-g, 0]`` the contacts must supply against a unit weight along ``gravity_dir``."""
    return np.concatenate([-np.asarray(gravity_dir, dtype=float), np.zeros(3)])


def stable_mask(wrenches: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Partial force closure of each GC: ``(stable (M,), coefficients k (M, 3q))``.

    Non-negative least squares per GC (scipy's active-set NNLS; ~20 µs for a 6 × 24 problem, so thousands of
    GCs take a fraction of a second, far less than a linear program each): stable iff the residual
    ``|W k - b|`` is below ``STABLE_TOL |b|``.
    """
    m, _, cols = wrenches.shape
    coeffs = np.zeros((m, cols))
    residual = np.empty(m)
    for i in range(m):
        coeffs[i], residual[i] = nnls(wrenches[i], target)
    return residual <= STABLE_TOL * np.linalg.norm(target), coeffs


def least_norm_coefficients(wrenches: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each GC the cone-edge coefficients of least Euclidean norm that hold the object:
    ``min |k|^2`` s.t. ``W k = b, k >= 0``.

    This spreads the load over the contacts and over each cone's edges (a symmetric support gets equal,
    frictionless forces; a pinch squeezes no harder than needed), which suits the loads of the topology
    optimisation better than a vertex of the feasible set. Solved per GC as the non-negative least-squares
    problem ``min |k|^2 + PENALTY^2 |W k - b|^2`` (equality residual ~|k| / PENALTY^2). Returns
    ``(ok (M,), k (M, 3q))``; ``ok`` is False where the residual exceeds ``EQUALITY_TOL`` (then k is the
    plain least-squares fit of :func:`stable_mask`).
    """
    m, _, cols = wrenches.shape
    ok = np.zeros(m, dtype=bool)
    k = np.zeros((m, cols))
    rhs = np.concatenate([PENALTY * target, np.zeros(cols)])
    for i in range(m):
        a = np.vstack([PENALTY * wrenches[i], np.eye(cols)])
        k[i] = nnls(a, rhs)[0]
        ok[i] = np.linalg.norm(wrenches[i] @ k[i] - target) <= EQUALITY_TOL * np.linalg.norm(target)
        if not ok[i]:
            k[i] = nnls(wrenches[i], target)[0]
    return ok, k


def contact_forces(
    coeffs: np.ndarray, normals: np.ndarray, mu: float, gravity_dir: np.ndarray, sides: int
) -> np.ndarray:
    """(M, 3, 3) force on the object at each contact (N per N of weight, base frame) from coefficients k."""
    edges = cone_edges(normals, mu, gravity_dir, sides)  # (M, 3, q, 3)
    k = coeffs.reshape(edges.shape[:3])
    return np.einsum("mij,mijc->mic", k, edges)


def partial_min_wrench(wrenches: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(M,) the smallest extra wrench (Euclidean norm of ``[force, torque / L]``, per N of weight) that
    breaks partial force closure: the distance from ``b`` to the boundary of the cone spanned by the
    contact wrenches.

    For ``b`` inside the polyhedral cone this is the least distance from ``b`` to the hyperplanes of the cone's
    facets, found (as the authors do) from the convex hull of the origin and the unit edge wrenches: its
    facets through the origin are the cone's facets. 0 when ``b`` is outside the cone or the cone has no
    interior (the wrenches span fewer than 6 dimensions: any disturbance out of their span breaks the grasp),
    ``inf`` when the cone is the whole wrench space (force closure).
    """
    out = np.zeros(len(wrenches))
    if len(wrenches) == 0:
        return out
    unit = wrenches / np.maximum(np.linalg.norm(wrenches, axis=1, keepdims=True), 1e-300)
    full = np.linalg.matrix_rank(unit) == wrenches.shape[1]
    for i in np.flatnonzero(full):
        pts = np.unique(np.round(unit[i].T, 12), axis=0)
        pts = np.vstack([np.zeros(wrenches.shape[1]), pts])
        try:
            hull = ConvexHull(pts)
        except QhullError:  # ~1 % of 6-D cones trip qhull's facet merging; joggled offsets stay ~1e-12
            hull = ConvexHull(pts, qhull_options="QJ")
        eq = hull.equations  # normal . x + offset <= 0 inside, unit normals
        through = np.abs(eq[:, -1]) < FACET_TOL
        if not through.any():
            out[i] = np.inf
            continue
        out[i] = max(0.0, float(np.min(-(eq[through, :-1] @ target))))
    return out
