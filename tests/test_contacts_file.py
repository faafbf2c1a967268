"""``--contacts FILE``: the formats read (text lines with spaces or commas and comments, a JSON list) and a
specific error for anything else."""

from __future__ import annotations

import numpy as np
import pytest

from pg_bringup.object_args import read_contacts
from pg_core.errors import ErrorCode, PgError

POINTS = [[0.01, -0.02, 0.03], [0.04, 0.05, 0.06], [-0.07, 0.08, 0.09]]


@pytest.mark.parametrize(
    "text",
    [
        "0.01 -0.02 0.03\n0.04 0.05 0.06\n-0.07 0.08 0.09\n",
        "# picked in CAD, metres\n0.01, -0.02, 0.03\n\n0.04,0.05,0.06  # second\n-0.07 0.08 0.09",
        "[[0.01, -0.02, 0.03], [0.04, 0.05, 0.06], [-0.07, 0.08, 0.09]]",
    ],
)
def test_the_formats_read_give_the_three_points(tmp_path, text):
    path = tmp_path / "contacts.txt"
    path.write_text(text)
    np.testing.assert_array_equal(read_contacts(path), POINTS)


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("0.01 0.02 0.03\n0.04 0.05 0.06\n", "expected three finite points"),
        ("0.01 0.02\n0.04 0.05 0.06\n0.07 0.08 0.09\n", "not three points"),
        ("one two three\n", "not three points"),
        ("[[0, 0, 0], [1, 1, 1], [2, 2, nan]]", "not three points"),
        ("0 0 0\n1 1 1\n2 2 inf\n", "expected three finite points"),
    ],
)
def test_anything_else_is_refused_naming_the_file(tmp_path, text, needle):
    path = tmp_path / "contacts.txt"
    path.write_text(text)
    with pytest.raises(PgError) as refused:
        read_contacts(path)
    assert refused.value.code == ErrorCode.BAD_CONTACTS
    assert str(path) in refused.value.message and needle in refused.value.message


def test_a_missing_file_is_not_found(tmp_path):
    with pytest.raises(PgError) as refused:
        read_contacts(tmp_path / "nope.txt")
    assert refused.value.code == ErrorCode.FILE_NOT_FOUND
