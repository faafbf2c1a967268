"""Write the physics block into an existing record's ``design.json`` without touching anything else.

The file is read, its ``physics`` key set, and the result written to a temporary file in the same folder and
renamed over ``design.json`` (``os.replace``, atomic on one file system): a crash leaves the old record or
the new one, never half of either. Nothing else in the folder is moved or deleted.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any

KEY = "physics"


def write_physics_block(folder: str | Path, block: dict[str, Any]) -> Path:
    """Set ``design.json``'s ``physics`` key of the record in ``folder`` to ``block``; returns the file's path."""
    path = Path(folder) / "design.json"
    record = json.loads(path.read_text())
    if not isinstance(record, dict):
        raise ValueError(f"{path} does not hold a JSON object")
    record[KEY] = block
    handle, temporary = tempfile.mkstemp(prefix=".design.json.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(handle, "w") as stream:
            stream.write(json.dumps(record, indent=2) + "\n")
            stream.flush()
            os.fsync(stream.fileno())
        os.chmod(temporary, path.stat().st_mode & 0o777)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path
