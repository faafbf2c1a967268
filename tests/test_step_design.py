"""A CAD part end to end: ``./pg design part.step`` through the real node graph (the nodes read the file by
its reference, through the same loader as the service) gives the design that the part's STL export gives.

The STL is the STEP part's own tessellation written as STL, as a CAD system exports it, so both designs
start from the same triangles (the tessellation is float32 already, so writing it loses nothing). Every
stage is seeded; with one trajectory worker, and its time budget raised so that only the evaluation budget
ends a search, nothing depends on timing, and the two designs must agree to round-off: the same ranked
grasp with contacts within 0.01 mm (a hundredth of the stages' millimetre sampling), and the same gripper
to 0.1 % of its mass. That the tessellation is the part within 0.1 mm is tested in
src/pg_core/test/test_step.py, against an STL meshed independently.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import rosproc
import trimesh
from step_files import pallet_profile, write_step

from pg_core.mesh import load_mesh
from pg_core.record import read_record

pytestmark = [pytest.mark.ros, pytest.mark.slow]
ROOT = Path(__file__).resolve().parents[1]
# As tests/test_design_e2e.py (coarse voxels, few SIMP iterations), with the trajectory search bounded by its
# evaluations alone and run by one worker, so that the two designs see the same sequence of searches.
# No physics stage (sim.trials=0): it is not what these test, and tests/test_design_e2e.py runs it.
FASTER = ["--set", "topopt.voxel=0.004", "--set", "topopt.iterations=12", "--set", "sim.trials=0"]
REPEATABLE = ["--set", "traj.max_time=0", "--workers", "1"]  # 0: no wall-clock budget
CONTACT_TOLERANCE = 1e-5  # m
MASS_TOLERANCE = 1e-3  # relative


def pg(*args: str, timeout: float = 1200) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(ROOT / "pg"), *args], capture_output=True, text=True, timeout=timeout, env=dict(os.environ)
    )


@pytest.fixture(autouse=True)
def domain():
    rosproc.isolate_domain()


def _design(part: Path, out: Path) -> dict:
    run = pg("design", str(part), "--quick", "--out", str(out), *FASTER, *REPEATABLE)
    assert run.returncode == 0, run.stdout[-3000:] + run.stderr[-5000:]
    assert "Traceback" not in run.stderr
    return read_record(out)


@pytest.mark.timeout(2700)
def test_a_step_part_is_designed_as_its_stl_export(tmp_path):
    step = write_step(tmp_path / "pallet.step", [pallet_profile()], "mm")
    stl = tmp_path / "pallet.stl"
    load_mesh(step)[0].export(stl)
    from_step = _design(step, tmp_path / "from_step")
    from_stl = _design(stl, tmp_path / "from_stl")

    assert from_step["success"] is True and from_stl["success"] is True
    assert from_step["object"]["units"] == "mm" and from_stl["object"]["units"] == "m"
    assert from_step["object"]["source"].endswith("pallet.step")
    assert np.allclose(from_step["object"]["pose_in_base"], from_stl["object"]["pose_in_base"], atol=1e-9)
    objects = [trimesh.load(tmp_path / name / "object.stl") for name in ("from_step", "from_stl")]
    assert 0.11 < objects[0].extents.max() < 0.13  # metres in the record, from a file in millimetres
    assert objects[0].volume == pytest.approx(objects[1].volume, rel=1e-6)

    grasps = [record["grasp"] for record in (from_step, from_stl)]
    assert grasps[0]["rank"] == grasps[1]["rank"]
    contacts = [np.array([c["position"] for c in grasp["contacts"]]) for grasp in grasps]
    assert np.abs(contacts[0] - contacts[1]).max() <= CONTACT_TOLERANCE
    masses = [record["gripper"]["mass_g"] for record in (from_step, from_stl)]
    assert masses[0] == pytest.approx(masses[1], rel=MASS_TOLERANCE)
    assert all(c["passed"] for c in from_step["verification"].values()), from_step["verification"]
