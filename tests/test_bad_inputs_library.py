"""Every case of the bad-input corpus (tests/bad_inputs.py) judged by the library, without DDS: what a
request can carry through pg_ros.convert.scene_from_spec (load_mesh, validate, make_scene, the parameters),
the rest by validate or make_scene themselves. Each gets its code and a message that says what is wrong;
the inputs that are rightly repaired pass, with the repair noted where validation reports one."""

from __future__ import annotations

import numpy as np
import pytest
from bad_inputs import Case, by_name, cases, judge, unreadable_skip_reason, write_corpus

from pg_core.errors import ErrorCode
from pg_core.mesh import load_mesh

CASES = by_name()


@pytest.fixture(scope="module")
def allowed(tmp_path_factory):
    return write_corpus(tmp_path_factory.mktemp("corpus"))


def test_the_corpus_is_large_and_covers_every_way_of_giving_input():
    assert len(CASES) == len(cases()) >= 40  # names are unique
    assert {case.given for case in cases()} == {"file", "inline", "pose", "parameter", "request"}
    refused = [case for case in cases() if case.expected != ErrorCode.OK]
    assert len(refused) >= 40 and all(case.needle for case in refused)


@pytest.mark.parametrize("name", list(CASES))
def test_case(allowed, name):
    case = CASES[name]
    if case.file == "unreadable.stl" and (reason := unreadable_skip_reason(allowed / case.file)):
        pytest.skip(reason)
    verdict = judge(case, allowed)
    assert verdict.code == case.expected, f"{name}: got {verdict.code.name}: {verdict.message}"
    assert case.needle in verdict.message, f"{name}: {verdict.message!r} lacks {case.needle!r}"
    assert "Traceback" not in verdict.message and "internal error" not in verdict.message
    if case.max_seconds is not None:
        assert verdict.seconds < case.max_seconds, f"{name}: refused after {verdict.seconds:.3f} s"


REPAIRS = {
    "self-intersecting: overlapping shells": "joined 1 overlapping shell",
    "debris shell inside the part": "dropped 1 debris shell",
}


@pytest.mark.parametrize("name", list(REPAIRS))
def test_a_repair_is_reported(allowed, name):
    verdict = judge(CASES[name], allowed)
    assert verdict.code == ErrorCode.OK
    assert any(REPAIRS[name] in note for note in verdict.notes), verdict.notes


@pytest.mark.parametrize(
    ("name", "faces"),
    [("inverted normals", 32), ("one triangle missing", 32), ("every face twice", 32)],
)
def test_a_repaired_file_is_the_good_block(allowed, name, faces):
    """Repaired, not merely accepted: the same closed block with outward normals (the winding and the normals
    trimesh caches agree) as the good file gives."""
    good, _ = load_mesh(allowed / "block.stl")
    mesh, _ = load_mesh(allowed / CASES[name].file)
    assert len(mesh.faces) == len(good.faces) == faces and mesh.is_watertight
    assert mesh.volume == pytest.approx(good.volume, rel=1e-6)
    cross = np.cross(mesh.triangles[:, 1] - mesh.triangles[:, 0], mesh.triangles[:, 2] - mesh.triangles[:, 0])
    assert np.allclose(mesh.face_normals, cross / np.linalg.norm(cross, axis=1)[:, None], atol=1e-9)


def test_the_five_million_face_file_is_refused_without_being_read(allowed):
    """From its header: the file is 250 MB to a reader, refused in well under the time reading it takes."""
    case: Case = CASES["5 million faces (binary STL)"]
    path = allowed / case.file
    assert path.stat().st_size == 84 + 50 * 5_000_000
    verdict = judge(case, allowed)
    assert verdict.code == ErrorCode.SIZE_OUT_OF_RANGE and verdict.seconds < 0.5
