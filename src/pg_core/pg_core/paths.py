"""Paths a client names, checked against the folders the graph may read from or write to.

A service that opens any file a request names lets any client on the DDS domain read any file the node
can read, and an action that writes where a goal says lets it write anywhere. Each node is given allowed
roots; a path is inside one when its real path (symlinks followed, so a link cannot escape) lies under
the root's real path.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

from pg_core.errors import ErrorCode, PgError

ANYWHERE = "/"  # the root that allows every path


def real_path(path: str | Path) -> Path:
    """``path`` made absolute with every symlink resolved (a path that does not exist yet is fine)."""
    return Path(os.path.realpath(os.path.expanduser(str(path))))


def is_within(path: str | Path, roots: Sequence[str | Path]) -> bool:
    target = real_path(path)
    return any(target.is_relative_to(real_path(root)) for root in roots)


def check_within(path: str | Path, roots: Sequence[str | Path], what: str, parameter: str) -> Path:
    """The real path of ``path`` when it lies under one of ``roots``; PgError(PATH_NOT_ALLOWED) naming
    ``what`` (e.g. "mesh file") and the node ``parameter`` that sets the roots otherwise."""
    if not roots:
        raise PgError(ErrorCode.PATH_NOT_ALLOWED, f"no {what} is allowed: the node's {parameter} is empty")
    if not is_within(path, roots):
        shown = ", ".join(str(real_path(root)) for root in roots)
        raise PgError(
            ErrorCode.PATH_NOT_ALLOWED,
            f"the {what} {path} (really {real_path(path)}) lies outside the allowed folders ({shown}); "
            f"the graph's {parameter} parameter sets them",
        )
    return real_path(path)
