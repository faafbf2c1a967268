"""``python -m pg_bringup.report RECORD_DIR``: write the record's report.html and print its path."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from pg_bringup.report.page import write_report


def main(argv: Sequence[str] | None = None) -> int:
    """Parse ``argv`` (the process's arguments when None), write the report, print its path; exit status."""
    parser = argparse.ArgumentParser(
        prog="python -m pg_bringup.report", description="write report.html for a design record folder"
    )
    parser.add_argument("record_dir", type=Path)
    args = parser.parse_args(argv)
    print(write_report(args.record_dir))
    return 0
