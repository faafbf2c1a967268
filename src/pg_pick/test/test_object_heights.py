"""The stamped heights of the picked object that the driver reads."""

from __future__ import annotations

import pytest

from pg_pick.object_heights import ObjectHeights


def test_rise_reads_the_newest_height_at_or_before_each_time():
    heights = ObjectHeights()
    for stamp, height in [(100, 0.05), (200, 0.05), (300, 0.08), (400, 0.15)]:
        heights.add(stamp, height)
    assert heights.height_at(250) == 0.05 and heights.height_at(400) == 0.15 and heights.height_at(10) == 0.05
    assert heights.rise(150, 450) == pytest.approx(0.10)
    assert heights.rise(150, 350) == pytest.approx(0.03)
    assert heights.newest_stamp() == 400


def test_no_pose_between_the_times_is_no_answer_and_old_stamps_are_ignored():
    heights = ObjectHeights()
    assert heights.rise(0, 10) is None and heights.height_at(5) is None
    heights.add(100, 0.05)
    heights.add(50, 9.0)  # late and older than the newest: ignored
    assert heights.rise(200, 300) is None
    assert heights.rise(0, 150) == 0.0


def test_only_the_newest_history_is_kept():
    heights = ObjectHeights(history=3)
    for stamp in range(10):
        heights.add(stamp, float(stamp))
    assert heights.height_at(0) == 7.0
