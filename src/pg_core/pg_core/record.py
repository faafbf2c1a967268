"""The design record: ``design.json`` and the files beside it, written atomically.

A run's files are written into a staging folder next to the output folder and swapped in when complete,
so a crash never leaves a half-written record, and the previous record stays as ``<out>.previous``
until the next complete one replaces it. The schema is ``pg_core/schema/design.schema.json``.

The output folder belongs to whoever named it: the writer renames or deletes a folder only when it is one
of its own records (a ``design.json`` of this schema and nothing but the files that record lists), writes
into an existing empty folder in place, and refuses anything else with :class:`OutputFolderError`.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np

from pg_core.errors import ErrorCode, PgError

SCHEMA_PATH = Path(__file__).with_name("schema") / "design.schema.json"
SCHEMA_VERSION = 1
REPORT_NAME = "report.html"  # rendered into a record folder after design.json (pg_bringup.report)
LAYOUT_SUFFIX = ".foxglove-layout.json"  # ./pg replay --layout writes <recording>.foxglove-layout.json beside it


class RecordError(ValueError):
    """The record does not follow the schema (the message names the field)."""


class OutputFolderError(PgError):
    """The output folder (or the ``.previous`` beside it) holds something that is not one of our records."""

    def __init__(self, message: str) -> None:
        super().__init__(ErrorCode.OUTPUT_DIR_NOT_A_RECORD, message)


def schema() -> dict[str, Any]:
    return json.loads(SCHEMA_PATH.read_text())


def plain(value: Any) -> Any:
    """numpy values → JSON values; non-finite floats → None (JSON has no inf/NaN)."""
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, (np.integer,)):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def validate_record(record: Mapping[str, Any]) -> None:
    try:
        jsonschema.validate(record, schema())
    except jsonschema.ValidationError as exc:
        where = "/".join(map(str, exc.absolute_path)) or "(top)"
        raise RecordError(f"design record invalid at {where}: {exc.message}") from exc


def foreign_entries(folder: str | Path) -> list[str]:
    """Names in ``folder`` that no design record of ours put there (sorted; empty when all are ours).

    A missing or empty folder has none. A folder is ours when its ``design.json`` is a record of this
    writer (a JSON object with ``schema_version`` and ``files``); then the names its ``files`` lists, the
    report, the report's unfinished temporary files and the Foxglove layout of its recording are ours,
    anything else is not. A folder without
    such a design.json holds only foreign entries, and so does a path that is a file.
    """
    folder = Path(folder)
    if not folder.exists() and not folder.is_symlink():
        return []
    if not folder.is_dir():
        return [folder.name]
    names = sorted(entry.name for entry in folder.iterdir())
    ours = _names_of_record(folder / "design.json")
    if not ours:
        return names
    return [name for name in names if name not in ours and not _is_report_partial(name)]


def _names_of_record(design_json: Path) -> set[str]:
    """The names a record of ours at ``design_json`` accounts for; empty when it is not one of ours."""
    try:
        record = json.loads(design_json.read_text())
    except (OSError, ValueError):
        return set()
    if not isinstance(record, dict) or "schema_version" not in record or not isinstance(record.get("files"), dict):
        return set()
    listed = set(record["files"])
    layouts = {name.removesuffix(".mcap") + LAYOUT_SUFFIX for name in listed if name.endswith(".mcap")}
    return listed | layouts | {"design.json", REPORT_NAME}


def _is_report_partial(name: str) -> bool:
    return name.startswith(f".{REPORT_NAME}.") and name.endswith(".partial")


def _listing(names: list[str], limit: int = 5) -> str:
    shown = ", ".join(names[:limit])
    return shown + (f" and {len(names) - limit} more" if len(names) > limit else "")


def check_output_folder(out_dir: str | Path) -> None:
    """Raise :class:`OutputFolderError` unless :func:`write_record` may write ``out_dir``.

    It may when ``out_dir`` is missing, an empty folder, or one of our records; in the last case the
    ``<out_dir>.previous`` it would replace must be missing or one of our records as well.
    """
    out = Path(out_dir).resolve()
    foreign = foreign_entries(out)
    if foreign:
        what = "is a file" if out.exists() and not out.is_dir() else f"holds {_listing(foreign)}"
        raise OutputFolderError(
            f"the output folder {out} {what}, which no design record of ours wrote; it is left as it is: "
            "name a new or empty folder, or one a design wrote"
        )
    previous = out.with_name(out.name + ".previous")
    if out.is_dir() and any(out.iterdir()) and previous.exists():
        foreign = foreign_entries(previous)
        if foreign or not _names_of_record(previous / "design.json"):
            holds = f"it holds {_listing(foreign)}" if foreign else "it has no design.json"
            raise OutputFolderError(
                f"{previous} is in the way: the record now in {out} would become {previous.name}, but that "
                f"is not one of our records ({holds}); it is left as it is: "
                "move it away or name another output folder"
            )


def write_record(out_dir: str | Path, record: Mapping[str, Any], files: Mapping[str, bytes | Path]) -> Path:
    """Write ``design.json`` and ``files`` (name → bytes, or a path to copy) into ``out_dir`` atomically.

    ``record["files"]`` is set to the names written. An earlier record in ``out_dir`` becomes
    ``<out_dir>.previous`` (replacing the one before it); an empty ``out_dir`` is filled in place.
    Raises :class:`OutputFolderError`, before writing anything, when ``out_dir`` or its ``.previous``
    is not ours (see :func:`check_output_folder`). Returns the path of design.json.
    """
    out = Path(out_dir).resolve()
    check_output_folder(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    record = plain(dict(record))
    record["schema_version"] = SCHEMA_VERSION
    record.setdefault("files", {})
    for name in files:
        record["files"].setdefault(name, "")
    record["files"]["design.json"] = "this record"
    validate_record(record)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    try:
        for name, content in files.items():
            target = stage / name
            if isinstance(content, (bytes, bytearray)):
                target.write_bytes(content)
            else:
                shutil.copyfile(content, target)
        (stage / "design.json").write_text(json.dumps(record, indent=2) + "\n")
        for f in stage.iterdir():
            with open(f, "rb") as fh:
                os.fsync(fh.fileno())
        check_output_folder(out)  # the folder may have changed while the files were written
        _swap_in(stage, out)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        raise
    return out / "design.json"


def _swap_in(stage: Path, out: Path) -> None:
    """Make the complete ``stage`` folder the record at ``out`` (checked by :func:`check_output_folder`)."""
    if out.is_dir() and not any(out.iterdir()):
        # An empty folder someone made for us stays (with its owner and mode); design.json goes in last.
        for entry in sorted(stage.iterdir(), key=lambda entry: entry.name == "design.json"):
            entry.rename(out / entry.name)
        stage.rmdir()
        return
    if out.exists():
        previous = out.with_name(out.name + ".previous")
        if previous.exists():
            shutil.rmtree(previous)  # one of our records: check_output_folder made sure
        out.rename(previous)
    stage.rename(out)


def read_record(path: str | Path) -> dict[str, Any]:
    """Load and validate a design.json (a folder or the file itself)."""
    path = Path(path)
    if path.is_dir():
        path = path / "design.json"
    record = json.loads(path.read_text())
    validate_record(record)
    return record
