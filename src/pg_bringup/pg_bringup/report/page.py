"""report.html assembled from ``template.html`` (``string.Template``) and written atomically."""

from __future__ import annotations

import os
import time
from datetime import UTC, datetime
from pathlib import Path
from string import Template

from pg_bringup.report.assets import THREE_BUNDLE, script, text
from pg_bringup.report.load import RecordView, load_view
from pg_bringup.report.markup import escape
from pg_bringup.report.sections import (
    convergence_section,
    files_section,
    grasp_section,
    gripper_section,
    header,
    motion_section,
    object_name,
    parameters_section,
    physics_section,
    summary_section,
    timing_counts_section,
    verification_section,
)
from pg_bringup.report.view3d import view3d_section
from pg_core.record import REPORT_NAME

SECTIONS = (
    "summary",
    "verification",
    "view3d",
    "physics",
    "grasp",
    "gripper",
    "motion",
    "convergence",
    "timing",
    "parameters",
)


def _sections(view: RecordView) -> tuple[dict[str, str], bool]:
    """HTML per template slot of :data:`SECTIONS`, and whether the page holds the 3D viewer."""
    if not view.record:
        return dict.fromkeys(SECTIONS, ""), False
    view3d, has_viewer = view3d_section(view)
    return {
        "summary": summary_section(view),
        "verification": verification_section(view),
        "physics": physics_section(view),
        "view3d": view3d,
        "grasp": grasp_section(view),
        "gripper": gripper_section(view),
        "motion": motion_section(view),
        "convergence": convergence_section(view),
        "timing": timing_counts_section(view),
        "parameters": parameters_section(view),
    }, has_viewer


def render_html(view: RecordView, generated: str | None = None) -> str:
    """The whole page for a loaded record."""
    start = time.perf_counter()
    generated = generated or datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")
    sections, has_viewer = _sections(view)
    files = files_section(view)
    title = f"{'SUCCESS' if view.record.get('success') is True else 'FAILED'} · {object_name(view.record)}"
    return Template(text("template.html")).substitute(
        title=escape(title),
        css=text("report.css"),
        error_hook=script("errors.js") if has_viewer else "",
        header=header(view, generated),
        files=files,
        scripts=f"{script(THREE_BUNDLE)}\n{script('viewer.js')}" if has_viewer else "",
        seconds=f"{time.perf_counter() - start:.1f}",
        **sections,
    )


def write_report(record_dir: str | Path) -> Path:
    """Render ``record_dir/report.html`` from the record in that folder and return its path."""
    folder = Path(record_dir)
    view = load_view(folder)
    out = folder / REPORT_NAME
    tmp = out.with_name(f".{REPORT_NAME}.{os.getpid()}.partial")
    tmp.write_text(render_html(view), encoding="utf-8")
    tmp.replace(out)  # a reader never sees half a page
    return out
