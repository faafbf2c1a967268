"""``report.html`` of a design record: one self-contained page for the cell engineer.

The page holds the result (and the error of a failed run), pictures of the object with its contacts and
friction cones, the skeleton, the gripper on the object and a filmstrip of the insert, plots of the
optimizers' convergence and of the joint trajectories, the verification table, timings, counts, the key
parameters and the record's files. Pictures are rendered offscreen with matplotlib (Agg) and embedded as
base64 PNGs; the CSS is inline; nothing is fetched from elsewhere and no script runs.

Frames and units: the record is in the robot base frame ``base_link`` (metres) except ``object.stl``
(object frame, m) and ``gripper.stl`` / ``gripper_pads.stl`` (flange frame ``tool0``, millimetres).
Everything is drawn in the base frame in millimetres. Whatever the record lacks (a failed run has no
gripper and maybe no trajectory) is named on the page instead of drawn.
"""

from __future__ import annotations

import base64
import html
import io
import json
import math
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # offscreen: no display on the cell PC or in CI

import matplotlib.pyplot as plt
import numpy as np
import trimesh
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from pg_core.record import REPORT_NAME, RecordError, validate_record
from pg_core.robot import default_robot
from pg_core.transforms import pose_to_matrix

MM = 1000.0  # mm per m
PICTURE_FACES = 12000  # faces drawn per still picture at most (decimated above): Agg time grows with them
FILM_FACES = 3000  # faces per filmstrip frame
FILM_FRAMES = 5
DPI = 100

OBJECT_RGB = (0.62, 0.66, 0.72)
GRIPPER_RGB = (0.93, 0.55, 0.18)
PADS_RGB = (0.20, 0.35, 0.75)
FINGER_RGB = ((0.84, 0.15, 0.16), (0.17, 0.63, 0.17), (0.12, 0.47, 0.71))  # contact / finger 1, 2, 3
FLOOR_RGBA = (0.85, 0.86, 0.88, 1.0)
VIEW = (24.0, -62.0)  # elevation, azimuth (deg): from the robot side (−y) and +x, above the floor
SIDE_VIEW = (0.0, 0.0)  # from +x: the insert direction (+y) runs across the picture
FILM_VIEW = (18.0, -20.0)  # mostly from +x, so that the insert along +y is seen across


class MissingPartError(Exception):
    """A picture or table cannot be made from this record; the message says why."""


# --- the record's contents --------------------------------------------------------------------------------


@dataclass
class RecordView:
    """What the report draws, read from a record folder. Lengths in mm; poses are base-frame 4×4 with
    translations in mm. ``notes`` collects what could not be read, for the page."""

    folder: Path
    record: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    object_mesh: trimesh.Trimesh | None = None  # base frame, mm
    gripper: trimesh.Trimesh | None = None  # tool0 frame, mm
    pads: trimesh.Trimesh | None = None  # tool0 frame, mm
    keyframes: np.ndarray | None = None  # (n, 6) rad
    flange: np.ndarray | None = None  # (n, 4, 4) tool0 at each keyframe, base frame, mm
    trajectory: tuple[np.ndarray, list[str], np.ndarray, np.ndarray] | None = None  # t, phases, q, qd
    missing: dict[str, str] = field(default_factory=dict)  # part → why it is absent
    _coarse: dict[tuple[int, int], trimesh.Trimesh] = field(default_factory=dict)

    def coarse(self, mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
        """``mesh`` (one of this view's) decimated to ``max_faces``, computed once per budget."""
        key = (id(mesh), max_faces)
        if key not in self._coarse:
            self._coarse[key] = decimate(mesh, max_faces)
        return self._coarse[key]

    @property
    def grasp_pose(self) -> np.ndarray | None:
        """tool0 at the grasp (the last keyframe), base frame, mm."""
        return None if self.flange is None else self.flange[-1]

    def contacts(self) -> tuple[np.ndarray, np.ndarray]:
        """Contact positions (3, 3) mm and outward unit normals (3, 3), base frame."""
        grasp = self.record.get("grasp") or {}
        contacts = grasp.get("contacts") or []
        if len(contacts) == 0:
            raise MissingPartError("the record holds no grasp (no candidate was chosen)")
        p = np.array([c["position"] for c in contacts], dtype=float) * MM
        n = np.array([c["normal"] for c in contacts], dtype=float)
        return p, n / np.linalg.norm(n, axis=1, keepdims=True)

    def skeleton_base(self) -> np.ndarray:
        """(3, m, 3) finger polylines at the grasp pose, base frame, mm."""
        skeleton = self.record.get("skeleton")
        if not skeleton:
            raise MissingPartError("the record holds no skeleton (the trajectory stage did not finish)")
        if self.grasp_pose is None:
            raise MissingPartError("the record holds no keyframes to place the skeleton")
        return _apply(self.grasp_pose, np.asarray(skeleton, dtype=float) * MM)


def load_view(record_dir: str | Path) -> RecordView:
    """Read design.json and the meshes and trajectory beside it; never raises for a missing or bad part."""
    folder = Path(record_dir)
    view = RecordView(folder, {})
    path = folder / "design.json"
    try:
        view.record = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        view.notes.append(f"design.json could not be read: {exc}")
        return view
    try:
        validate_record(view.record)
    except RecordError as exc:
        view.notes.append(f"design.json does not follow the schema ({exc}); showing what it holds")
    obj = view.record.get("object") or {}
    mesh = _read_mesh(folder, obj.get("mesh", "object.stl"), view, "object")
    if mesh is not None:
        try:
            mesh.apply_transform(pose_to_matrix(obj.get("pose_in_base")))
            view.object_mesh = mesh.apply_scale(MM)
        except (TypeError, ValueError) as exc:
            view.missing["object"] = f"object.pose_in_base is not a pose: {exc}"
    gripper = view.record.get("gripper")
    if gripper:
        view.gripper = _read_mesh(folder, gripper.get("mesh", "gripper.stl"), view, "gripper")
        view.pads = _read_mesh(folder, gripper.get("pads", "gripper_pads.stl"), view, "pads")
    else:
        view.missing["gripper"] = "the record holds no gripper (the run ended before the topology stage finished)"
    keyframes = view.record.get("keyframes")
    if keyframes:
        view.keyframes = np.asarray(keyframes, dtype=float)
        view.flange = default_robot().fk_batch(view.keyframes)
        view.flange[:, :3, 3] *= MM
    else:
        view.missing["keyframes"] = "the record holds no keyframes (no trajectory was found)"
    view.trajectory = _read_trajectory(folder, view)
    return view


def _read_mesh(folder: Path, name: str, view: RecordView, part: str) -> trimesh.Trimesh | None:
    path = folder / name
    if not path.is_file():
        view.missing[part] = f"{name} is not in the record folder"
        return None
    try:
        mesh = trimesh.load(path, force="mesh")
    except Exception as exc:  # trimesh raises many types for a damaged file; the page names it
        view.missing[part] = f"{name} could not be read: {exc}"
        return None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        view.missing[part] = f"{name} holds no triangles"
        return None
    return mesh


def _read_trajectory(folder: Path, view: RecordView):
    from pg_traj.timing import read_trajectory_csv  # the writer's own reader (imports ruckig: keep it lazy)

    path = folder / "trajectory.csv"
    if not path.is_file():
        view.missing["trajectory"] = "trajectory.csv is not in the record folder (no pick was timed)"
        return None
    try:
        t, phases, q, qd = read_trajectory_csv(path)
    except (OSError, ValueError, IndexError) as exc:
        view.missing["trajectory"] = f"trajectory.csv could not be read: {exc}"
        return None
    if len(t) < 2 or q.shape[1] != 6 or qd.shape[1] != 6:
        view.missing["trajectory"] = f"trajectory.csv holds {len(t)} samples of {q.shape[1]} joints"
        return None
    return t, phases, q, qd


# --- geometry helpers ------------------------------------------------------------------------------------


def _apply(t: np.ndarray, points: np.ndarray) -> np.ndarray:
    return points @ t[:3, :3].T + t[:3, 3]


def decimate(mesh: trimesh.Trimesh, max_faces: int) -> trimesh.Trimesh:
    """A mesh of at most about ``max_faces`` faces by vertex clustering (vertices snapped to a grid and
    merged, collapsed faces dropped): coarse but fast, and it keeps the silhouette, which is what a
    picture needs. The cell grows until the budget is met."""
    if len(mesh.faces) <= max_faces:
        return mesh
    # Edge length of triangles that would tile the surface with max_faces faces.
    cell = math.sqrt(4.0 * mesh.area / (math.sqrt(3.0) * max_faces))
    v, f = mesh.vertices, mesh.faces
    for _ in range(8):
        cells = np.floor((v - v.min(axis=0)) / cell).astype(np.int64)
        span = cells.max(axis=0) + 1
        keys = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]  # one integer per cell: a 1-D unique
        _, inverse, counts = np.unique(keys, return_inverse=True, return_counts=True)
        centres = np.zeros((len(counts), 3))
        np.add.at(centres, inverse, v)
        centres /= counts[:, None]
        nf = inverse[f]
        nf = nf[(nf[:, 0] != nf[:, 1]) & (nf[:, 1] != nf[:, 2]) & (nf[:, 0] != nf[:, 2])]
        s = np.sort(nf, axis=1)
        n = len(counts)
        _, first = np.unique((s[:, 0] * n + s[:, 1]) * n + s[:, 2], return_index=True)  # one face per triple
        faces = nf[np.sort(first)]
        if len(faces) <= max_faces:
            break
        cell *= 1.3
    return trimesh.Trimesh(centres, faces, process=False)


def _basis(axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors orthogonal to unit ``axis`` and to each other."""
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    return u, np.cross(axis, u)


def _fan(centre: np.ndarray, rim: np.ndarray) -> np.ndarray:
    """(k, 3, 3) triangles from ``centre`` to consecutive points of the closed ``rim`` (k+1, 3)."""
    return np.stack([np.broadcast_to(centre, (len(rim) - 1, 3)), rim[:-1], rim[1:]], axis=1)


def _ring(centre: np.ndarray, axis: np.ndarray, radius: float, sides: int) -> np.ndarray:
    u, v = _basis(axis)
    a = np.linspace(0.0, 2.0 * np.pi, sides + 1)
    return centre + radius * (np.outer(np.cos(a), u) + np.outer(np.sin(a), v))


def cone_triangles(apex: np.ndarray, axis: np.ndarray, half_angle: float, height: float, sides: int = 24):
    """(sides, 3, 3) triangles of a cone's mantle: apex at ``apex``, opening along unit ``axis``, half
    opening angle ``half_angle`` (rad), ``height`` along the axis."""
    return _fan(apex, _ring(apex + height * axis, axis, height * math.tan(half_angle), sides))


def disc_triangles(centre: np.ndarray, normal: np.ndarray, radius: float, sides: int = 32) -> np.ndarray:
    """(sides, 3, 3) triangle fan of a disc."""
    return _fan(centre, _ring(centre, normal, radius, sides))


# --- drawing ---------------------------------------------------------------------------------------------


@dataclass
class Part:
    """Triangles (F, 3, 3) to draw, base frame, mm, in one colour."""

    triangles: np.ndarray
    rgb: tuple[float, float, float]
    alpha: float = 1.0


def mesh_part(mesh: trimesh.Trimesh, rgb, alpha: float = 1.0, pose: np.ndarray | None = None) -> Part:
    """A mesh's triangles moved by ``pose`` (4×4, mm)."""
    tri = mesh.vertices[mesh.faces]
    return Part(tri if pose is None else _apply(pose, tri), rgb, alpha)


def _direction(elev: float, azim: float) -> np.ndarray:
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


def _cube_limits(points: np.ndarray, pad: float = 0.06) -> np.ndarray:
    """(3, 2) axis limits of one cube around ``points`` (equal scale on the three axes)."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    half = max(float(np.max(hi - lo)) / 2 * (1 + pad), 1.0)
    mid = (lo + hi) / 2
    return np.stack([mid - half, mid + half], axis=1)


def _scene_axes(
    fig: Figure,
    spec: tuple[int, int, int],
    view: tuple[float, float],
    limits: np.ndarray,
    *,
    axes_on: bool = True,
    zoom: float = 1.0,
):
    ax = fig.add_subplot(*spec, projection="3d", computed_zorder=False)
    ax.view_init(elev=view[0], azim=view[1])
    ax.set_proj_type("ortho")
    ax.set_xlim(*limits[0])
    ax.set_ylim(*limits[1])
    ax.set_zlim(*limits[2])
    ax.set_box_aspect((1, 1, 1), zoom=zoom)
    if axes_on:
        # An axis seen end-on (along the view direction) would pile its ticks up in one spot: drop them.
        edge_on = np.abs(_direction(*view)) > 0.95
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
    light = _direction(view[0] + 20.0, view[1] + 15.0)  # a key light a little above and right of the eye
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


def _png(fig: Figure) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI, facecolor="white", bbox_inches="tight", pad_inches=0.08)
    plt.close(fig)
    return buf.getvalue()


def _floor_mm(view: RecordView) -> float:
    scene = (view.record.get("parameters") or {}).get("scene") or {}
    return float(scene.get("floor_z", 0.0)) * MM


def _mu(view: RecordView) -> float:
    grasp = (view.record.get("parameters") or {}).get("grasp") or {}
    if "mu" not in grasp:
        raise MissingPartError("parameters.grasp.mu is not in the record")
    return float(grasp["mu"])


def _need_object(view: RecordView) -> trimesh.Trimesh:
    if view.object_mesh is None:
        raise MissingPartError(view.missing.get("object", "the record holds no object mesh"))
    return view.object_mesh


def hidden_from(mesh: trimesh.Trimesh, points: np.ndarray, normals: np.ndarray, eye: np.ndarray) -> np.ndarray:
    """Per point: whether ``mesh`` lies between it and an orthographic camera looking along −``eye``
    (points on the surface are lifted 0.5 mm along their normal first, so their own face does not count)."""
    origins = points + 0.5 * normals
    return np.asarray(mesh.ray.intersects_any(origins, np.broadcast_to(eye, origins.shape)), dtype=bool)


def _label_contacts(ax, points: np.ndarray, hidden: np.ndarray, offset: float) -> None:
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


def picture_contacts(view: RecordView) -> bytes:
    """The object with the three contacts and their friction cones (half-angle atan μ, drawn outward
    along the normals), from two sides."""
    obj = _need_object(view)
    points, normals = view.contacts()
    mu = _mu(view)
    size = float(np.linalg.norm(obj.extents))
    height = 0.22 * size
    cones = [
        Part(cone_triangles(p, n, math.atan(mu), height), FINGER_RGB[i], 0.55)
        for i, (p, n) in enumerate(zip(points, normals))
    ]
    parts = [mesh_part(view.coarse(obj, PICTURE_FACES), OBJECT_RGB), *cones]
    allpts = np.concatenate([obj.vertices, *(c.triangles.reshape(-1, 3) for c in cones)])
    limits = _cube_limits(allpts)
    fig = plt.figure(figsize=(11, 5.2))
    for k, v in enumerate((VIEW, (VIEW[0], VIEW[1] + 180.0))):
        ax = _scene_axes(fig, (1, 2, k + 1), v, limits)
        draw_parts(ax, parts, v, _floor_mm(view), limits)
        _label_contacts(ax, points, hidden_from(obj, points, normals, _direction(*v)), 0.04 * size)
        ax.set_title("from the robot side (−y, +x)" if k == 0 else "from behind (+y, −x)", fontsize=10)
    fig.suptitle(
        f"Object, contacts 1–3 (hollow: hidden behind the object) and friction cones "
        f"(μ = {mu:g}, half-angle {math.degrees(math.atan(mu)):.1f}°)",
        fontsize=11,
    )
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.03, top=0.88, wspace=0.05)
    return _png(fig)


def _flange_disc(view: RecordView, pose: np.ndarray) -> Part:
    topopt = (view.record.get("parameters") or {}).get("topopt") or {}
    radius = float(topopt.get("mount_diameter", 0.063)) * MM / 2
    return Part(disc_triangles(pose[:3, 3], pose[:3, 2], radius), (0.25, 0.25, 0.28), 0.55)


def picture_skeleton(view: RecordView) -> bytes:
    """The skeleton's three finger polylines from the flange origin to the contacts at the grasp pose,
    with the (transparent) object and the flange plate."""
    obj = _need_object(view)
    fingers = view.skeleton_base()
    pose = view.grasp_pose
    parts = [mesh_part(view.coarse(obj, PICTURE_FACES), OBJECT_RGB, 0.28), _flange_disc(view, pose)]
    allpts = np.concatenate([obj.vertices, fingers.reshape(-1, 3), parts[1].triangles.reshape(-1, 3)])
    limits = _cube_limits(allpts)
    fig = plt.figure(figsize=(11, 5.2))
    for k, v in enumerate((VIEW, (89.9, -90.0))):
        ax = _scene_axes(fig, (1, 2, k + 1), v, limits)
        draw_parts(ax, parts, v, _floor_mm(view), limits)
        for i, finger in enumerate(fingers):
            ax.plot(*finger.T, color=FINGER_RGB[i], lw=2.6, marker="o", ms=3.5, zorder=4)
        ax.scatter(*pose[:3, 3], s=40, color="black", marker="s", depthshade=False, zorder=5)
        tip = pose[:3, 3] + pose[:3, 2] * 0.25 * float(np.linalg.norm(obj.extents))
        ax.plot(*np.stack([pose[:3, 3], tip]).T, color="black", lw=1.0, ls="--", zorder=4)
        ax.set_title("from the robot side (−y, +x)" if k == 0 else "from above", fontsize=10)
    fig.suptitle(
        "Skeleton at the grasp pose: fingers 1–3 from the flange origin (■) to the contacts; dashed: tool axis",
        fontsize=11,
    )
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.03, top=0.88, wspace=0.05)
    return _png(fig)


def _gripper_parts(view: RecordView, pose: np.ndarray, max_faces: int) -> list[Part]:
    if view.gripper is None:
        raise MissingPartError(view.missing.get("gripper", "the record holds no gripper"))
    parts = [mesh_part(view.coarse(view.gripper, max_faces), GRIPPER_RGB, pose=pose)]
    if view.pads is not None:
        parts.append(mesh_part(view.coarse(view.pads, max_faces // 4), PADS_RGB, pose=pose))
    return parts


def picture_gripper(view: RecordView) -> bytes:
    """The gripper (orange, pads blue) on the object at the grasp pose, from two sides."""
    obj = _need_object(view)
    if view.gripper is None:
        raise MissingPartError(view.missing.get("gripper", "the record holds no gripper"))
    if view.grasp_pose is None:
        raise MissingPartError(view.missing.get("keyframes", "the record holds no grasp pose"))
    parts = [
        mesh_part(view.coarse(obj, PICTURE_FACES // 3), OBJECT_RGB),
        *_gripper_parts(view, view.grasp_pose, PICTURE_FACES),
    ]
    limits = _cube_limits(np.concatenate([p.triangles.reshape(-1, 3) for p in parts]))
    fig = plt.figure(figsize=(11, 5.2))
    for k, v in enumerate((VIEW, SIDE_VIEW)):
        ax = _scene_axes(fig, (1, 2, k + 1), v, limits)
        draw_parts(ax, parts, v, _floor_mm(view), limits)
        ax.set_title("from the robot side (−y, +x)" if k == 0 else "side elevation from +x", fontsize=10)
    fig.suptitle("Gripper on the object at the grasp pose (orange: printed body, blue: pads)", fontsize=11)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.03, top=0.88, wspace=0.05)
    return _png(fig)


def _along_keyframes(keyframes: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Joint values at path parameters ``s`` ∈ [0, n−1] on the piecewise-linear keyframe path (the insert
    is timed on these straight joint-space lines)."""
    i = np.clip(np.floor(s).astype(int), 0, len(keyframes) - 2)
    w = (s - i)[:, None]
    return keyframes[i] * (1 - w) + keyframes[i + 1] * w


def picture_filmstrip(view: RecordView, frames: int = FILM_FRAMES) -> bytes:
    """The insert motion: the gripper (or, without one, the skeleton) and the object at ``frames`` points
    along the keyframes, one viewpoint, one scale; dashed: the flange origin's path."""
    obj = _need_object(view)
    if view.keyframes is None or len(view.keyframes) < 2:
        raise MissingPartError(view.missing.get("keyframes", "the record holds fewer than two keyframes"))
    robot = default_robot()
    n = len(view.keyframes)
    poses = robot.fk_batch(_along_keyframes(view.keyframes, np.linspace(0, n - 1, frames)))
    poses[:, :3, 3] *= MM
    path = robot.fk_batch(_along_keyframes(view.keyframes, np.linspace(0, n - 1, 120)))[:, :3, 3] * MM
    skeleton = None if view.gripper is not None else view.record.get("skeleton")
    if view.gripper is None and not skeleton:
        raise MissingPartError("the record holds neither a gripper nor a skeleton to show moving")
    obj_part = mesh_part(view.coarse(obj, FILM_FACES // 2), OBJECT_RGB)
    scenes, extra = [], [obj.vertices, path]
    for pose in poses:
        if skeleton is None:
            moving = _gripper_parts(view, pose, FILM_FACES)
            extra += [p.triangles.reshape(-1, 3) for p in moving]
            scenes.append((moving, None))
        else:
            lines = _apply(pose, np.asarray(skeleton, dtype=float) * MM)
            extra.append(lines.reshape(-1, 3))
            scenes.append(([_flange_disc(view, pose)], lines))
    limits = _cube_limits(np.concatenate(extra), pad=0.0)
    fig = plt.figure(figsize=(3.0 * frames, 3.5))
    for k, ((moving, lines), pose) in enumerate(zip(scenes, poses)):
        ax = _scene_axes(fig, (1, frames, k + 1), FILM_VIEW, limits, axes_on=False, zoom=1.45)
        draw_parts(ax, [obj_part, *moving], FILM_VIEW, _floor_mm(view), limits)
        if lines is not None:
            ax.add_collection3d(Line3DCollection(list(lines), colors=FINGER_RGB, linewidths=2.2, zorder=4))
        ax.plot(*path.T, color="black", lw=0.8, ls="--", zorder=4)
        ax.scatter(*pose[:3, 3], s=14, color="black", depthshade=False, zorder=5)
        where = "approach" if k == 0 else ("grasp" if k == frames - 1 else f"{100 * k / (frames - 1):.0f} %")
        ax.set_title(f"{k + 1}. {where}", fontsize=13)
    what = "gripper" if skeleton is None else "skeleton (no gripper in the record)"
    fig.suptitle(f"Insert motion along the {n} keyframes: {what} and object, base frame", fontsize=15)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.78, wspace=0.0)
    return _png(fig)


def _series(rows: Iterable, width: int) -> np.ndarray:
    """History rows → float array (k, width); JSON nulls (non-finite values) become NaN."""
    out = [[np.nan if v is None else float(v) for v in row[:width]] for row in rows if len(row) >= width]
    return np.array(out, dtype=float).reshape(-1, width)


def _log_or_linear(ax, values: np.ndarray, axis: str = "y") -> None:
    finite = values[np.isfinite(values)]
    scale = "log" if finite.size and np.all(finite > 0) else "symlog"
    (ax.set_yscale if axis == "y" else ax.set_xscale)(scale)


def plot_convergence(view: RecordView) -> bytes:
    """Best cost of the trajectory optimizer against evaluations (log scale) and compliance and volume
    fraction of the topology optimization against iterations."""
    history = view.record.get("history") or {}
    traj = _series(history.get("trajectory") or [], 2)
    topo = _series(history.get("topology") or [], 3)
    panels = [p for p, rows in (("trajectory", traj), ("topology", topo)) if len(rows)]
    if not panels:
        raise MissingPartError("the record holds no optimizer history")
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.6), squeeze=False)
    for ax, panel in zip(axes[0], panels):
        if panel == "trajectory":
            ok = np.isfinite(traj[:, 1])
            ax.step(traj[ok, 0], traj[ok, 1], where="post", color="#1f77b4", lw=1.6)
            _log_or_linear(ax, traj[ok, 1])
            ax.set_xlabel("objective evaluations")
            ax.set_ylabel("best cost")
            ax.set_title(f"Trajectory + skeleton (CRS2): best {np.nanmin(traj[:, 1]):.4g}", fontsize=10)
        else:
            ax.plot(topo[:, 0], topo[:, 1], color="#d62728", lw=1.6, marker=".", ms=4)
            _log_or_linear(ax, topo[:, 1])
            ax.set_xlabel("iteration")
            ax.set_ylabel("compliance [J]", color="#d62728")
            twin = ax.twinx()
            twin.plot(topo[:, 0], topo[:, 2], color="#2ca02c", lw=1.4, ls="--")
            twin.set_ylabel("volume fraction", color="#2ca02c")
            twin.set_ylim(0, max(1e-3, float(np.nanmax(topo[:, 2])) * 1.15))
            ax.set_title(f"Topology (SIMP, OC): {len(topo)} iterations", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return _png(fig)


def phase_spans(t: np.ndarray, phases: Sequence[str]) -> list[tuple[str, float, float]]:
    """(name, start s, end s) of each run of equal phase names. A phase starts at the previous phase's
    last sample (the trajectory CSV gives each segment's shared first sample to the phase before)."""
    spans: list[tuple[str, float, float]] = []
    start = 0
    for k in range(1, len(phases) + 1):
        if k == len(phases) or phases[k] != phases[start]:
            spans.append((phases[start], float(t[max(start - 1, 0)]), float(t[k - 1])))
            start = k
    return spans


def _velocity_limit(view: RecordView) -> float | None:
    driver = (view.record.get("parameters") or {}).get("driver") or {}
    if "max_velocity" not in driver:
        return None
    limit = min(float(driver["max_velocity"]), float(np.min(default_robot().velocity_limit)))
    return limit * float(driver.get("speed_scaling", 1.0))


def plot_joints(view: RecordView) -> bytes:
    """Joint positions and velocities against time from trajectory.csv, phases shaded and named; dashed:
    the velocity limit used for timing."""
    if view.trajectory is None:
        raise MissingPartError(view.missing.get("trajectory", "the record holds no trajectory"))
    t, phases, q, qd = view.trajectory
    names = [n.removesuffix("_joint") for n in (view.record.get("robot") or {}).get("joint_names", [])]
    names = names if len(names) == 6 else [f"joint {j + 1}" for j in range(6)]
    fig, (ax_q, ax_v) = plt.subplots(2, 1, figsize=(11, 6.2), sharex=True)
    colors = plt.get_cmap("tab10").colors
    for j in range(6):
        ax_q.plot(t, q[:, j], color=colors[j], lw=1.4, label=names[j])
        ax_v.plot(t, qd[:, j], color=colors[j], lw=1.4)
    limit = _velocity_limit(view)
    if limit is not None:
        for sign in (-1, 1):
            ax_v.axhline(sign * limit, color="0.4", lw=0.8, ls="--")
    shades = ("#eef3fb", "#fdf3e7", "#eef8ee", "#f6eef8", "#f2f2f2")
    order = list(dict.fromkeys(phases))
    for name, a, b in phase_spans(t, phases):
        for ax in (ax_q, ax_v):
            ax.axvspan(a, b, color=shades[order.index(name) % len(shades)], zorder=0)
            ax.axvline(a, color="0.7", lw=0.6, zorder=0)
        ax_q.text((a + b) / 2, 1.01, name, transform=ax_q.get_xaxis_transform(), ha="center", va="bottom", fontsize=9)
    ax_q.set_ylabel("position [rad]")
    ax_v.set_ylabel("velocity [rad/s]")
    ax_v.set_xlabel("time [s]")
    ax_q.legend(ncol=6, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.02), frameon=False)
    for ax in (ax_q, ax_v):
        ax.grid(True, alpha=0.3)
        ax.set_xlim(t[0], t[-1])
    fig.tight_layout(h_pad=2.2)
    return _png(fig)


# --- the page -------------------------------------------------------------------------------------------

CSS = """
body{font-family:-apple-system,"Segoe UI",Roboto,"DejaVu Sans",Arial,sans-serif;margin:0;background:#f3f4f6;
color:#1f2328;font-size:14px;line-height:1.45}
main{max-width:1160px;margin:0 auto;padding:20px 24px 40px}
header.result{border-radius:8px;padding:16px 20px;margin-bottom:16px;color:#fff}
header.ok{background:#1a7f37} header.failed{background:#b42318}
header h1{margin:0 0 4px;font-size:24px} header .meta{opacity:.92;font-size:13px}
.badge{display:inline-block;font-weight:700;letter-spacing:.05em;background:rgba(255,255,255,.2);
border:1px solid rgba(255,255,255,.6);border-radius:4px;padding:1px 8px;margin-right:8px;font-size:14px;
vertical-align:middle}
.error{background:#fff;color:#b42318;border-radius:6px;padding:8px 12px;margin-top:10px;font-size:14px}
.error b{color:#7a1a10}
section{background:#fff;border-radius:8px;padding:14px 20px 16px;margin:0 0 16px;
box-shadow:0 1px 2px rgba(0,0,0,.06)}
h2{font-size:17px;margin:0 0 10px;padding-bottom:6px;border-bottom:1px solid #e5e7eb}
h3{font-size:14px;margin:14px 0 6px}
.cards{display:grid;grid-template-columns:repeat(auto-fill,minmax(170px,1fr));gap:10px}
.card{background:#f8fafc;border:1px solid #e5e7eb;border-radius:6px;padding:8px 12px}
.card .k{font-size:12px;color:#57606a} .card .v{font-size:19px;font-weight:600}
table{border-collapse:collapse;width:100%;font-size:13px}
th,td{text-align:left;padding:4px 8px;border-bottom:1px solid #eaecef;vertical-align:top}
th{background:#f6f8fa;font-weight:600} th.n{text-align:right}
td.n{text-align:right;font-variant-numeric:tabular-nums;white-space:nowrap}
tr:nth-child(even) td{background:#fbfcfd}
td.pass{color:#1a7f37;font-weight:700;background:#dafbe1!important}
td.fail{color:#b42318;font-weight:700;background:#ffebe9!important}
figure{margin:8px 0 4px} figure img{width:100%;height:auto;border:1px solid #eaecef;border-radius:4px}
figcaption{font-size:12px;color:#57606a;margin-top:2px}
.missing{background:#fff8e5;border:1px solid #f0d68a;color:#6b4d00;border-radius:6px;padding:8px 12px;
margin:6px 0}
.note{color:#57606a;font-size:12px}
.two{display:grid;grid-template-columns:1fr 1fr;gap:20px}
.bar{display:inline-block;height:9px;background:#4c8bf5;border-radius:2px;vertical-align:middle}
details summary{cursor:pointer;color:#0b5cad;margin:8px 0}
code{font-family:"DejaVu Sans Mono",Menlo,Consolas,monospace;font-size:12px}
footer{color:#57606a;font-size:12px;text-align:center;margin-top:8px}
"""

KEY_PARAMETERS = (  # (section, name, label) shown first; all parameters follow in a folded table
    ("grasp", "mu", "μ (friction coefficient)"),
    ("traj", "floor_clearance", "h (flange clearance above the floor)"),
    ("topopt", "voxel", "voxel edge"),
    ("traj", "population", "CRS2 population"),
    ("traj", "max_evals", "evaluation budget per candidate"),
    ("traj", "n_keyframes", "keyframes n"),
    ("traj", "finger_joints", "joints per finger m"),
    ("grasp", "cone_sides", "friction cone sides"),
    ("topopt", "volume_fraction", "volume fraction"),
    ("topopt", "iterations", "topology iterations"),
    ("topopt", "object_mass", "object mass"),
    ("driver", "control_rate", "control rate"),
    ("driver", "speed_scaling", "speed scaling"),
    ("driver", "lift_height", "lift height"),
)
TIMING_STAGES = (
    ("candidates_s", "grasp candidates"),
    ("trajectory_s", "trajectory + skeleton"),
    ("topology_s", "topology optimization"),
    ("verification_s", "verification"),
    ("execution_s", "execution (pick)"),
)

e = html.escape


def fmt(x: Any, digits: int = 4) -> str:
    """A number for a table: ``digits`` significant digits, scientific only when very large or small."""
    if x is None:
        return "—"
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float):
        if not math.isfinite(x):
            return str(x)
        if x != 0 and (abs(x) >= 1e5 or abs(x) < 1e-3):
            return f"{x:.{digits - 1}e}"
        return f"{x:.{digits}g}"
    if isinstance(x, (list, tuple)):
        return "[" + ", ".join(fmt(v, digits) for v in x) + "]"
    return str(x)


def _vec(v: Sequence[float], scale: float = 1.0, decimals: int = 2) -> str:
    """``(x, y, z)`` with fixed decimals; ``+ 0.0`` turns a rounded −0 into 0."""
    return "(" + ", ".join(f"{round(float(x) * scale, decimals) + 0.0:.{decimals}f}" for x in v) + ")"


def table(headers: Sequence[str], rows: Iterable[Sequence[str]], numeric: Sequence[int] = ()) -> str:
    """An HTML table; cells are HTML already (escape text before); columns in ``numeric`` align right.
    A cell may be a (html, css class) pair."""
    head = "".join(f'<th class="n">{e(h)}</th>' if i in numeric else f"<th>{e(h)}</th>" for i, h in enumerate(headers))
    body = []
    for row in rows:
        cells = []
        for i, cell in enumerate(row):
            text, cls = cell if isinstance(cell, tuple) else (cell, "n" if i in numeric else "")
            cells.append(f'<td class="{cls}">{text}</td>' if cls else f"<td>{text}</td>")
        body.append("<tr>" + "".join(cells) + "</tr>")
    return f"<table><thead><tr>{head}</tr></thead><tbody>{''.join(body)}</tbody></table>"


def _missing(text: str) -> str:
    return f'<div class="missing">Not available: {e(text)}</div>'


def _section(title: str, body: str, ident: str) -> str:
    return f'<section id="{ident}"><h2>{e(title)}</h2>{body}</section>'


def figure(view: RecordView, render: Callable[[RecordView], bytes], alt: str, caption: str) -> str:
    """An embedded PNG from ``render``, or the reason it cannot be drawn."""
    try:
        png = render(view)
    except MissingPartError as exc:
        return _missing(str(exc))
    except Exception as exc:  # a damaged part must not cost the rest of the report; the page names it
        return _missing(f"{alt} could not be drawn ({type(exc).__name__}: {exc})")
    data = base64.b64encode(png).decode("ascii")
    return (
        f'<figure><img alt="{e(alt)}" src="data:image/png;base64,{data}"><figcaption>{e(caption)}</figcaption></figure>'
    )


def _object_name(record: dict) -> str:
    obj = record.get("object") or {}
    return Path(obj.get("source") or obj.get("mesh") or "object").name


def header(view: RecordView, generated: str) -> str:
    record = view.record
    ok = record.get("success") is True
    obj = record.get("object") or {}
    error = record.get("error") or {}
    badge = "SUCCESS" if ok else "FAILED"
    parts = [
        f'<header class="result {"ok" if ok else "failed"}">',
        f'<h1><span class="badge">{badge}</span>Passive gripper design: {e(_object_name(record))}</h1>',
        '<div class="meta">',
        f"Object file given in <b>{e(str(obj.get('units', '?')))}</b>"
        f"{' (' + e(obj['source']) + ')' if obj.get('source') else ''} · "
        "this page: millimetres, radians, seconds, robot base frame <code>base_link</code> (Z up, floor z = 0) · "
        f"record <code>{e(str(view.folder))}</code> · generated {e(generated)}",
        "</div>",
    ]
    if not ok:
        code = error.get("code", "?")
        parts.append(
            f'<div class="error"><b>{e(str(error.get("name", "ERROR")))} ({e(str(code))})'
            f"{' in stage ' + e(error['stage']) if error.get('stage') else ''}:</b> "
            f"{e(str(error.get('message') or 'the record gives no message'))}</div>"
        )
    parts.append("</header>")
    for note in view.notes:
        parts.append(f'<div class="missing">{e(note)}</div>')
    return "".join(parts)


def summary(view: RecordView) -> str:
    record = view.record
    checks = record.get("verification") or {}
    passed = sum(1 for c in checks.values() if isinstance(c, dict) and c.get("passed") is True)
    gripper = record.get("gripper") or {}
    grasp = record.get("grasp") or {}
    timing = record.get("timing") or {}
    cards = [
        ("result", "success" if record.get("success") is True else "failed"),
        ("verification passed", f"{passed} / {len(checks)}" if checks else "—"),
        ("gripper mass", f"{fmt(gripper.get('mass_g'))} g" if "mass_g" in gripper else "—"),
        ("gripper volume", f"{fmt(gripper.get('volume_cm3'))} cm³" if "volume_cm3" in gripper else "—"),
        ("finger length", f"{fmt(grasp['finger_length'] * MM)} mm" if grasp.get("finger_length") else "—"),
        ("keyframes", str(len(view.keyframes)) if view.keyframes is not None else "—"),
        ("pick duration", f"{view.trajectory[0][-1]:.2f} s" if view.trajectory is not None else "—"),
        ("design time", f"{fmt(timing['total_s'])} s" if timing.get("total_s") is not None else "—"),
    ]
    return (
        '<div class="cards">'
        + "".join(f'<div class="card"><div class="k">{e(k)}</div><div class="v">{e(v)}</div></div>' for k, v in cards)
        + "</div>"
    )


def verification_table(checks: dict[str, Any]) -> str:
    """Name, value, tolerance, unit, PASS/FAIL and detail of each check, in the record's order."""
    if not checks:
        return _missing("the record holds no verification (the run ended before it)")
    rows = []
    for name, c in checks.items():
        c = c if isinstance(c, dict) else {}
        ok = c.get("passed") is True
        rows.append(
            [
                e(name),
                fmt(c.get("value")),
                fmt(c.get("tolerance")),
                e(str(c.get("unit", ""))),
                ("PASS" if ok else "FAIL", "pass" if ok else "fail"),
                e(str(c.get("detail", ""))),
            ]
        )
    return table(["check", "value", "tolerance", "unit", "result", "detail"], rows, numeric=(1, 2))


def grasp_section(view: RecordView) -> str:
    grasp = view.record.get("grasp") or {}
    body = [
        figure(
            view,
            picture_contacts,
            "object with contacts and friction cones",
            "Object in the base frame; the cones open along the outward normals with half-angle atan μ "
            "(the contact force pushes into the object inside the mirrored cone).",
        )
    ]
    if grasp.get("contacts"):
        rows = []
        for i, c in enumerate(grasp["contacts"]):
            force = c.get("force")
            rows.append(
                [str(i + 1), _vec(c["position"], MM, 2), _vec(c["normal"], 1, 3), _vec(force, 1, 3) if force else "—"]
            )
        body.append(table(["contact", "position [mm]", "outward normal", "force per N of weight"], rows))
        wrench = grasp.get("partial_min_wrench", "absent")
        body.append(
            f'<p class="note">partial minimum wrench: '
            f"{'force closure (unbounded)' if wrench is None else fmt(wrench)}"
            f" · finger length {fmt((grasp.get('finger_length') or 0) * MM)} mm"
            f"{' · candidate rank ' + str(grasp['rank']) if 'rank' in grasp else ''}</p>"
        )
    return _section("Grasp: object, contacts and friction cones", "".join(body), "grasp")


def gripper_section(view: RecordView) -> str:
    body = [
        figure(
            view,
            picture_skeleton,
            "skeleton at the grasp pose",
            "The skeleton the trajectory optimizer found: three polylines in the flange frame tool0, "
            "drawn at the grasp pose.",
        )
    ]
    body.append(
        figure(
            view,
            picture_gripper,
            "gripper on the object at the grasp pose",
            "The printed gripper (gripper.stl, tool0 frame, mm) placed at the last keyframe.",
        )
    )
    gripper = view.record.get("gripper") or {}
    if gripper:
        bbox = gripper.get("bbox_mm")
        size = _vec(np.subtract(bbox[1], bbox[0]), 1, 1) if bbox else "—"
        rows = [
            ["mass", f"{fmt(gripper.get('mass_g'))} g"],
            ["volume", f"{fmt(gripper.get('volume_cm3'))} cm³"],
            ["voxel edge", f"{fmt(gripper.get('voxel_mm'))} mm"],
            ["bounding box size (tool0)", f"{size} mm"],
            ["bounding box corners (tool0)", f"{_vec(bbox[0], 1, 1)} – {_vec(bbox[1], 1, 1)} mm" if bbox else "—"],
            [
                "mesh",
                f"<code>{e(str(gripper.get('mesh')))}</code> in {e(str(gripper.get('mesh_units')))}, "
                f"frame <code>{e(str(gripper.get('frame')))}</code>",
            ],
        ]
        body.append(table(["gripper", "value"], rows))
    return _section("Skeleton and gripper", "".join(body), "gripper")


def motion_section(view: RecordView) -> str:
    body = [
        figure(
            view,
            picture_filmstrip,
            "filmstrip of the insert motion",
            "Frames at equal steps along the piecewise-linear joint path through the keyframes "
            "(first = approach, last = grasp); dashed: path of the flange origin.",
        )
    ]
    body.append(
        figure(
            view,
            plot_joints,
            "joint positions and velocities",
            "trajectory.csv at the control rate; shaded: the pick's phases; dashed: the velocity limit "
            "used for timing.",
        )
    )
    if view.trajectory is not None:
        t, phases, _, qd = view.trajectory
        rows = []
        for name, a, b in phase_spans(t, phases):
            sel = (t >= a) & (t <= b)
            rows.append([e(name), f"{a:.3f}", f"{b - a:.3f}", f"{np.max(np.abs(qd[sel])):.3f}"])
        body.append(
            table(["phase", "start [s]", "duration [s]", "max |joint velocity| [rad/s]"], rows, numeric=(1, 2, 3))
        )
    if view.keyframes is not None:
        rows = [
            [
                str(i + 1) + (" (approach)" if i == 0 else " (grasp)" if i == len(view.keyframes) - 1 else ""),
                *(f"{v:.4f}" for v in k),
            ]
            for i, k in enumerate(view.keyframes)
        ]
        names = [n.removesuffix("_joint") for n in (view.record.get("robot") or {}).get("joint_names", [])]
        body.append(
            "<h3>Keyframes [rad]</h3>"
            + table(["keyframe", *(names or [f"q{j}" for j in range(6)])], rows, numeric=range(1, 7))
        )
    return _section("Insert motion and joint trajectories", "".join(body), "motion")


def timing_counts_section(view: RecordView) -> str:
    timing = view.record.get("timing") or {}
    total = timing.get("total_s")
    known = dict(TIMING_STAGES)
    rows = []
    stages = [k for k, _ in TIMING_STAGES if k in timing] + [k for k in timing if k not in known and k != "total_s"]
    for key in stages:
        value = timing[key]
        width = 0 if not (total and value) else max(1, round(180 * value / total))
        rows.append([e(known.get(key, key)), fmt(value), f'<span class="bar" style="width:{width}px"></span>'])
    rows.append(["<b>total</b>", f"<b>{fmt(total)}</b>", ""])
    left = "<h3>Timings</h3>" + table(["stage", "time [s]", ""], rows, numeric=(1,))
    counts = view.record.get("counts") or {}
    right = "<h3>Counts</h3>" + (
        table(["what", "count"], [[e(k), fmt(v)] for k, v in counts.items()], numeric=(1,))
        if counts
        else _missing("the record holds no counts")
    )
    return _section("Timings and counts", f'<div class="two"><div>{left}</div><div>{right}</div></div>', "timing")


def _unit(section: str, name: str) -> str:
    from pg_core.params import ParamError, spec

    try:
        unit = spec(section, name)["unit"]
    except ParamError:
        return ""
    return "" if unit == "1" else unit  # dimensionless


def parameters_section(view: RecordView) -> str:
    params = view.record.get("parameters") or {}
    rows = []
    for section, name, label in KEY_PARAMETERS:
        value = (params.get(section) or {}).get(name)
        unit = _unit(section, name)
        if name == "voxel" and value is not None:  # the voxel reads better in mm
            value, unit = value * MM, "mm"
        rows.append([e(label), f"<code>{section}.{name}</code>", fmt(value), e(unit)])
    body = table(["parameter", "name", "value", "unit"], rows, numeric=(2,))
    full = [
        [f"<code>{e(s)}.{e(n)}</code>", e(fmt(v)), e(_unit(s, n))]
        for s, sec in params.items()
        if isinstance(sec, dict)
        for n, v in sec.items()
    ]
    if full:
        body += (
            f"<details><summary>all {len(full)} parameters</summary>{table(['name', 'value', 'unit'], full)}</details>"
        )
    return _section("Key parameters", body, "parameters")


def _size(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return str(n)


def files_section(view: RecordView) -> str:
    described = view.record.get("files") or {}
    present = {p.name: p for p in sorted(view.folder.iterdir()) if p.is_file() and not p.name.startswith(".")}
    rows = []
    for name in sorted(set(present) | set(described) | {REPORT_NAME}):
        what = described.get(name, "this report" if name == REPORT_NAME else "")
        if name == REPORT_NAME:
            size = "—"
        elif name in present:
            size = _size(present[name].stat().st_size)
        else:
            size = ("missing", "fail")
        rows.append([f"<code>{e(name)}</code>", size, e(what)])
    return _section("Files in the record", table(["file", "size", "what"], rows, numeric=(1,)), "files")


def convergence_section(view: RecordView) -> str:
    return _section(
        "Optimizer convergence",
        figure(
            view,
            plot_convergence,
            "optimizer convergence",
            "Left: best cost of the trajectory and skeleton co-optimization (the chosen candidate) against "
            "objective evaluations. Right: compliance and volume fraction per optimality-criteria iteration.",
        ),
        "convergence",
    )


def render_html(view: RecordView, generated: str | None = None) -> str:
    """The whole page for a loaded record."""
    start = time.perf_counter()
    generated = generated or datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    if not view.record:
        body = header(view, generated) + files_section(view)
    else:
        body = "".join(
            [
                header(view, generated),
                _section("Summary", summary(view), "summary"),
                _section("Verification", verification_table(view.record.get("verification") or {}), "verification"),
                grasp_section(view),
                gripper_section(view),
                motion_section(view),
                convergence_section(view),
                timing_counts_section(view),
                parameters_section(view),
                files_section(view),
            ]
        )
    footer = f"<footer>pg_bringup.report · drawn in {time.perf_counter() - start:.1f} s</footer>"
    title = f"{'SUCCESS' if view.record.get('success') is True else 'FAILED'} · {_object_name(view.record)}"
    return (
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{e(title)}</title>'
        f"<style>{CSS}</style></head><body><main>{body}{footer}</main></body></html>\n"
    )


def write_report(record_dir: str | Path) -> Path:
    """Render ``record_dir/report.html`` from the record in that folder and return its path."""
    folder = Path(record_dir)
    view = load_view(folder)
    out = folder / REPORT_NAME
    tmp = out.with_name(f".{REPORT_NAME}.{os.getpid()}.partial")
    tmp.write_text(render_html(view), encoding="utf-8")
    tmp.replace(out)  # a reader never sees half a page
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m pg_bringup.report RECORD_DIR``: write the report and print its path."""
    import argparse

    parser = argparse.ArgumentParser(description="write report.html for a design record folder")
    parser.add_argument("record_dir", type=Path)
    args = parser.parse_args(argv)
    print(write_report(args.record_dir))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
