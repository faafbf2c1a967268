"""Conversions between pg_msgs / common_interfaces messages and the library's plain values.

Frames: ``ContactPoint`` is in the object frame (the mesh as given); the library works in the base frame,
so candidates convert with the scene's ``T_base_object``. Skeletons are in the flange frame both sides.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import trimesh
from geometry_msgs.msg import Point, Pose, Vector3
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from shape_msgs.msg import Mesh, MeshTriangle
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from pg_core.errors import ErrorCode, PgError
from pg_core.mesh import MeshReport, load_mesh, up_axis_rotation, validate
from pg_core.params import ParamError, Params, params_from_dict
from pg_core.paths import ANYWHERE, check_within
from pg_core.robot import JOINT_NAMES
from pg_core.scene import Scene, make_scene, rest_pose
from pg_core.transforms import invert, matrix_to_pose, pose_to_matrix, transform_points, transform_vectors
from pg_msgs.msg import ContactPoint, DesignParameters, Error, ObjectSpec, Skeleton


def error_msg(code: int = ErrorCode.OK, message: str = "") -> Error:
    """An ``Error`` message; ``error_msg()`` is success."""
    return Error(code=int(code), message=message)


def error_from_exception(exc: BaseException) -> Error:
    """Map an exception to an ``Error``: PgError and ParamError keep their meaning, anything else is INTERNAL."""
    if isinstance(exc, PgError):
        return error_msg(exc.code, exc.message)
    if isinstance(exc, ParamError):
        return error_msg(ErrorCode.BAD_PARAMETER, str(exc))
    return error_msg(ErrorCode.INTERNAL, f"internal error: {type(exc).__name__}: {exc}")


# ---------------------------------------------------------------- geometry
def pose_msg(t: np.ndarray) -> Pose:
    x, y, z, qx, qy, qz, qw = matrix_to_pose(t)
    pose = Pose()
    pose.position.x, pose.position.y, pose.position.z = x, y, z
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = qx, qy, qz, qw
    return pose


def pose_from_msg(pose: Pose) -> np.ndarray:
    p, q = pose.position, pose.orientation
    try:
        return pose_to_matrix([p.x, p.y, p.z, q.x, q.y, q.z, q.w])
    except ValueError as exc:
        raise PgError(ErrorCode.BAD_POSE, f"invalid pose_in_base: {exc}") from exc


def point(v: np.ndarray) -> Point:
    return Point(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def vector3(v: np.ndarray) -> Vector3:
    return Vector3(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def xyz(m: Point | Vector3) -> np.ndarray:
    return np.array([m.x, m.y, m.z], dtype=float)


def mesh_msg(mesh: trimesh.Trimesh) -> Mesh:
    """``shape_msgs/Mesh`` of a trimesh (units as the mesh's)."""
    msg = Mesh()
    msg.vertices = [point(v) for v in mesh.vertices]
    msg.triangles = [MeshTriangle(vertex_indices=[int(a), int(b), int(c)]) for a, b, c in mesh.faces]
    return msg


def mesh_arrays(msg: Mesh) -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[p.x, p.y, p.z] for p in msg.vertices], dtype=float).reshape(-1, 3)
    f = np.array([list(t.vertex_indices) for t in msg.triangles], dtype=np.int64).reshape(-1, 3)
    return v, f


# ---------------------------------------------------------------- object and scene
def object_spec(
    mesh_path: str = "",
    mesh: trimesh.Trimesh | None = None,
    units: str = "",
    pose: np.ndarray | None = None,
    up: str = "",
    rest: bool = False,
    down: bool = False,
    contacts: np.ndarray | None = None,
) -> ObjectSpec:
    """Build an ``ObjectSpec`` (for clients); ``contacts``: a grasp given by hand, (3, 3) in the mesh's own frame
    and unit."""
    spec = ObjectSpec(mesh_path=mesh_path, units=units, up=up, rest_pose=rest, grasp_down=down)
    if contacts is not None:
        spec.contacts = [point(c) for c in np.asarray(contacts, dtype=float).reshape(-1, 3)]
    if mesh is not None:
        spec.mesh = mesh_msg(mesh)
    if pose is not None:
        spec.has_pose = True
        spec.pose_in_base = pose_from_matrix_checked(pose)
    return spec


def pose_from_matrix_checked(t: np.ndarray) -> Pose:
    t = np.asarray(t, dtype=float)
    if t.shape != (4, 4) or not np.all(np.isfinite(t)):
        raise PgError(ErrorCode.BAD_POSE, "a pose must be a finite 4×4 matrix")
    return pose_msg(t)


def object_mesh(
    spec: ObjectSpec, params: Params, mesh_roots: Sequence[str] = (ANYWHERE,)
) -> tuple[trimesh.Trimesh, MeshReport]:
    """The object's mesh as given (its file's or inline), validated and repaired, in metres, in its own frame
    (before ``up`` and the placement), with the report of what was done. A ``mesh_path`` outside
    ``mesh_roots`` is refused (PATH_NOT_ALLOWED) before it is opened."""
    units, sp = spec.units or "auto", params.scene
    if spec.mesh_path and (spec.mesh.vertices or spec.mesh.triangles):
        raise PgError(ErrorCode.NOT_A_MESH, "give the object either inline (mesh) or as a file (mesh_path), not both")
    if spec.mesh_path:
        check_within(spec.mesh_path, mesh_roots, "mesh file", "mesh_roots")
        return load_mesh(spec.mesh_path, units=units, min_extent=sp.min_extent, max_extent=sp.max_extent)
    v, f = mesh_arrays(spec.mesh)
    return validate(v, f, units=units, min_extent=sp.min_extent, max_extent=sp.max_extent)


def scene_from_spec(spec: ObjectSpec, params: Params, mesh_roots: Sequence[str] = (ANYWHERE,)) -> Scene:
    """Load/validate the object of ``spec`` and place it: the one way every node turns an ObjectSpec into a
    Scene. A ``mesh_path`` outside ``mesh_roots`` is refused (PATH_NOT_ALLOWED) before it is opened."""
    mesh, report = object_mesh(spec, params, mesh_roots)
    source = spec.mesh_path or "inline"
    applied = up_axis_rotation(spec.up or "z")  # file frame (in metres) -> object frame
    if not np.allclose(applied, np.eye(4)):
        mesh.apply_transform(applied)
    pose = pose_from_msg(spec.pose_in_base) if spec.has_pose else None
    if pose is None and spec.rest_pose:
        resting = rest_pose(mesh)
        mesh.apply_transform(resting)
        applied = resting @ applied
    contacts = None
    if spec.contacts:
        contacts = transform_points(applied, given_contacts(spec.contacts) * report.scale)
    return make_scene(
        mesh,
        params.scene,
        pose=pose,
        down=spec.grasp_down,
        units=report.units,
        source=source,
        repairs=tuple(report.notes),
        contacts=contacts,
    )


def inline_object(spec: ObjectSpec, params: Params, mesh_roots: Sequence[str] = (ANYWHERE,)) -> ObjectSpec:
    """``spec`` with its mesh file read here and carried inline, in metres (contacts scaled to match): what a
    worker gets, which may run on another host where the file's path means nothing. The mesh is the one
    :func:`scene_from_spec` builds (validated and repaired the same way, so the worker's scene is this
    host's). An inline ``spec`` comes back as it is."""
    if not spec.mesh_path:
        return spec
    mesh, report = object_mesh(spec, params, mesh_roots)
    contacts = [point(p) for p in given_contacts(spec.contacts) * report.scale] if spec.contacts else []
    return ObjectSpec(
        mesh=mesh_msg(mesh),
        units="m",
        up=spec.up,
        has_pose=spec.has_pose,
        pose_in_base=spec.pose_in_base,
        rest_pose=spec.rest_pose,
        grasp_down=spec.grasp_down,
        contacts=contacts,
    )


def given_contacts(points: Sequence[Point]) -> np.ndarray:
    """The (3, 3) array of a hand-given grasp's points; PgError(BAD_CONTACTS) unless three finite points."""
    if len(points) != 3:
        raise PgError(ErrorCode.BAD_CONTACTS, f"a grasp is given by exactly three contacts, got {len(points)}")
    contacts = np.array([xyz(p) for p in points])
    if not np.isfinite(contacts).all():
        raise PgError(ErrorCode.BAD_CONTACTS, f"the given contacts must be finite, got {contacts.tolist()}")
    return contacts


# ---------------------------------------------------------------- parameters
def _parameter_value(v: Any) -> ParameterValue:
    if isinstance(v, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=v)
    if isinstance(v, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v)
    if isinstance(v, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
    if isinstance(v, str):
        return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=v)
    if isinstance(v, (list, tuple)):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY, double_array_value=[float(x) for x in v])
    raise TypeError(f"unsupported parameter value {v!r}")


def _python_value(pv: ParameterValue) -> Any:
    t = pv.type
    table = {
        ParameterType.PARAMETER_BOOL: lambda: pv.bool_value,
        ParameterType.PARAMETER_INTEGER: lambda: pv.integer_value,
        ParameterType.PARAMETER_DOUBLE: lambda: pv.double_value,
        ParameterType.PARAMETER_STRING: lambda: pv.string_value,
        ParameterType.PARAMETER_DOUBLE_ARRAY: lambda: list(pv.double_array_value),
        ParameterType.PARAMETER_INTEGER_ARRAY: lambda: [float(x) for x in pv.integer_array_value],
    }
    if t not in table:
        raise ParamError(f"unsupported parameter type {t}")
    return table[t]()


def parameters_msg(overrides: dict[str, Any]) -> DesignParameters:
    """``{"grasp.mu": 0.3}`` → DesignParameters."""
    return DesignParameters(overrides=[Parameter(name=k, value=_parameter_value(v)) for k, v in overrides.items()])


def parameters_from_msg(msg: DesignParameters, base: Params) -> Params:
    """Apply a goal's overrides to the node's parameters (raises ParamError naming a bad one)."""
    return params_from_dict({p.name: _python_value(p.value) for p in msg.overrides}, base)


# ---------------------------------------------------------------- candidates, keyframes, skeleton
def contacts_to_msgs(
    scene: Scene, contacts: np.ndarray, normals: np.ndarray, forces: np.ndarray | None = None
) -> list[ContactPoint]:
    """Base-frame contacts → object-frame ``ContactPoint`` messages."""
    t_obj_base = invert(scene.T_base_object)
    p = transform_points(t_obj_base, np.asarray(contacts))
    n = transform_vectors(t_obj_base, np.asarray(normals))
    f = transform_vectors(t_obj_base, np.asarray(forces)) if forces is not None else np.zeros((3, 3))
    return [ContactPoint(position=point(p[i]), normal=vector3(n[i]), force=vector3(f[i])) for i in range(3)]


def contacts_from_msgs(scene: Scene, msgs: list[ContactPoint]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Object-frame ``ContactPoint`` messages → base-frame (contacts, normals, forces), each 3×3."""
    if len(msgs) != 3:
        raise PgError(ErrorCode.BAD_PARAMETER, f"a grasp candidate has exactly 3 contacts, got {len(msgs)}")
    p = np.array([xyz(c.position) for c in msgs])
    n = np.array([xyz(c.normal) for c in msgs])
    f = np.array([xyz(c.force) for c in msgs])
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(n)) and np.all(np.isfinite(f))):
        raise PgError(ErrorCode.BAD_PARAMETER, "contact positions, normals and forces must be finite")
    lengths = np.linalg.norm(n, axis=1)
    if np.any(lengths < 1e-9):
        raise PgError(ErrorCode.BAD_PARAMETER, "contact normals must be non-zero vectors")
    n = n / lengths[:, None]
    t = scene.T_base_object
    return transform_points(t, p), transform_vectors(t, n), transform_vectors(t, f)


def keyframes_msg(keyframes: np.ndarray) -> JointTrajectory:
    """(n, 6) joint values → JointTrajectory with positions only (first approach, last grasp)."""
    msg = JointTrajectory(joint_names=list(JOINT_NAMES))
    msg.points = [JointTrajectoryPoint(positions=[float(x) for x in q]) for q in np.asarray(keyframes)]
    return msg


def keyframes_from_msg(msg: JointTrajectory) -> np.ndarray:
    """JointTrajectory → (n, 6) in the UR5's joint order (mapped by name)."""
    names = list(msg.joint_names)
    if sorted(names) != sorted(JOINT_NAMES):
        raise PgError(ErrorCode.BAD_PARAMETER, f"keyframes must name the 6 UR5 joints {list(JOINT_NAMES)}, got {names}")
    order = [names.index(n) for n in JOINT_NAMES]
    rows = []
    for i, pt in enumerate(msg.points):
        if len(pt.positions) != 6:
            raise PgError(ErrorCode.BAD_PARAMETER, f"keyframe {i} has {len(pt.positions)} positions, expected 6")
        rows.append([pt.positions[j] for j in order])
    q = np.array(rows, dtype=float).reshape(-1, 6)
    if len(q) < 2:
        raise PgError(ErrorCode.BAD_PARAMETER, f"at least 2 keyframes are needed, got {len(q)}")
    if not np.all(np.isfinite(q)):
        raise PgError(ErrorCode.BAD_PARAMETER, "keyframes must be finite")
    return q


def skeleton_msg(skeleton: np.ndarray) -> Skeleton:
    s = np.asarray(skeleton, dtype=float)
    return Skeleton(fingers=s.shape[0], joints_per_finger=s.shape[1], points=[point(p) for p in s.reshape(-1, 3)])


def skeleton_from_msg(msg: Skeleton) -> np.ndarray:
    n = msg.fingers * msg.joints_per_finger
    if msg.fingers != 3 or msg.joints_per_finger < 2 or len(msg.points) != n:
        raise PgError(
            ErrorCode.BAD_PARAMETER,
            f"a skeleton is 3 fingers × ≥2 joints with fingers·joints points, got {msg.fingers} × "
            f"{msg.joints_per_finger} and {len(msg.points)} points",
        )
    s = np.array([xyz(p) for p in msg.points]).reshape(msg.fingers, msg.joints_per_finger, 3)
    if not np.all(np.isfinite(s)):
        raise PgError(ErrorCode.BAD_PARAMETER, "skeleton points must be finite")
    return s
