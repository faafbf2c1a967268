"""The UR5 tool flange's ISO 9409-1-50-4-M6 bolt pattern, in the flange frame ``tool0`` (metres).

Four bolts on a circle at 45° + k·90° from +x. pg_topopt drills the plate and keeps a column above each bolt
head clear through the whole body (a straight key reaches the head); pg_grasp keeps contacts out of those
columns, where no pad could be.
"""

from __future__ import annotations

import numpy as np


def bolt_centres(bolt_circle_diameter: float) -> np.ndarray:
    """(4, 2) x, y of the bolt axes (m, tool0)."""
    a = np.radians(45.0 + 90.0 * np.arange(4))
    return 0.5 * bolt_circle_diameter * np.stack([np.cos(a), np.sin(a)], axis=1)


def in_bolt_columns(points_tool0: np.ndarray, bolt_circle_diameter: float, radius: float) -> np.ndarray:
    """(N,) True where a point (N, 3), tool0, lies within ``radius`` m of a bolt axis, in front of the flange."""
    p = np.asarray(points_tool0, dtype=float).reshape(-1, 3)
    c = bolt_centres(bolt_circle_diameter)
    d = np.linalg.norm(p[:, None, :2] - c[None], axis=2).min(axis=1)
    return (d < radius) & (p[:, 2] > 0.0)
