"""The sections of report.html as HTML: header, summary, verification, grasp, gripper, motion,
convergence, timings and counts, parameters, files. Lengths on the page are mm (base frame
``base_link`` unless a row says tool0), angles rad, times s."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from pg_bringup.report.load import MM, RecordView
from pg_bringup.report.markup import escape, figure, fmt, missing, section, size_text, table, vec
from pg_bringup.report.pictures import (
    picture_contacts,
    picture_filmstrip,
    picture_gripper,
    picture_pickup,
    picture_skeleton,
)
from pg_bringup.report.plots import phase_spans, plot_convergence, plot_joints
from pg_core.record import REPORT_NAME

KEY_PARAMETERS = (  # (section, name, label) shown first; all parameters follow in a folded table
    ("grasp", "mu", "μ (friction coefficient)"),
    ("traj", "floor_clearance", "h (flange clearance above the floor)"),
    ("topopt", "voxel", "voxel edge"),
    ("traj", "population", "CRS2 population"),
    ("traj", "max_evals", "evaluation budget per candidate"),
    ("traj", "n_keyframes", "keyframes n"),
    ("traj", "finger_joints", "joints per finger m"),
    ("grasp", "cone_sides", "friction cone sides"),
    ("topopt", "volume_fraction", "volume fraction"),
    ("topopt", "iterations", "topology iterations"),
    ("topopt", "object_mass", "object mass"),
    ("driver", "control_rate", "control rate"),
    ("driver", "speed_scaling", "speed scaling"),
    ("driver", "lift_height", "lift height"),
)
TIMING_STAGES = (
    ("candidates_s", "grasp candidates"),
    ("trajectory_s", "trajectory + skeleton"),
    ("topology_s", "topology optimization"),
    ("verification_s", "verification"),
    ("physics_s", "physics check"),
    ("execution_s", "execution (pick)"),
)


def object_name(record: dict) -> str:
    """The object's file name, for the title."""
    obj = record.get("object") or {}
    return Path(obj.get("source") or obj.get("mesh") or "object").name


def header(view: RecordView, generated: str) -> str:
    """The coloured result banner (with the error of a failed run) and the notes on what could not be read."""
    record = view.record
    ok = record.get("success") is True
    obj = record.get("object") or {}
    error = record.get("error") or {}
    badge = "SUCCESS" if ok else "FAILED"
    parts = [
        f'<header class="result {"ok" if ok else "failed"}">',
        f'<h1><span class="badge">{badge}</span>Passive gripper design: {escape(object_name(record))}</h1>',
        '<div class="meta">',
        f"Object file given in <b>{escape(str(obj.get('units', '?')))}</b>"
        f"{' (' + escape(obj['source']) + ')' if obj.get('source') else ''} · "
        "this page: millimetres, radians, seconds, robot base frame <code>base_link</code> (Z up, floor z = 0) · "
        f"record <code>{escape(str(view.folder))}</code> · generated {escape(generated)}",
        "</div>",
    ]
    if not ok:
        code = error.get("code", "?")
        parts.append(
            f'<div class="error"><b>{escape(str(error.get("name", "ERROR")))} ({escape(str(code))})'
            f"{' in stage ' + escape(error['stage']) if error.get('stage') else ''}:</b> "
            f"{escape(str(error.get('message') or 'the record gives no message'))}</div>"
        )
    parts.append("</header>")
    for note in view.notes:
        parts.append(f'<div class="missing">{escape(note)}</div>')
    return "".join(parts)


def summary_section(view: RecordView) -> str:
    """Cards with the headline numbers."""
    record = view.record
    checks = record.get("verification") or {}
    passed = sum(1 for c in checks.values() if isinstance(c, dict) and c.get("passed") is True)
    gripper = record.get("gripper") or {}
    grasp = record.get("grasp") or {}
    timing = record.get("timing") or {}
    cards = [
        ("result", "success" if record.get("success") is True else "failed"),
        ("verification passed", f"{passed} / {len(checks)}" if checks else "—"),
        ("gripper mass", f"{fmt(gripper.get('mass_g'))} g" if "mass_g" in gripper else "—"),
        ("gripper volume", f"{fmt(gripper.get('volume_cm3'))} cm³" if "volume_cm3" in gripper else "—"),
        ("grasp", grasp_origin(grasp)),
        ("finger length", f"{fmt(grasp['finger_length'] * MM)} mm" if grasp.get("finger_length") else "—"),
        ("keyframes", str(len(view.keyframes)) if view.keyframes is not None else "—"),
        ("pick duration", f"{view.trajectory[0][-1]:.2f} s" if view.trajectory is not None else "—"),
        ("design time", f"{fmt(timing['total_s'])} s" if timing.get("total_s") is not None else "—"),
    ]
    cells = "".join(
        f'<div class="card"><div class="k">{escape(k)}</div><div class="v">{escape(v)}</div></div>' for k, v in cards
    )
    return section("Summary", f'<div class="cards">{cells}</div>{adjustments_text(record)}', "summary")


def grasp_origin(grasp: dict) -> str:
    """Where the record's grasp came from: given by hand, or the sampled candidate of its rank."""
    if grasp.get("given"):
        return "given (--contacts)"
    return f"sampled, rank {grasp['rank']}" if "rank" in grasp else "—"


def adjustments_text(record: dict) -> str:
    """A paragraph per parameter change the run made on its own (the record's ``adjustments``), or ""."""
    paragraphs = []
    for adjustment in record.get("adjustments") or []:
        changes = ", ".join(
            f"{change.get('parameter')} {fmt(change.get('from'))} → {fmt(change.get('to'))} m"
            for change in adjustment.get("changes") or []
        )
        paragraphs.append(
            f"<p><b>Adjusted in the {escape(str(adjustment.get('stage', '')))} stage:</b> {escape(changes)} "
            f"({escape(str(adjustment.get('reason', '')))}; without it: "
            f"{escape(str(adjustment.get('first_error', '')))})</p>"
        )
    return "".join(paragraphs)


def verification_table(checks: dict[str, Any]) -> str:
    """Name, value, tolerance, unit, PASS/FAIL and detail of each check, in the record's order."""
    if not checks:
        return missing("the record holds no verification (the run ended before it)")
    rows = []
    for name, c in checks.items():
        c = c if isinstance(c, dict) else {}
        ok = c.get("passed") is True
        rows.append(
            [
                escape(name),
                fmt(c.get("value")),
                fmt(c.get("tolerance")),
                escape(str(c.get("unit", ""))),
                ("PASS" if ok else "FAIL", "pass" if ok else "fail"),
                escape(str(c.get("detail", ""))),
            ]
        )
    return table(["check", "value", "tolerance", "unit", "result", "detail"], rows, numeric=(1, 2))


def verification_section(view: RecordView) -> str:
    return section("Verification", verification_table(view.record.get("verification") or {}), "verification")


def physics_section(view: RecordView) -> str:
    """The physics check: pickups k/N, the post-grasp roll and tilt angles, and each trial's placement error
    and outcome."""
    physics = view.record.get("physics")
    if not isinstance(physics, dict):
        return section(
            "Physics", missing("no physics check in this record (./pg simulate RECORD_DIR runs it)"), "physics"
        )

    def angle(name: str) -> str:
        value = physics.get(name)
        return "-" if value is None else f"{value:.0f}°"

    summary = table(
        ["pickups", "roll CW", "roll CCW", "forward tilt", "simulated", "wall clock"],
        [
            [
                escape(f"{physics.get('pickups', 0)}/{physics.get('trials_run', 0)}"),
                angle("roll_cw_deg"),
                angle("roll_ccw_deg"),
                angle("tilt_deg"),
                fmt(physics.get("sim_s")) + " s",
                fmt(physics.get("wall_s")) + " s",
            ]
        ],
    )
    rows = []
    for trial in physics.get("trials") or []:
        ok = trial.get("success") is True
        rows.append(
            [
                escape(str(trial.get("index", ""))),
                fmt(1000 * float(trial.get("dx", 0.0))),
                fmt(1000 * float(trial.get("dy", 0.0))),
                fmt(math.degrees(float(trial.get("dyaw", 0.0)))),
                fmt(1000 * float(trial.get("rise", 0.0))),
                ("PASS" if ok else "FAIL", "pass" if ok else "fail"),
                escape(str(trial.get("reason", ""))),
            ]
        )
    trials = table(["trial", "dx mm", "dy mm", "dyaw °", "rise mm", "result", "reason"], rows, numeric=(1, 2, 3, 4))
    note = (
        "<p>MuJoCo, as the paper's real-world protocol: trial 0 places the object as designed, the others within "
        "±sim.place_xy and ±sim.place_yaw; roll and tilt from the lifted state until the object leaves (360° at "
        "most).</p>"
    )
    pictures = figure(
        view,
        picture_pickup,
        "pickup in simulation",
        "Trial 0 as simulated: approach, insert, lift and settle, the object where MuJoCo put it.",
    )
    return section("Physics", note + summary + pictures + trials, "physics")


def grasp_section(view: RecordView) -> str:
    """The contact picture and the contacts' table."""
    grasp = view.record.get("grasp") or {}
    body = [
        figure(
            view,
            picture_contacts,
            "object with contacts and friction cones",
            "Object in the base frame; the cones open along the outward normals with half-angle atan μ "
            "(the contact force pushes into the object inside the mirrored cone).",
        )
    ]
    if grasp.get("contacts"):
        rows = []
        for i, c in enumerate(grasp["contacts"]):
            force = c.get("force")
            rows.append(
                [str(i + 1), vec(c["position"], MM, 2), vec(c["normal"], 1, 3), vec(force, 1, 3) if force else "—"]
            )
        body.append(table(["contact", "position [mm]", "outward normal", "force per N of weight"], rows))
        wrench = grasp.get("partial_min_wrench", "absent")
        body.append(
            f'<p class="note">partial minimum wrench: '
            f"{'force closure (unbounded)' if wrench is None else fmt(wrench)}"
            f" · finger length {fmt((grasp.get('finger_length') or 0) * MM)} mm"
            f"{' · candidate rank ' + str(grasp['rank']) if 'rank' in grasp else ''}</p>"
        )
    return section("Grasp: object, contacts and friction cones", "".join(body), "grasp")


def gripper_section(view: RecordView) -> str:
    """The skeleton and gripper pictures and the gripper's table."""
    body = [
        figure(
            view,
            picture_skeleton,
            "skeleton at the grasp pose",
            "The skeleton the trajectory optimizer found: three polylines in the flange frame tool0, "
            "drawn at the grasp pose.",
        )
    ]
    body.append(
        figure(
            view,
            picture_gripper,
            "gripper on the object at the grasp pose",
            "The printed gripper (gripper.stl, tool0 frame, mm) placed at the last keyframe.",
        )
    )
    gripper = view.record.get("gripper") or {}
    if gripper:
        bbox = gripper.get("bbox_mm")
        size = vec(np.subtract(bbox[1], bbox[0]), 1, 1) if bbox else "—"
        rows = [
            ["mass", f"{fmt(gripper.get('mass_g'))} g"],
            ["volume", f"{fmt(gripper.get('volume_cm3'))} cm³"],
            ["voxel edge", f"{fmt(gripper.get('voxel_mm'))} mm"],
            ["bounding box size (tool0)", f"{size} mm"],
            ["bounding box corners (tool0)", f"{vec(bbox[0], 1, 1)} – {vec(bbox[1], 1, 1)} mm" if bbox else "—"],
            [
                "mesh",
                f"<code>{escape(str(gripper.get('mesh')))}</code> in {escape(str(gripper.get('mesh_units')))}, "
                f"frame <code>{escape(str(gripper.get('frame')))}</code>",
            ],
        ]
        body.append(table(["gripper", "value"], rows))
    return section("Skeleton and gripper", "".join(body), "gripper")


def motion_section(view: RecordView) -> str:
    """The filmstrip, the joint plot, the phases' table and the keyframes."""
    body = [
        figure(
            view,
            picture_filmstrip,
            "filmstrip of the insert motion",
            "Frames at equal steps along the piecewise-linear joint path through the keyframes "
            "(first = approach, last = grasp); dashed: path of the flange origin.",
        )
    ]
    body.append(
        figure(
            view,
            plot_joints,
            "joint positions and velocities",
            "trajectory.csv at the control rate; shaded: the pick's phases; dashed: the velocity limit "
            "used for timing.",
        )
    )
    if view.trajectory is not None:
        t, phases, _, qd = view.trajectory
        rows = []
        for name, a, b in phase_spans(t, phases):
            sel = (t >= a) & (t <= b)
            rows.append([escape(name), f"{a:.3f}", f"{b - a:.3f}", f"{np.max(np.abs(qd[sel])):.3f}"])
        body.append(
            table(["phase", "start [s]", "duration [s]", "max |joint velocity| [rad/s]"], rows, numeric=(1, 2, 3))
        )
    if view.keyframes is not None:
        rows = [
            [
                str(i + 1) + (" (approach)" if i == 0 else " (grasp)" if i == len(view.keyframes) - 1 else ""),
                *(f"{v:.4f}" for v in k),
            ]
            for i, k in enumerate(view.keyframes)
        ]
        names = [n.removesuffix("_joint") for n in (view.record.get("robot") or {}).get("joint_names", [])]
        body.append(
            "<h3>Keyframes [rad]</h3>"
            + table(["keyframe", *(names or [f"q{j}" for j in range(6)])], rows, numeric=range(1, 7))
        )
    return section("Insert motion and joint trajectories", "".join(body), "motion")


def timing_counts_section(view: RecordView) -> str:
    """Time per stage (with bars) beside the record's counts."""
    timing = view.record.get("timing") or {}
    total = timing.get("total_s")
    known = dict(TIMING_STAGES)
    rows = []
    stages = [k for k, _ in TIMING_STAGES if k in timing] + [k for k in timing if k not in known and k != "total_s"]
    for key in stages:
        value = timing[key]
        width = 0 if not (total and value) else max(1, round(180 * value / total))
        rows.append([escape(known.get(key, key)), fmt(value), f'<span class="bar" style="width:{width}px"></span>'])
    rows.append(["<b>total</b>", f"<b>{fmt(total)}</b>", ""])
    left = "<h3>Timings</h3>" + table(["stage", "time [s]", ""], rows, numeric=(1,))
    counts = view.record.get("counts") or {}
    right = "<h3>Counts</h3>" + (
        table(["what", "count"], [[escape(k), fmt(v)] for k, v in counts.items()], numeric=(1,))
        if counts
        else missing("the record holds no counts")
    )
    return section("Timings and counts", f'<div class="two"><div>{left}</div><div>{right}</div></div>', "timing")


def _unit(section_name: str, name: str) -> str:
    from pg_core.params import ParamError, spec

    try:
        unit = spec(section_name, name)["unit"]
    except ParamError:
        return ""
    return "" if unit == "1" else unit  # dimensionless


def parameters_section(view: RecordView) -> str:
    """The key parameters first, all of them in a folded table."""
    params = view.record.get("parameters") or {}
    rows = []
    for section_name, name, label in KEY_PARAMETERS:
        value = (params.get(section_name) or {}).get(name)
        unit = _unit(section_name, name)
        if name == "voxel" and value is not None:  # the voxel reads better in mm
            value, unit = value * MM, "mm"
        rows.append([escape(label), f"<code>{section_name}.{name}</code>", fmt(value), escape(unit)])
    body = table(["parameter", "name", "value", "unit"], rows, numeric=(2,))
    full = [
        [f"<code>{escape(s)}.{escape(n)}</code>", escape(fmt(v)), escape(_unit(s, n))]
        for s, sec in params.items()
        if isinstance(sec, dict)
        for n, v in sec.items()
    ]
    if full:
        body += (
            f"<details><summary>all {len(full)} parameters</summary>{table(['name', 'value', 'unit'], full)}</details>"
        )
    return section("Key parameters", body, "parameters")


def files_section(view: RecordView) -> str:
    """The record folder's files with their sizes and what design.json says they are."""
    described = view.record.get("files") or {}
    present = {p.name: p for p in sorted(view.folder.iterdir()) if p.is_file() and not p.name.startswith(".")}
    rows = []
    for name in sorted(set(present) | set(described) | {REPORT_NAME}):
        what = described.get(name, "this report" if name == REPORT_NAME else "")
        if name == REPORT_NAME:
            size = "—"
        elif name in present:
            size = size_text(present[name].stat().st_size)
        else:
            size = ("missing", "fail")
        rows.append([f"<code>{escape(name)}</code>", size, escape(what)])
    return section("Files in the record", table(["file", "size", "what"], rows, numeric=(1,)), "files")


def convergence_section(view: RecordView) -> str:
    """The optimizers' convergence plot."""
    return section(
        "Optimizer convergence",
        figure(
            view,
            plot_convergence,
            "optimizer convergence",
            "Left: best cost of the trajectory and skeleton co-optimization (the chosen candidate) against "
            "objective evaluations. Right: compliance and volume fraction per optimality-criteria iteration.",
        ),
        "convergence",
    )
