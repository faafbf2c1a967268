"""``./pg candidates`` end to end: it starts the pg_grasp node when none runs, prints JSON or a table,
and turns bad input into an exit code and one line on stderr (never a traceback)."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
import rosproc
from shapes import slotted_block

from pg_core.transforms import invert, pose_to_matrix, transform_points

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
QUICK = ["--set", "grasp.n_points=300", "--set", "grasp.n_candidates=600"]


def pg(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "pg"), *args], capture_output=True, text=True, timeout=300, env=dict(os.environ))


@pytest.fixture(scope="module")
def mesh(tmp_path_factory):
    rosproc.isolate_domain()
    path = tmp_path_factory.mktemp("cli") / "block.stl"
    slotted_block().export(path)
    return path


def test_json_document(mesh):
    out = pg("candidates", str(mesh), "--json", *QUICK)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    assert doc["object"]["mesh"] == str(mesh) and doc["object"]["units"] == "m"
    assert len(doc["object"]["pose_in_base"]) == 7
    c = doc["counts"]
    assert c["sampled"] >= c["stable"] >= c["reachable"] >= len(doc["candidates"]) > 0
    first = doc["candidates"][0]
    assert set(first) == {"rank", "front", "stable", "partial_min_wrench", "finger_length", "contacts"}
    pos = np.array([k["position"] for k in first["contacts"]])
    nrm = np.array([k["normal"] for k in first["contacts"]])
    assert np.all(pos[:, 2] > 0.0) and np.allclose(np.linalg.norm(nrm, axis=1), 1.0)
    assert np.all(pos[:, 1] > 0.5)  # base frame: the object stands in front (+Y) of the robot


def test_table(mesh):
    out = pg("candidates", str(mesh), "--top", "3", *QUICK)
    assert out.returncode == 0, out.stderr
    assert "rank front" in out.stdout and len(out.stdout.strip().splitlines()) == 5


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["/no/such/mesh.stl"], "FILE_NOT_FOUND"),
        (["MESH", "--set", "grasp.mu=-1"], "grasp.mu"),
        (["MESH", "--set", "nonsense"], "NAME=VALUE"),
        (["MESH", "--pose", "0.1", "0.6", "-0.05", "0", "0", "0"], "BELOW_FLOOR"),
    ],
)
def test_bad_input(mesh, args, needle):
    out = pg("candidates", *[str(mesh) if a == "MESH" else a for a in args])
    assert out.returncode != 0
    assert needle in out.stderr
    assert "Traceback" not in out.stderr


def test_contacts_given_in_a_file_come_back_as_the_one_candidate(mesh, tmp_path):
    """The best sampled GC's contacts, written in the mesh's frame, given back with --contacts: that GC alone."""
    sampled = json.loads(pg("candidates", str(mesh), "--json", *QUICK).stdout)
    best = np.array([k["position"] for k in sampled["candidates"][0]["contacts"]])
    pose = pose_to_matrix(sampled["object"]["pose_in_base"])
    in_mesh = transform_points(invert(pose), best)
    given = tmp_path / "contacts.txt"
    given.write_text("# x y z, metres as the mesh\n" + "\n".join(", ".join(f"{v:.12g}" for v in p) for p in in_mesh))
    out = pg("candidates", str(mesh), "--json", "--contacts", str(given), *QUICK)
    assert out.returncode == 0, out.stderr
    doc = json.loads(out.stdout)
    (only,) = doc["candidates"]
    np.testing.assert_allclose([k["position"] for k in only["contacts"]], best, atol=1e-6)
    given.write_text(json.dumps(in_mesh[:2].tolist()))
    refused = pg("candidates", str(mesh), "--contacts", str(given))
    assert refused.returncode == 2 and "BAD_CONTACTS" in refused.stderr and "Traceback" not in refused.stderr
