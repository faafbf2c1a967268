"""The whole stage on a small real case (a box on the floor, three pads on its front face, 4 mm voxels),
checked independently of the stage's own checks: the box's analytic signed distance at densely
re-sampled poses of the trajectory, surface samples of both bodies, and the mount holes."""

import dataclasses

import manifold3d as mf
import numpy as np
import pytest
import trimesh
from cases import front_face_case

from pg_core.errors import ErrorCode, PgError
from pg_core.mesh import to_manifold
from pg_topopt import export, mount, refine
from pg_topopt.pipeline import design_gripper
from pg_topopt.swept import sample_trajectory


@pytest.fixture(scope="module")
def small_case(tmp_path_factory):
    case = front_face_case(voxel=0.004, margin=0.01, iterations=12)
    out = tmp_path_factory.mktemp("gripper")
    feedback = []
    args = (case.scene, case.contacts, case.normals, case.forces, case.keyframes, case.skeleton, case.params, out)
    res = design_gripper(*args, progress=lambda *a: feedback.append(a))
    return case, res, feedback


def _box_sdf(points: np.ndarray, half: np.ndarray) -> np.ndarray:
    q = np.abs(points) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(q.max(axis=-1), 0.0)


def test_body_is_one_watertight_solid_touching_all_contacts(small_case):
    case, res, _ = small_case
    assert res.error == "" and res.checks["ok"]
    body = res.mesh
    assert body.is_watertight and body.body_count == 1 and body.volume > 0
    contacts_f = trimesh.transform_points(case.contacts, np.linalg.inv(case.scene.T_base_flange))
    _, dist, _ = trimesh.proximity.closest_point(body, contacts_f)
    assert np.all(dist < 0.001)
    assert res.mass_kg == pytest.approx(body.volume * case.params.topopt.density)


def test_body_never_cuts_into_the_object_beyond_the_tolerance(small_case):
    case, res, _ = small_case
    tol = case.params.topopt.swept_tolerance
    half = np.asarray(case.scene.mesh_object.extents) / 2  # the box is centred on its own origin
    traj = sample_trajectory(case.keyframes, case.scene.mesh.convex_hull.vertices, 0.00025)  # 4× the cut's density
    poses = traj.T_flange_object(case.scene.T_base_object)
    rng = np.random.default_rng(0)
    body_pts = np.vstack([res.mesh.vertices, res.mesh.sample(20000, seed=1)])
    box_pts = trimesh.sample.sample_surface(case.scene.mesh_object, 20000, seed=2)[0]
    worst = 0.0
    for t in [*poses[rng.permutation(len(poses))[:60]], poses[-1]]:
        inv = np.linalg.inv(t)
        worst = max(worst, float(-_box_sdf(body_pts @ inv[:3, :3].T + inv[:3, 3], half).min()))
        posed = box_pts @ t[:3, :3].T + t[:3, 3]
        inside = res.mesh.contains(posed)
        if inside.any():
            worst = max(worst, float(trimesh.proximity.closest_point(res.mesh, posed[inside])[1].max()))
    assert worst <= tol + 1e-6


def test_mount_holes_are_present(small_case):
    case, res, _ = small_case
    spec = mount.MountSpec.from_params(case.params.topopt)
    assert not res.mesh.contains(mount.hole_probes(spec)).any()
    body = to_manifold(res.mesh)
    top = float(res.mesh.bounds[1, 2])
    assert (body ^ mount.cutters(spec, top)).volume() < 1e-10  # nothing left inside any hole
    plate_left = (body ^ mount.plate(spec)).volume()
    assert plate_left > 0.9 * (mount.plate(spec) - mount.cutters(spec, top)).volume()


def test_files_feedback_and_record(small_case):
    _, res, feedback = small_case
    assert b"millimetres" in res.paths["stl"].read_bytes()[:80]
    stl = trimesh.load(res.paths["stl"])
    assert np.allclose(stl.bounds, res.mesh.bounds * 1000.0, atol=1e-3)  # mm on disk, m in memory
    unit, objects = export.read_3mf_objects(res.paths["3mf"])
    assert unit == "millimeter" and set(objects) == {"body", "pads"}
    assert objects["body"].volume + objects["pads"].volume == pytest.approx(res.volume_m3 * 1e9, rel=1e-3)
    assert res.paths["pads_stl"].exists() and res.pads.volume > 0
    assert len(feedback) == res.iterations == 12
    assert [f[0] for f in feedback] == list(range(1, 13))
    assert all(np.isfinite(f[1]) and 0 < f[2] <= 1 for f in feedback)
    assert res.dofs > 0 and res.seconds_per_solve > 0 and len(res.history) == 12


def _with(case, **topopt):
    p = dataclasses.replace(case.params, topopt=dataclasses.replace(case.params.topopt, **topopt))
    return p


def test_invalid_goals_are_refused_with_a_reason(tmp_path):
    case = front_face_case(voxel=0.004, margin=0.01, iterations=2)
    args = (case.scene, case.contacts, case.normals, case.forces, case.keyframes, case.skeleton)
    with pytest.raises(PgError) as e:
        design_gripper(*args, _with(case, voxel=0.05), tmp_path)
    assert e.value.code == ErrorCode.BAD_PARAMETER and "voxel" in e.value.message
    with pytest.raises(PgError) as e:
        design_gripper(*args, _with(case, voxel=0.0005, memory_budget=1e8), tmp_path)
    assert e.value.code == ErrorCode.DOMAIN_TOO_LARGE and "GB" in e.value.message and "budget" in e.value.message
    bad = list(args)
    bad[4] = case.keyframes[:, :5]
    with pytest.raises(PgError) as e:
        design_gripper(*bad, case.params, tmp_path)
    assert e.value.code == ErrorCode.BAD_PARAMETER and "keyframes" in e.value.message
    bad = list(args)
    bad[5] = case.skeleton[:2]
    with pytest.raises(PgError) as e:
        design_gripper(*bad, case.params, tmp_path)
    assert e.value.code == ErrorCode.BAD_PARAMETER and "skeleton" in e.value.message
    bad = list(args)
    bad[4] = case.keyframes[::-1]  # ends at the retracted pose, not at the grasp
    with pytest.raises(PgError) as e:
        design_gripper(*bad, case.params, tmp_path)
    assert "grasp" in e.value.message


def test_stop_returns_the_design_so_far(tmp_path):
    case = front_face_case(voxel=0.004, margin=0.01, iterations=30)
    seen = []
    args = (case.scene, case.contacts, case.normals, case.forces, case.keyframes, case.skeleton, case.params, tmp_path)
    res = design_gripper(*args, progress=lambda *a: seen.append(a), should_stop=lambda: len(seen) >= 2)
    assert res.stopped and res.iterations == 2 and "stopped" in res.error
    assert res.mesh is not None and len(res.mesh.faces) > 0 and not res.paths


def test_mesh_conversions_round_trip():
    m = trimesh.creation.icosphere(2, 0.01)
    back = refine.to_trimesh(to_manifold(m))
    assert back.volume == pytest.approx(m.volume) and isinstance(to_manifold(m), mf.Manifold)
