"""Flat-shaded triangles in matplotlib 3D axes: the drawing primitives of the report's still pictures.

Everything is drawn in the base frame in millimetres, orthographic, with one key light; views are
(elevation, azimuth) in degrees as matplotlib's ``view_init`` takes them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import trimesh
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from pg_bringup.report.geometry import apply_pose

OBJECT_RGB = (0.62, 0.66, 0.72)
GRIPPER_RGB = (0.93, 0.55, 0.18)
PADS_RGB = (0.20, 0.35, 0.75)
FINGER_RGB = ((0.84, 0.15, 0.16), (0.17, 0.63, 0.17), (0.12, 0.47, 0.71))  # contact / finger 1, 2, 3
FLOOR_RGBA = (0.85, 0.86, 0.88, 1.0)
VIEW = (24.0, -62.0)  # elevation, azimuth (deg): from the robot side (−y) and +x, above the floor
SIDE_VIEW = (0.0, 0.0)  # from +x: the insert direction (+y) runs across the picture
FILM_VIEW = (18.0, -20.0)  # mostly from +x, so that the insert along +y is seen across


@dataclass
class Part:
    """Triangles (F, 3, 3) to draw, base frame, mm, in one colour."""

    triangles: np.ndarray
    rgb: tuple[float, float, float]
    alpha: float = 1.0


def mesh_part(mesh: trimesh.Trimesh, rgb, alpha: float = 1.0, pose: np.ndarray | None = None) -> Part:
    """A mesh's triangles moved by ``pose`` (4×4, mm)."""
    tri = mesh.vertices[mesh.faces]
    return Part(tri if pose is None else apply_pose(pose, tri), rgb, alpha)


def direction(elev: float, azim: float) -> np.ndarray:
    """Unit vector from the scene towards the eye of view (``elev``, ``azim``) in degrees."""
    e, a = math.radians(elev), math.radians(azim)
    return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])


def shade(triangles: np.ndarray, rgb, alpha: float, light: np.ndarray) -> np.ndarray:
    """(F, 4) RGBA per face: ambient plus two-sided Lambert term of the face normal against ``light``
    (two-sided because a decimated or imported mesh may have mixed orientations)."""
    n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.divide(n, length, out=np.zeros_like(n), where=length > 0)
    intensity = 0.42 + 0.58 * np.abs(n @ light)
    rgba = np.empty((len(triangles), 4))
    rgba[:, :3] = np.clip(np.asarray(rgb)[None, :] * intensity[:, None], 0.0, 1.0)
    rgba[:, 3] = alpha
    return rgba


def cube_limits(points: np.ndarray, pad: float = 0.06) -> np.ndarray:
    """(3, 2) axis limits of one cube around ``points`` (equal scale on the three axes)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    half = max(float(np.max(hi - lo)) / 2 * (1 + pad), 1.0)
    mid = (lo + hi) / 2
    return np.stack([mid - half, mid + half], axis=1)


def scene_axes(
    fig: Figure,
    spec: tuple[int, int, int],
    view: tuple[float, float],
    limits: np.ndarray,
    *,
    axes_on: bool = True,
    zoom: float = 1.0,
):
    """Orthographic 3D axes at subplot ``spec`` seeing ``limits`` (3, 2) mm from ``view``."""
    ax = fig.add_subplot(*spec, projection="3d", computed_zorder=False)
    ax.view_init(elev=view[0], azim=view[1])
    ax.set_proj_type("ortho")
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_zlim(*limits[2])
    ax.set_box_aspect((1, 1, 1), zoom=zoom)
    if axes_on:
        # An axis seen end-on (along the view direction) would pile its ticks up in one spot: drop them.
        edge_on = np.abs(direction(*view)) > 0.95
        for axis, name, hide in zip((ax.xaxis, ax.yaxis, ax.zaxis), "xyz", edge_on):
            axis.set_pane_color((1, 1, 1, 0))
            axis._axinfo["grid"]["color"] = (0.85, 0.85, 0.85, 1)
            axis.set_tick_params(labelsize=7, pad=0)
            axis.set_label_text("" if hide else f"{name} [mm]", fontsize=8)
            axis.labelpad = -1
            if hide:
                axis.set_ticks([])
    else:
        ax.set_axis_off()
    return ax


def draw_parts(ax, parts: Sequence[Part], view: tuple[float, float], floor_z: float | None, limits: np.ndarray):
    """All triangles in one collection, so that matplotlib's depth sort orders them across parts; the
    floor (a square at ``floor_z`` mm) underneath everything."""
    light = direction(view[0] + 20.0, view[1] + 15.0)  # a key light a little above and right of the eye
    if floor_z is not None and limits[2, 0] <= floor_z <= limits[2, 1]:
        (x0, x1), (y0, y1) = limits[0], limits[1]
        floor = [[(x0, y0, floor_z), (x1, y0, floor_z), (x1, y1, floor_z), (x0, y1, floor_z)]]
        # The outline keeps the floor visible as a line in a side elevation (elevation 0).
        ax.add_collection3d(
            Poly3DCollection(floor, facecolors=[FLOOR_RGBA], edgecolors="0.55", linewidths=1.0, zorder=0)
        )
    parts = [p for p in parts if len(p.triangles)]
    if not parts:
        return
    tri = np.concatenate([p.triangles for p in parts])
    colors = np.concatenate([shade(p.triangles, p.rgb, p.alpha, light) for p in parts])
    # Edges in the face colour close the hairline seams Agg leaves between antialiased opaque faces; on
    # transparent faces they would draw the triangulation, so those get none.
    edges = colors.copy()
    edges[edges[:, 3] < 1.0, 3] = 0.0
    ax.add_collection3d(Poly3DCollection(tri, facecolors=colors, edgecolors=edges, linewidths=0.25, zorder=1))


def hidden_from(mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Per point: whether ``mesh`` lies between it and an orthographic camera looking along −``eye``
    (points on the surface are lifted 0.5 mm along their normal first, so their own face does not count)."""
    origins = points + 0.5 * normals
    return np.asarray(mesh.ray.intersects_any(origins, np.broadcast_to(eye, origins.shape)), dtype=bool)


def label_contacts(ax, points: np.ndarray, hidden: np.ndarray, offset: float) -> None:
    """Numbered contact markers; a contact behind the object is drawn hollow and faint (markers are
    drawn over the meshes, so without this a hidden contact would look visible)."""
    for i, p in enumerate(points):
        face = "none" if hidden[i] else FINGER_RGB[i]
        alpha = 0.45 if hidden[i] else 1.0
        ax.scatter(
            *p,
            s=36,
            facecolors=face,
            edgecolors=FINGER_RGB[i] if hidden[i] else "black",
            linewidths=1.0,
            depthshade=False,
            zorder=5,
            alpha=alpha,
        )
        ax.text(*(p + offset), f"{i + 1}", fontsize=9, fontweight="bold", color=FINGER_RGB[i], alpha=alpha, zorder=6)
