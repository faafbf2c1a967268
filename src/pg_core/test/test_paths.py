"""Allowed roots: a path inside, outside, through a symlink that escapes, and relative paths."""

import os

import pytest

from pg_core.errors import ErrorCode, PgError
from pg_core.paths import ANYWHERE, check_within, is_within


def test_inside_outside_and_a_symlink_that_escapes(tmp_path):
    root, other = tmp_path / "root", tmp_path / "other"
    (root / "sub").mkdir(parents=True)
    other.mkdir()
    (other / "secret.stl").write_text("solid")
    (root / "link").symlink_to(other)
    assert is_within(root / "sub" / "part.stl", [root])
    assert is_within(root / "not" / "yet" / "made", [root])
    assert not is_within(other / "secret.stl", [root])
    assert not is_within(root / "link" / "secret.stl", [root])  # the link leads out
    assert not is_within(root / ".." / "other" / "secret.stl", [root])
    assert not is_within(tmp_path / "rootless", [root])  # a sibling whose name starts like the root
    assert is_within(other / "secret.stl", [root, other]) and is_within("/etc/passwd", [ANYWHERE])


def test_check_within_names_the_path_the_roots_and_the_parameter(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "meshes").mkdir()
    assert check_within("meshes/a.stl", ["meshes"], "mesh file", "mesh_roots") == tmp_path / "meshes" / "a.stl"
    with pytest.raises(PgError) as excinfo:
        check_within("/etc/passwd", ["meshes"], "mesh file", "mesh_roots")
    assert excinfo.value.code == ErrorCode.PATH_NOT_ALLOWED
    assert "/etc/passwd" in excinfo.value.message and str(tmp_path / "meshes") in excinfo.value.message
    assert "mesh_roots" in excinfo.value.message
    with pytest.raises(PgError, match="is empty"):
        check_within(os.fspath(tmp_path), [], "output folder", "output_roots")
