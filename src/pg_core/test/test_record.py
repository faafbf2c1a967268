"""The design record: schema validation, atomic write, the previous record kept, a user's folders never touched."""

import json

import numpy as np
import pytest

from pg_core.errors import ErrorCode
from pg_core.record import OutputFolderError, RecordError, foreign_entries, read_record, write_record
from pg_core.robot import JOINT_NAMES


def minimal(success=True):
    return {
        "success": success,
        "error": {"code": 0, "name": "OK", "message": ""},
        "object": {"mesh": "object.stl", "units": "mm", "pose_in_base": np.r_[0.1, 0.6, 0.0, 0, 0, 0, 1.0]},
        "robot": {
            "urdf": "ur5_robot.urdf",
            "base_frame": "base_link",
            "flange_frame": "tool0",
            "joint_names": JOINT_NAMES,
        },
        "parameters": {"grasp": {"mu": 0.5}, "traj": {"floor_clearance": 0.05}},
        "timing": {"total_s": np.float64(1.5)},
    }


def test_write_and_read(tmp_path):
    out = tmp_path / "out" / "part"
    path = write_record(out, minimal(), {"object.stl": b"solid x\nendsolid x\n"})
    rec = read_record(out)
    assert path == out / "design.json"
    assert rec["timing"]["total_s"] == 1.5 and rec["schema_version"] == 1
    assert set(rec["files"]) == {"object.stl", "design.json"}
    assert (out / "object.stl").read_bytes().startswith(b"solid")


def test_previous_record_is_kept_and_no_partial_left(tmp_path):
    out = tmp_path / "part"
    write_record(out, minimal(), {"a.txt": b"first"})
    write_record(out, minimal(success=False), {"a.txt": b"second"})
    assert (out / "a.txt").read_bytes() == b"second"
    assert (tmp_path / "part.previous" / "a.txt").read_bytes() == b"first"
    assert json.loads((tmp_path / "part.previous" / "design.json").read_text())["success"] is True
    assert not list(tmp_path.glob(".part.*"))


def test_invalid_record_is_refused_and_the_old_one_stays(tmp_path):
    out = tmp_path / "part"
    write_record(out, minimal(), {})
    bad = minimal()
    del bad["parameters"]["grasp"]["mu"]
    with pytest.raises(RecordError, match="parameters/grasp"):
        write_record(out, bad, {})
    assert read_record(out)["success"] is True
    assert not list(tmp_path.glob(".part.*"))


def test_non_finite_numbers_become_null(tmp_path):
    rec = minimal()
    contacts = [{"position": [0, 0, 0], "normal": [0, 0, 1]}] * 3
    rec["grasp"] = {"contacts": contacts, "partial_min_wrench": np.inf, "finger_length": 0.1}
    write_record(tmp_path / "p", rec, {})
    assert read_record(tmp_path / "p")["grasp"]["partial_min_wrench"] is None


def _tree(folder):
    """Every file under ``folder`` with its bytes (what a user would miss if it changed)."""
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_users_folder_is_refused_and_left_as_it_is(tmp_path):
    desktop = tmp_path / "Desktop"
    desktop.mkdir()
    (desktop / "thesis.txt").write_text("four years of work")
    (desktop / "design.json").write_text('{"my": "own json"}')  # not one of our records
    before = _tree(tmp_path)
    for _ in range(2):
        with pytest.raises(OutputFolderError, match=r"thesis\.txt") as excinfo:
            write_record(desktop, minimal(), {"a.txt": b"x"})
        assert excinfo.value.code == ErrorCode.OUTPUT_DIR_NOT_A_RECORD
    assert _tree(tmp_path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Desktop"]


def test_a_file_in_place_of_the_folder_is_refused(tmp_path):
    (tmp_path / "part").write_text("a file")
    with pytest.raises(OutputFolderError, match="is a file"):
        write_record(tmp_path / "part", minimal(), {})
    assert (tmp_path / "part").read_text() == "a file"


def test_an_empty_folder_is_filled_in_place(tmp_path):
    out = tmp_path / "part"
    out.mkdir()
    inode = out.stat().st_ino
    write_record(out, minimal(), {"a.txt": b"first"})
    assert out.stat().st_ino == inode and (out / "a.txt").read_bytes() == b"first"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["part"]


def test_a_users_previous_folder_is_never_replaced(tmp_path):
    out = tmp_path / "part"
    write_record(out, minimal(), {"a.txt": b"first"})
    users = tmp_path / "part.previous"
    users.mkdir()
    (users / "thesis.txt").write_text("mine")
    before = _tree(tmp_path)
    with pytest.raises(OutputFolderError, match=r"part\.previous is in the way.*thesis.txt"):
        write_record(out, minimal(), {"a.txt": b"second"})
    assert _tree(tmp_path) == before


def test_a_file_a_user_added_to_a_record_keeps_it_from_being_moved_or_deleted(tmp_path):
    out = tmp_path / "part"
    write_record(out, minimal(), {"a.txt": b"first"})
    (out / "report.html").write_text("<html>")  # the report is ours
    write_record(out, minimal(), {"a.txt": b"second"})
    (out / "notes.txt").write_text("mine")
    with pytest.raises(OutputFolderError, match=r"notes\.txt"):
        write_record(out, minimal(), {"a.txt": b"third"})
    assert (out / "notes.txt").read_text() == "mine"
    (out / "notes.txt").unlink()
    (tmp_path / "part.previous" / "notes.txt").write_text("mine too")
    with pytest.raises(OutputFolderError, match=r"notes\.txt"):
        write_record(out, minimal(), {"a.txt": b"third"})
    assert (tmp_path / "part.previous" / "notes.txt").read_text() == "mine too"


def test_records_rotate_each_replacing_the_one_before(tmp_path):
    out = tmp_path / "part"
    for content in (b"first", b"second", b"third"):
        write_record(out, minimal(), {"a.txt": content})
        (out / "report.html").write_text("<html>")
    assert (out / "a.txt").read_bytes() == b"third"
    assert (tmp_path / "part.previous" / "a.txt").read_bytes() == b"second"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["part", "part.previous"]


def test_foreign_entries_names_what_is_not_ours(tmp_path):
    assert foreign_entries(tmp_path / "missing") == []
    write_record(tmp_path / "rec", minimal(), {"a.txt": b"x"})
    (tmp_path / "rec" / ".report.html.123.partial").write_text("")
    assert foreign_entries(tmp_path / "rec") == []
    (tmp_path / "rec" / "b.txt").write_text("")
    assert foreign_entries(tmp_path / "rec") == ["b.txt"]
    (tmp_path / "rec" / "design.json").write_text("[1, 2]")
    assert foreign_entries(tmp_path / "rec") == [".report.html.123.partial", "a.txt", "b.txt", "design.json"]


def test_the_layout_of_the_records_recording_is_ours(tmp_path):
    out = tmp_path / "part"
    write_record(out, minimal(), {"run.mcap": b"\x89MCAP0\r\n"})
    (out / "run.foxglove-layout.json").write_text("{}")
    assert foreign_entries(out) == []
    write_record(out, minimal(), {"run.mcap": b"\x89MCAP0\r\n"})  # replaced, the layout moves with it
    assert (tmp_path / "part.previous" / "run.foxglove-layout.json").is_file()
