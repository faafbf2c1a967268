"""The data and markup of the report's interactive 3D view; ``viewer.js`` draws it with three.js.

The page needs no robot model: the tool0 pose of every displayed frame is computed here by forward
kinematics of the trajectory's joint values and written into the page. Frames and units, as the viewer
reads them: everything is in millimetres; the object mesh, the contacts and their friction cones are in
the object frame and placed by the base ← object pose (``object.pose_in_base``, or per frame once
:func:`object_poses` returns simulated poses); the gripper, its pads and the skeleton are in the flange
frame ``tool0`` and placed by the base ← tool0 pose of each frame; the tool path and the floor are in
the base frame ``base_link`` (Z up).

Encoding: positions are base64 little-endian float32 (x, y, z per vertex), indices base64 little-endian
uint16 or uint32, poses base64 float32 4×4 column-major (what ``THREE.Matrix4.fromArray`` reads).
"""

from __future__ import annotations

import base64
import json
from string import Template
from typing import Any

import numpy as np
import trimesh

from pg_bringup.report.assets import text
from pg_bringup.report.geometry import apply_pose, friction_cones
from pg_bringup.report.load import MM, MissingPartError, RecordView
from pg_bringup.report.markup import escape, missing, section
from pg_bringup.report.pictures import CONE_HEIGHT
from pg_bringup.report.plots import phase_spans
from pg_bringup.report.shading import FINGER_RGB, GRIPPER_RGB, OBJECT_RGB, PADS_RGB, VIEW, direction
from pg_core.robot import default_robot

MAX_FRAMES = 300  # displayed frames of the pick at most: enough for smooth scrubbing, 25 KB of poses
OBJECT_FACES = 12000  # face budgets of the decimated meshes in the page (the still pictures use 12000)
GRIPPER_FACES = 16000
PADS_FACES = 3000
# Path colours apart from the axes' and the contacts' red, green and blue.
PHASE_RGB = {"approach": "#9467bd", "insert": "#e377c2", "lift": "#17becf", "retreat": "#8c564b"}
OTHER_PHASE_RGB = "#7f7f7f"


def object_poses(view: RecordView, times: np.ndarray) -> np.ndarray | None:
    """Base ← object poses (len(times), 4, 4), translations in mm, at ``times`` (s from the start of the
    pick), or None: the object stays at ``object.pose_in_base`` throughout.

    The hook for a simulated pick: the record holds no object motion yet, so the object is static; once
    it does, return the simulated poses here and the viewer moves the object (with its contacts and
    cones) frame by frame."""
    return None


def frame_indices(count: int, limit: int = MAX_FRAMES) -> np.ndarray:
    """At most ``limit`` sample indices of ``count`` evenly spread, the first and the last included (the
    samples are at the control rate, so equal index steps are equal time steps)."""
    return np.unique(np.linspace(0, count - 1, min(count, limit)).round().astype(int))


def f32(values: np.ndarray) -> str:
    """base64 of ``values`` as little-endian float32, C order."""
    return base64.b64encode(np.ascontiguousarray(values, dtype="<f4").tobytes()).decode("ascii")


def column_major(poses: np.ndarray) -> np.ndarray:
    """(n, 4, 4) → (n, 16) with each matrix column after column."""
    return np.asarray(poses).transpose(0, 2, 1).reshape(len(poses), 16)


def hex_rgb(rgb: tuple[float, float, float]) -> str:
    """``#rrggbb`` of an RGB triple in [0, 1]."""
    return "#" + "".join(f"{round(255 * c):02x}" for c in rgb)


def mesh_data(name: str, parent: str, mesh: trimesh.Trimesh, color: str, opacity: float = 1.0) -> dict[str, Any]:
    """One mesh for the viewer; ``parent`` is the frame its vertices are in: object, tool0 or base."""
    index_bytes = 2 if len(mesh.vertices) < 2**16 else 4
    faces = np.ascontiguousarray(mesh.faces, dtype="<u2" if index_bytes == 2 else "<u4")
    return {
        "name": name,
        "parent": parent,
        "positions": f32(mesh.vertices),
        "indices": base64.b64encode(faces.tobytes()).decode("ascii"),
        "index_bytes": index_bytes,
        "color": color,
        "opacity": opacity,
    }


def _soup(triangles: np.ndarray) -> trimesh.Trimesh:
    """Triangles (F, 3, 3) as a mesh without shared vertices."""
    return trimesh.Trimesh(triangles.reshape(-1, 3), np.arange(3 * len(triangles)).reshape(-1, 3), process=False)


def _sphere(points: np.ndarray) -> dict[str, Any]:
    """Centre and radius (mm) of a sphere around ``points`` (k, 3) mm: the bounding box's."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    return {"center": _round((lo + hi) / 2), "radius": round(max(float(np.linalg.norm(hi - lo)) / 2, 1.0), 2)}


def _round(values: np.ndarray, decimals: int = 3) -> list:
    return np.round(np.asarray(values, dtype=float), decimals).tolist()


def _object_parts(view: RecordView) -> tuple[list[dict], list[dict]]:
    """The object mesh, the friction cones and the contact markers, all in the object frame (mm)."""
    obj = view.need_object()
    to_object = np.linalg.inv(view.object_pose)
    coarse = view.coarse(obj, OBJECT_FACES)
    local = trimesh.Trimesh(apply_pose(to_object, coarse.vertices), coarse.faces, process=False)
    meshes = [mesh_data("object", "object", local, hex_rgb(OBJECT_RGB))]
    contacts: list[dict] = []
    try:
        points, normals = view.contacts()
        mu = view.mu()
    except MissingPartError:
        return meshes, contacts
    points, normals = apply_pose(to_object, points), normals @ to_object[:3, :3].T
    size = float(np.linalg.norm(obj.extents))
    for i, cone in enumerate(friction_cones(points, normals, mu, CONE_HEIGHT * size)):
        meshes.append(mesh_data(f"cone {i + 1}", "object", _soup(cone), hex_rgb(FINGER_RGB[i % 3]), 0.45))
        contacts.append({"label": str(i + 1), "position": _round(points[i]), "color": hex_rgb(FINGER_RGB[i % 3])})
    return meshes, contacts


def _moving_parts(view: RecordView) -> tuple[list[dict], list[dict]]:
    """The gripper and its pads (tool0, mm), or without a gripper the skeleton's finger polylines."""
    if view.gripper is not None:
        meshes = [mesh_data("gripper", "tool0", view.coarse(view.gripper, GRIPPER_FACES), hex_rgb(GRIPPER_RGB))]
        if view.pads is not None:
            meshes.append(mesh_data("pads", "tool0", view.coarse(view.pads, PADS_FACES), hex_rgb(PADS_RGB)))
        return meshes, []
    try:
        fingers = view.skeleton_tool0()
    except MissingPartError:
        return [], []
    return [], [
        {"parent": "tool0", "points": f32(f), "color": hex_rgb(FINGER_RGB[i % 3])} for i, f in enumerate(fingers)
    ]


def _frames(view: RecordView) -> tuple[dict[str, Any], np.ndarray] | None:
    """Time (s), phase and base ← tool0 pose (mm) of each displayed frame, for the page, and the poses
    (n, 4, 4): the trajectory decimated to :data:`MAX_FRAMES`, or the grasp pose alone when the record
    holds keyframes but no trajectory; None when it holds neither."""
    if view.trajectory is not None:
        t, phases, q, _ = view.trajectory
        idx = frame_indices(len(t))
        poses = default_robot().fk_batch(q[idx])
        poses[:, :3, 3] *= MM
        times, names = t[idx], [phases[k] for k in idx]
        spans = {name: (a, b) for name, a, b in phase_spans(t, phases)}
        grasp_time = spans["insert"][1] if "insert" in spans else float(times[0])
    elif view.grasp_pose is not None:
        poses, times, names, grasp_time = view.grasp_pose[None], np.zeros(1), ["grasp"], 0.0
    else:
        return None
    order = list(dict.fromkeys(names))
    objects = object_poses(view, times)
    frames = {
        "t": _round(times, 4),
        "phase": [order.index(n) for n in names],
        "phases": order,
        "phase_colors": [PHASE_RGB.get(n, OTHER_PHASE_RGB) for n in order],
        "tool0": f32(column_major(poses)),
        "object": None if objects is None else f32(column_major(objects)),
        "initial": int(np.argmin(np.abs(times - grasp_time))),
    }
    return frames, poses


def view3d_data(view: RecordView) -> dict[str, Any]:
    """Everything the viewer draws, JSON-ready; :class:`MissingPartError` without an object to show."""
    static, contacts = _object_parts(view)
    moving, lines = _moving_parts(view)
    timed = _frames(view)
    frames = None if timed is None else timed[0]
    obj = view.need_object().vertices
    close, whole = [obj], [obj]
    if timed is not None:
        frames, poses = timed
        moving_points = _moving_points(view)
        close.append(apply_pose(poses[frames["initial"]], moving_points))
        reach = float(np.max(np.linalg.norm(moving_points, axis=1)))
        whole += [poses[:, :3, 3] - reach, poses[:, :3, 3] + reach]
    return {
        "units": "mm",
        "meshes": static + moving,
        "lines": lines,
        "contacts": contacts,
        "object_pose": _round(column_major(view.object_pose[None])[0], 6),
        "frames": frames,
        "floor_z": view.floor_mm(),
        "eye": _round(direction(*VIEW), 6),
        "views": {"grasp": _sphere(np.vstack(close)), "pick": _sphere(np.vstack(whole))},
    }


def _moving_points(view: RecordView) -> np.ndarray:
    """Points (m, 3) of the moving part in the tool0 frame, mm: the gripper's vertices, the skeleton's,
    or the tool0 origin alone."""
    if view.gripper is not None:
        return np.asarray(view.gripper.vertices)
    try:
        return view.skeleton_tool0().reshape(-1, 3)
    except MissingPartError:
        return np.zeros((1, 3))


def json_for_script(data: Any) -> str:
    """``data`` as JSON that can sit inside a ``<script>`` element (no ``</script`` or ``<!--`` in it)."""
    return json.dumps(data, separators=(",", ":"), allow_nan=False).replace("<", "\\u003c")


def _legend(data: dict[str, Any]) -> str:
    swatch = '<span class="swatch" style="background:{}"></span>{}'
    parts = [swatch.format(hex_rgb(OBJECT_RGB), "object")]
    names = {m["name"] for m in data["meshes"]}
    parts += [swatch.format(hex_rgb(GRIPPER_RGB), "gripper")] if "gripper" in names else []
    parts += [swatch.format(hex_rgb(PADS_RGB), "pads")] if "pads" in names else []
    parts += [swatch.format(c["color"], f"contact {c['label']} and its friction cone") for c in data["contacts"]]
    frames = data["frames"] or {"phases": [], "phase_colors": []}
    parts += [swatch.format(c, f"tool path: {escape(n)}") for n, c in zip(frames["phases"], frames["phase_colors"])]
    return " ".join(parts)


def view3d_section(view: RecordView) -> tuple[str, bool]:
    """The 3D view's section and whether it holds the viewer (False: a notice of what is missing, and the
    page needs no scripts)."""
    title = "3D view: turn, zoom and play the pick"
    try:
        data = view3d_data(view)
    except MissingPartError as exc:
        return section(title, missing(str(exc)), "view3d"), False
    except Exception as exc:  # a damaged part must not cost the rest of the report; the page names it
        return section(title, missing(f"the 3D view could not be built ({type(exc).__name__}: {exc})"), "view3d"), False
    frames = data["frames"]
    count = 0 if frames is None else len(frames["t"])
    body = Template(text("view3d.html")).substitute(
        last_frame=max(count - 1, 0),
        initial_frame=0 if frames is None else frames["initial"],
        slider_hidden="" if count > 1 else " hidden",
        legend=_legend(data),
        data=json_for_script(data),
    )
    return section(title, body, "view3d"), True
