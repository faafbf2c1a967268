"""A record folder → :class:`RecordView`, what the report draws.

Frames and units: the record is in the robot base frame ``base_link`` (metres) except ``object.stl``
(object frame, m) and ``gripper.stl`` / ``gripper_pads.stl`` (flange frame ``tool0``, millimetres). The
view holds everything in millimetres: the object in the base frame, the gripper in ``tool0``. Loading
never raises for a missing or damaged part; it names the part in ``missing`` for the page instead.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from pg_bringup.report.geometry import apply_pose, decimate
from pg_core.record import RecordError, validate_record
from pg_core.robot import default_robot
from pg_core.transforms import pose_to_matrix

MM = 1000.0  # mm per m

Trajectory = tuple[np.ndarray, list[str], np.ndarray, np.ndarray]  # t (K,) s, phases (K,), q, qd (K, 6) rad(/s)


class MissingPartError(Exception):
    """A picture or table cannot be made from this record; the message says why."""


@dataclass
class RecordView:
    """What the report draws, read from a record folder. Lengths in mm; poses are base-frame 4×4 with
    translations in mm. ``notes`` collects what could not be read, for the page."""

    folder: Path
    record: dict[str, Any]
    notes: list[str] = field(default_factory=list)
    object_mesh: trimesh.Trimesh | None = None  # base frame, mm
    object_pose: np.ndarray | None = None  # base ← object, 4×4, translation in mm
    gripper: trimesh.Trimesh | None = None  # tool0 frame, mm
    pads: trimesh.Trimesh | None = None  # tool0 frame, mm
    keyframes: np.ndarray | None = None  # (n, 6) rad
    flange: np.ndarray | None = None  # (n, 4, 4) tool0 at each keyframe, base frame, mm
    trajectory: Trajectory | None = None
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

    def skeleton_tool0(self) -> np.ndarray:
        """(3, m, 3) finger polylines in the tool0 frame, mm."""
        skeleton = self.record.get("skeleton")
        if not skeleton:
            raise MissingPartError("the record holds no skeleton (the trajectory stage did not finish)")
        return np.asarray(skeleton, dtype=float) * MM

    def skeleton_base(self) -> np.ndarray:
        """(3, m, 3) finger polylines at the grasp pose, base frame, mm."""
        fingers = self.skeleton_tool0()
        if self.grasp_pose is None:
            raise MissingPartError("the record holds no keyframes to place the skeleton")
        return apply_pose(self.grasp_pose, fingers)

    def mu(self) -> float:
        """The friction coefficient the grasp was planned with."""
        grasp = (self.record.get("parameters") or {}).get("grasp") or {}
        if "mu" not in grasp:
            raise MissingPartError("parameters.grasp.mu is not in the record")
        return float(grasp["mu"])

    def floor_mm(self) -> float:
        """Height of the floor plane in the base frame, mm."""
        scene = (self.record.get("parameters") or {}).get("scene") or {}
        return float(scene.get("floor_z", 0.0)) * MM

    def need_object(self) -> trimesh.Trimesh:
        """The object mesh (base frame, mm), or :class:`MissingPartError` saying why there is none."""
        if self.object_mesh is None:
            raise MissingPartError(self.missing.get("object", "the record holds no object mesh"))
        return self.object_mesh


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
    _load_object(view)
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


def _load_object(view: RecordView) -> None:
    obj = view.record.get("object") or {}
    mesh = _read_mesh(view.folder, obj.get("mesh", "object.stl"), view, "object")
    if mesh is None:
        return
    try:
        pose = pose_to_matrix(obj.get("pose_in_base"))
    except (TypeError, ValueError) as exc:
        view.missing["object"] = f"object.pose_in_base is not a pose: {exc}"
        return
    view.object_mesh = mesh.apply_transform(pose).apply_scale(MM)
    pose[:3, 3] *= MM
    view.object_pose = pose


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


def _read_trajectory(folder: Path, view: RecordView) -> Trajectory | None:
    from pg_pick.timing import read_trajectory_csv  # the writer's own reader (imports ruckig: keep it lazy)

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
