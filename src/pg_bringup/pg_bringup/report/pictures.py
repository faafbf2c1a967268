"""The report's still 3D pictures (PNG bytes): contacts and friction cones, the skeleton, the gripper on
the object and a filmstrip of the insert. Base frame, mm; a part the record lacks raises
:class:`MissingPartError` with the reason for the page."""

from __future__ import annotations

import math

import numpy as np
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from pg_bringup.report.geometry import apply_pose, disc_triangles, friction_cones
from pg_bringup.report.load import MM, MissingPartError, RecordView
from pg_bringup.report.raster import plt, png
from pg_bringup.report.shading import (
    FILM_VIEW,
    FINGER_RGB,
    GRIPPER_RGB,
    OBJECT_RGB,
    PADS_RGB,
    SIDE_VIEW,
    VIEW,
    Part,
    cube_limits,
    direction,
    draw_parts,
    hidden_from,
    label_contacts,
    mesh_part,
    scene_axes,
)
from pg_core.robot import default_robot
from pg_core.transforms import pose_to_matrix

PICTURE_FACES = 12000  # faces drawn per still picture at most (decimated above): Agg time grows with them
FILM_FACES = 3000  # faces per filmstrip frame
FILM_FRAMES = 5
CONE_HEIGHT = 0.22  # friction cone length per object diagonal


def picture_contacts(view: RecordView) -> bytes:
    """The object with the three contacts and their friction cones (half-angle atan μ, drawn outward
    along the normals), from two sides."""
    obj = view.need_object()
    points, normals = view.contacts()
    mu = view.mu()
    size = float(np.linalg.norm(obj.extents))
    cones = [
        Part(c, FINGER_RGB[i], 0.55) for i, c in enumerate(friction_cones(points, normals, mu, CONE_HEIGHT * size))
    ]
    parts = [mesh_part(view.coarse(obj, PICTURE_FACES), OBJECT_RGB), *cones]
    allpts = np.concatenate([obj.vertices, *(c.triangles.reshape(-1, 3) for c in cones)])
    limits = cube_limits(allpts)
    fig = plt.figure(figsize=(11, 5.2))
    for k, v in enumerate((VIEW, (VIEW[0], VIEW[1] + 180.0))):
        ax = scene_axes(fig, (1, 2, k + 1), v, limits)
        draw_parts(ax, parts, v, view.floor_mm(), limits)
        label_contacts(ax, points, hidden_from(obj, points, normals, direction(*v)), 0.04 * size)
        ax.set_title("from the robot side (−y, +x)" if k == 0 else "from behind (+y, −x)", fontsize=10)
    fig.suptitle(
        f"Object, contacts 1–3 (hollow: hidden behind the object) and friction cones "
        f"(μ = {mu:g}, half-angle {math.degrees(math.atan(mu)):.1f}°)",
        fontsize=11,
    )
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.03, top=0.88, wspace=0.05)
    return png(fig)


def flange_radius(view: RecordView) -> float:
    """Radius of the tool flange's mount plate, mm."""
    topopt = (view.record.get("parameters") or {}).get("topopt") or {}
    return float(topopt.get("mount_diameter", 0.063)) * MM / 2


def _flange_disc(view: RecordView, pose: np.ndarray) -> Part:
    return Part(disc_triangles(pose[:3, 3], pose[:3, 2], flange_radius(view)), (0.25, 0.25, 0.28), 0.55)


def picture_skeleton(view: RecordView) -> bytes:
    """The skeleton's three finger polylines from the flange origin to the contacts at the grasp pose,
    with the (transparent) object and the flange plate."""
    obj = view.need_object()
    fingers = view.skeleton_base()
    pose = view.grasp_pose
    parts = [mesh_part(view.coarse(obj, PICTURE_FACES), OBJECT_RGB, 0.28), _flange_disc(view, pose)]
    allpts = np.concatenate([obj.vertices, fingers.reshape(-1, 3), parts[1].triangles.reshape(-1, 3)])
    limits = cube_limits(allpts)
    fig = plt.figure(figsize=(11, 5.2))
    for k, v in enumerate((VIEW, (89.9, -90.0))):
        ax = scene_axes(fig, (1, 2, k + 1), v, limits)
        draw_parts(ax, parts, v, view.floor_mm(), limits)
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
    return png(fig)


def _gripper_parts(view: RecordView, pose: np.ndarray, max_faces: int) -> list[Part]:
    if view.gripper is None:
        raise MissingPartError(view.missing.get("gripper", "the record holds no gripper"))
    parts = [mesh_part(view.coarse(view.gripper, max_faces), GRIPPER_RGB, pose=pose)]
    if view.pads is not None:
        parts.append(mesh_part(view.coarse(view.pads, max_faces // 4), PADS_RGB, pose=pose))
    return parts


def picture_gripper(view: RecordView) -> bytes:
    """The gripper (orange, pads blue) on the object at the grasp pose, from two sides."""
    obj = view.need_object()
    if view.gripper is None:
        raise MissingPartError(view.missing.get("gripper", "the record holds no gripper"))
    if view.grasp_pose is None:
        raise MissingPartError(view.missing.get("keyframes", "the record holds no grasp pose"))
    parts = [
        mesh_part(view.coarse(obj, PICTURE_FACES // 3), OBJECT_RGB),
        *_gripper_parts(view, view.grasp_pose, PICTURE_FACES),
    ]
    limits = cube_limits(np.concatenate([p.triangles.reshape(-1, 3) for p in parts]))
    fig = plt.figure(figsize=(11, 5.2))
    for k, v in enumerate((VIEW, SIDE_VIEW)):
        ax = scene_axes(fig, (1, 2, k + 1), v, limits)
        draw_parts(ax, parts, v, view.floor_mm(), limits)
        ax.set_title("from the robot side (−y, +x)" if k == 0 else "side elevation from +x", fontsize=10)
    fig.suptitle("Gripper on the object at the grasp pose (orange: printed body, blue: pads)", fontsize=11)
    fig.subplots_adjust(left=0.02, right=0.98, bottom=0.03, top=0.88, wspace=0.05)
    return png(fig)


def _along_keyframes(keyframes: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Joint values at path parameters ``s`` ∈ [0, n−1] on the piecewise-linear keyframe path (the insert
    is timed on these straight joint-space lines)."""
    i = np.clip(np.floor(s).astype(int), 0, len(keyframes) - 2)
    w = (s - i)[:, None]
    return keyframes[i] * (1 - w) + keyframes[i + 1] * w


def picture_filmstrip(view: RecordView, frames: int = FILM_FRAMES) -> bytes:
    """The insert motion: the gripper (or, without one, the skeleton) and the object at ``frames`` points
    along the keyframes, one viewpoint, one scale; dashed: the flange origin's path."""
    obj = view.need_object()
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
            lines = apply_pose(pose, np.asarray(skeleton, dtype=float) * MM)
            extra.append(lines.reshape(-1, 3))
            scenes.append(([_flange_disc(view, pose)], lines))
    limits = cube_limits(np.concatenate(extra), pad=0.0)
    fig = plt.figure(figsize=(3.0 * frames, 3.5))
    for k, ((moving, lines), pose) in enumerate(zip(scenes, poses)):
        ax = _strip_axes(fig, view, frames, k, [obj_part, *moving], limits)
        if lines is not None:
            ax.add_collection3d(Line3DCollection(list(lines), colors=FINGER_RGB, linewidths=2.2, zorder=4))
        ax.plot(*path.T, color="black", lw=0.8, ls="--", zorder=4)
        ax.scatter(*pose[:3, 3], s=14, color="black", depthshade=False, zorder=5)
        where = "approach" if k == 0 else ("grasp" if k == frames - 1 else f"{100 * k / (frames - 1):.0f} %")
        ax.set_title(f"{k + 1}. {where}", fontsize=13)
    what = "gripper" if skeleton is None else "skeleton (no gripper in the record)"
    fig.suptitle(f"Insert motion along the {n} keyframes: {what} and object, base frame", fontsize=15)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.78, wspace=0.0)
    return png(fig)


def _strip_axes(fig, view: RecordView, frames: int, index: int, parts: list[Part], limits) -> object:
    """Frame ``index`` of a strip of ``frames`` pictures, ``parts`` drawn in it (one viewpoint and scale)."""
    ax = scene_axes(fig, (1, frames, index + 1), FILM_VIEW, limits, axes_on=False, zoom=1.45)
    draw_parts(ax, parts, FILM_VIEW, view.floor_mm(), limits)
    return ax


def pickup_frames(view: RecordView) -> list[tuple[str, float, np.ndarray, np.ndarray]]:
    """The physics block's pickup frames as (label, time s, flange pose, object pose), poses 4×4 in the
    base frame in mm; :class:`MissingPartError` when the record holds none."""
    physics = view.record.get("physics")
    frames = physics.get("pickup_frames") if isinstance(physics, dict) else None
    if not frames:
        raise MissingPartError("the physics block holds no pickup frames (./pg simulate RECORD_DIR adds them)")
    out = []
    for frame in frames:
        flange, placed = pose_to_matrix(frame["flange_pose"]), pose_to_matrix(frame["object_pose"])
        flange[:3, 3] *= MM
        placed[:3, 3] *= MM
        out.append((str(frame["label"]), float(frame["time_s"]), flange, placed))
    return out


def picture_pickup(view: RecordView) -> bytes:
    """Trial 0 of the physics check as simulated: the gripper at the flange's pose and the object at its
    simulated pose, at each of the record's pickup frames (one viewpoint, one scale)."""
    obj = view.need_object()
    if view.object_pose is None:
        raise MissingPartError(view.missing.get("object", "the record holds no object pose"))
    frames = pickup_frames(view)
    coarse = view.coarse(obj, FILM_FACES // 2)
    as_designed = np.linalg.inv(view.object_pose)
    scenes = [
        [mesh_part(coarse, OBJECT_RGB, pose=placed @ as_designed), *_gripper_parts(view, flange, FILM_FACES)]
        for _, _, flange, placed in frames
    ]
    limits = cube_limits(np.concatenate([p.triangles.reshape(-1, 3) for parts in scenes for p in parts]), pad=0.0)
    fig = plt.figure(figsize=(3.0 * len(frames), 3.5))
    for k, (parts, (label, time_s, _, _)) in enumerate(zip(scenes, frames)):
        ax = _strip_axes(fig, view, len(frames), k, parts, limits)
        ax.set_title(f"{label}, {time_s:.2f} s", fontsize=13)
    fig.suptitle("Pickup in MuJoCo, trial 0 (object placed as designed): gripper and object, base frame", fontsize=15)
    fig.subplots_adjust(left=0.0, right=1.0, bottom=0.0, top=0.78, wspace=0.0)
    return png(fig)
