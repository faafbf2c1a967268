"""``report.html`` of a design record: one self-contained page for the cell engineer.

The page holds the result (and the error of a failed run), an interactive 3D view of the object, the
gripper, the contacts with their friction cones and the tool path with a time slider that plays the pick,
pictures of the object with its contacts and friction cones, the skeleton, the gripper on the object and
a filmstrip of the insert, plots of the optimizers' convergence and of the joint trajectories, the
verification table, timings, counts, the key parameters and the record's files. Pictures are rendered
offscreen with matplotlib (Agg) and embedded as base64 PNGs; the CSS, the 3D view's data and its scripts
(three.js, vendored and inlined) are in the page: nothing is fetched from elsewhere, so it opens offline.

Frames and units: the record is in the robot base frame ``base_link`` (metres) except ``object.stl``
(object frame, m) and ``gripper.stl`` / ``gripper_pads.stl`` (flange frame ``tool0``, millimetres).
Everything is drawn in the base frame in millimetres. Whatever the record lacks (a failed run has no
gripper and maybe no trajectory) is named on the page instead of drawn.

Modules: :mod:`.load` (record → :class:`RecordView`), :mod:`.geometry`, :mod:`.shading` and
:mod:`.pictures` (the still 3D pictures), :mod:`.plots`, :mod:`.markup` and :mod:`.sections` (HTML),
:mod:`.view3d` (the interactive view's data), :mod:`.page` (the page from ``template.html``),
:mod:`.cli`; package data: ``template.html``, ``view3d.html``, ``report.css``, ``errors.js``,
``viewer.js`` and ``vendor/`` (three.js, its licence and manifest).
"""

from pg_bringup.report.cli import main
from pg_bringup.report.geometry import cone_triangles, decimate, disc_triangles
from pg_bringup.report.load import MissingPartError, RecordView, load_view
from pg_bringup.report.page import render_html, write_report
from pg_bringup.report.plots import phase_spans
from pg_bringup.report.sections import verification_table
from pg_core.record import REPORT_NAME

__all__ = [
    "REPORT_NAME",
    "MissingPartError",
    "RecordView",
    "cone_triangles",
    "decimate",
    "disc_triangles",
    "load_view",
    "main",
    "phase_spans",
    "render_html",
    "verification_table",
    "write_report",
]
