"""How high the picked object stood over time, from its stamped poses (``/pg/object_pose``): what the driver
reads to tell whether a pick lifted it. Heights are metres (the pose's z in ``base_link``), stamps ROS
nanoseconds."""

from __future__ import annotations

import bisect
import threading
from collections import deque

HISTORY = 30_000  # samples kept: 10 minutes at 50 Hz


class ObjectHeights:
    """Stamped heights of the object, in the order they were heard (thread-safe)."""

    def __init__(self, history: int = HISTORY) -> None:
        self._stamps: deque[int] = deque(maxlen=history)
        self._heights: deque[float] = deque(maxlen=history)
        self._lock = threading.Lock()

    def add(self, stamp_ns: int, height: float) -> None:
        """One pose's stamp and z; one older than the newest kept is ignored (the stamps stay sorted)."""
        with self._lock:
            if self._stamps and stamp_ns < self._stamps[-1]:
                return
            self._stamps.append(int(stamp_ns))
            self._heights.append(float(height))

    def newest_stamp(self) -> int | None:
        with self._lock:
            return self._stamps[-1] if self._stamps else None

    def height_at(self, stamp_ns: int) -> float | None:
        """The height of the newest pose stamped at or before ``stamp_ns`` (the oldest kept when all are
        later), None when none was heard."""
        with self._lock:
            if not self._stamps:
                return None
            index = bisect.bisect_right(self._stamps, stamp_ns) - 1
            return self._heights[max(index, 0)]

    def heard_between(self, start_ns: int, end_ns: int) -> bool:
        """Whether a pose stamped within [start_ns, end_ns] was heard."""
        with self._lock:
            index = bisect.bisect_left(self._stamps, start_ns)
            return index < len(self._stamps) and self._stamps[index] <= end_ns

    def rise(self, start_ns: int, end_ns: int) -> float | None:
        """How far (m) the object rose from ``start_ns`` to ``end_ns``; None without a pose between them."""
        if not self.heard_between(start_ns, end_ns):
            return None
        return float(self.height_at(end_ns) - self.height_at(start_ns))
