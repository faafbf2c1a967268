"""Files for printing and the checks of the finished gripper.

Files are in the flange frame ``tool0`` and in MILLIMETRES, as slicers expect (the library works in
metres): ``gripper.stl`` (the whole gripper, one watertight body; the STL header says the unit and frame),
``gripper_pads.stl`` (the contact pads alone, for a high-friction material) and ``gripper.3mf`` (two
objects: ``body`` = gripper minus pads, and ``pads``; 3MF states millimetres itself).
"""

from __future__ import annotations

import struct
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import trimesh

from pg_topopt.mount import MountSpec, hole_probes
from pg_topopt.swept import SdfGrid

MM = 1000.0  # millimetres per metre
STL_HEADER = "passive gripper {what}; frame tool0 (UR5 flange); units: millimetres"


PINCH_NUDGE = 1e-3  # mm


def separate_pinches(vertices_mm: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Vertices that are distinct in the mesh but equal in float32 (where two parts of the body touch along
    an edge or at a point, manifold3d keeps separate vertices) moved ``PINCH_NUDGE`` into their own faces:
    a slicer merges an STL's vertices by position, which would otherwise make those edges non-manifold."""
    v = np.array(vertices_mm, dtype=float)
    _, inverse, counts = np.unique(v.astype(np.float32), axis=0, return_inverse=True, return_counts=True)
    shared = counts[inverse.reshape(-1)] > 1
    if not shared.any():
        return v
    centres = v[faces].mean(axis=1)
    toward = np.zeros_like(v)
    np.add.at(toward, faces.reshape(-1), np.repeat(centres, 3, axis=0))
    toward -= v * np.bincount(faces.reshape(-1), minlength=len(v))[:, None]
    norm = np.linalg.norm(toward, axis=1, keepdims=True)
    step = np.divide(toward, norm, out=np.zeros_like(toward), where=norm > 0)
    v[shared] += PINCH_NUDGE * step[shared]
    return v


def write_stl_mm(mesh: trimesh.Trimesh, path: str | Path, what: str) -> Path:
    """Binary STL of ``mesh`` (metres in, millimetres out) with the unit and frame in the 80-byte header."""
    path = Path(path)
    tris = separate_pinches(np.asarray(mesh.vertices) * MM, np.asarray(mesh.faces))[np.asarray(mesh.faces)]
    normals = np.asarray(mesh.face_normals, dtype=np.float32)
    header = STL_HEADER.format(what=what).encode("ascii")[:80].ljust(80, b" ")
    rec = np.zeros(len(tris), dtype=[("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    rec["n"], rec["v"] = normals, tris.astype(np.float32)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(header)
        fh.write(struct.pack("<I", len(tris)))
        fh.write(rec.tobytes())
    tmp.replace(path)  # never leave a half-written file under the final name
    return path


_3MF_NS = "http://schemas.microsoft.com/3dmanufacturing/core/2015/02"
_CONTENT_TYPES = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">'
    '<Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>'
    '<Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>'
    "</Types>"
)
_RELS = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">'
    '<Relationship Target="/3D/3dmodel.model" Id="rel0" '
    'Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>'
)


def _object_xml(oid: int, name: str, mesh: trimesh.Trimesh) -> str:
    v = np.asarray(mesh.vertices) * MM
    verts = "".join(f'<vertex x="{x:.5f}" y="{y:.5f}" z="{z:.5f}"/>' for x, y, z in v)
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in np.asarray(mesh.faces))
    mesh_xml = f"<mesh><vertices>{verts}</vertices><triangles>{tris}</triangles></mesh>"
    return f'<object id="{oid}" name="{name}" type="model">{mesh_xml}</object>'


def write_3mf_mm(body: trimesh.Trimesh, pads: trimesh.Trimesh, path: str | Path) -> Path:
    """3MF core file with two objects, ``body`` and ``pads``, in millimetres (the model's unit attribute).

    Written with the standard library (zip + XML) so that no XML package is needed."""
    path = Path(path)
    objects = [(name, m) for name, m in (("body", body), ("pads", pads)) if len(m.faces)]
    resources = "".join(_object_xml(i + 1, name, m) for i, (name, m) in enumerate(objects))
    items = "".join(f'<item objectid="{i + 1}"/>' for i in range(len(objects)))
    model = (
        f'<?xml version="1.0" encoding="UTF-8"?>\n<model unit="millimeter" xml:lang="en-US" xmlns="{_3MF_NS}">'
        '<metadata name="Title">passive gripper, frame tool0 (UR5 flange)</metadata>'
        f"<resources>{resources}</resources><build>{items}</build></model>"
    )
    tmp = path.with_suffix(path.suffix + ".tmp")
    with zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as z:
        z.writestr("[Content_Types].xml", _CONTENT_TYPES)
        z.writestr("_rels/.rels", _RELS)
        z.writestr("3D/3dmodel.model", model)
    tmp.replace(path)
    return path


def read_3mf_objects(path: str | Path) -> tuple[str, dict[str, trimesh.Trimesh]]:
    """The model unit and the objects of a 3MF core file by name (vertices in the file's unit)."""
    with zipfile.ZipFile(path) as z:
        root = ElementTree.fromstring(z.read("3D/3dmodel.model"))
    ns = {"m": _3MF_NS}
    out = {}
    for obj in root.iterfind("m:resources/m:object", ns):
        v = [[float(e.get(k)) for k in "xyz"] for e in obj.iterfind("m:mesh/m:vertices/m:vertex", ns)]
        f = [[int(e.get(k)) for k in ("v1", "v2", "v3")] for e in obj.iterfind("m:mesh/m:triangles/m:triangle", ns)]
        out[obj.get("name")] = trimesh.Trimesh(np.array(v), np.array(f), process=False)
    return root.get("unit", "millimeter"), out


def stl_is_printable(path: str | Path) -> bool:
    """Whether the STL as a slicer reads it (vertices merged by position) is one closed manifold body."""
    mesh = trimesh.load(str(path), file_type="stl")
    return bool(mesh.is_watertight and mesh.is_winding_consistent and mesh.body_count == 1)


@dataclass
class MassProperties:
    volume_m3: float
    mass_kg: float
    bbox: np.ndarray  # (2, 3) m, flange frame


def mass_properties(mesh: trimesh.Trimesh, density: float) -> MassProperties:
    """Volume, mass for ``density`` kg/m³ and bounding box of a closed mesh in metres."""
    v = float(mesh.volume)
    return MassProperties(v, v * density, np.asarray(mesh.bounds, dtype=float))


def intrusion_depths(
    body: trimesh.Trimesh,
    object_mesh: trimesh.Trimesh,
    sdf: SdfGrid,
    T_flange_object: np.ndarray,
) -> np.ndarray:
    """(N,) deepest overlap (m) between the body and the object at each pose, measured at both meshes'
    vertices: body vertices inside the object and object vertices inside the body (0 if none)."""
    depths = np.zeros(len(T_flange_object))
    verts = np.asarray(body.vertices)
    lo, hi = body.bounds
    band = 2 * sdf.spacing  # the grid locates the surface to half a spacing; exact distances decide
    for i, t in enumerate(T_flange_object):
        inv = np.linalg.inv(t)
        local = verts @ inv[:3, :3].T + inv[:3, 3]
        cand = local[sdf(local) < band]
        d = 0.0
        if len(cand):
            d = max(d, float(trimesh.proximity.signed_distance(object_mesh, cand).max(initial=0.0)))
        posed = np.asarray(object_mesh.vertices) @ t[:3, :3].T + t[:3, 3]
        posed = posed[np.all((posed >= lo) & (posed <= hi), axis=1)]
        if len(posed):
            inside = posed[body.contains(posed)]
            if len(inside):
                d = max(d, float(trimesh.proximity.closest_point(body, inside)[1].max()))
        depths[i] = d
    return depths


TOUCH = 0.001  # m: a contact this close to the body counts as touched


def check_design(
    body: trimesh.Trimesh,
    contacts: np.ndarray,
    object_mesh: trimesh.Trimesh,
    sdf: SdfGrid,
    T_flange_object: np.ndarray,
    tolerance: float,
    mount: MountSpec,
    touch: float = TOUCH,
) -> dict:
    """Printability and fit: watertight, one body, touches every contact (distance < ``touch`` m), cuts
    into the object at no sampled pose by more than ``tolerance`` m, keeps the mount holes clear."""
    dist = trimesh.proximity.closest_point(body, np.asarray(contacts, dtype=float))[1]
    inside = body.contains(np.asarray(contacts, dtype=float))
    dist = np.where(inside, 0.0, dist)
    depths = intrusion_depths(body, object_mesh, sdf, T_flange_object)
    probes = hole_probes(mount)
    holes_clear = not bool(body.contains(probes).any())
    checks = {
        "watertight": bool(body.is_watertight),
        "single_body": int(body.body_count) == 1,
        "contact_distance_m": [float(x) for x in dist],
        "touches_contacts": bool(np.all(dist < touch)),
        "max_intrusion_m": float(depths.max(initial=0.0)),
        "poses_checked": len(T_flange_object),
        "within_tolerance": bool(depths.max(initial=0.0) <= tolerance),
        "holes_clear": holes_clear,
    }
    checks["ok"] = all(
        checks[k] for k in ("watertight", "single_body", "touches_contacts", "within_tolerance", "holes_clear")
    )
    return checks
