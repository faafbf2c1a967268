"""Error codes shared by the library, the nodes and the CLI.

The numeric values are the constants of ``pg_msgs/msg/ErrorCode.msg`` (a test keeps the two equal), so a
library error crosses a service or action unchanged: ``code`` as the number, ``message`` as the text.
"""

from __future__ import annotations

from enum import IntEnum


class ErrorCode(IntEnum):
    """Why a request failed. 0 means success."""

    OK = 0
    EMPTY_MESH = 1
    NOT_A_MESH = 2
    NONFINITE_VERTICES = 3
    DEGENERATE_MESH = 4
    NOT_WATERTIGHT = 5
    MULTIPLE_BODIES = 6
    SIZE_OUT_OF_RANGE = 7
    UNITS_SUSPECT = 8
    FILE_NOT_FOUND = 9
    BAD_POSE = 10
    BELOW_FLOOR = 11
    BAD_PARAMETER = 12
    UNREACHABLE_POSE = 13
    OUTPUT_DIR_NOT_A_RECORD = 14
    PATH_NOT_ALLOWED = 15
    BAD_CONTACTS = 16
    NO_STABLE_CANDIDATE = 20
    NO_REACHABLE_CANDIDATE = 21
    NO_TRAJECTORY = 30
    ARM_COLLISION = 31
    TOPOLOGY_FAILED = 40
    DOMAIN_TOO_LARGE = 41
    VERIFICATION_FAILED = 50
    PICKUP_FAILED = 51
    ROBOT_STATE_UNKNOWN = 60
    ROBOT_STATE_STALE = 61
    START_STATE_MISMATCH = 62
    CONTROLLER_INACTIVE = 63
    PICK_NOT_SETTLED = 64
    NODE_LOST = 70
    CANCELED = 90
    INTERNAL = 99


class PgError(Exception):
    """A failure with a code from :class:`ErrorCode` and a message meant for the user."""

    def __init__(self, code: ErrorCode, message: str) -> None:
        super().__init__(message)
        self.code = ErrorCode(code)
        self.message = message

    def __str__(self) -> str:
        return f"{self.code.name}: {self.message}"
