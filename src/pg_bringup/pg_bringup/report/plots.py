"""The report's 2D plots (PNG bytes): optimizer convergence and the joint trajectories with their phases."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from pg_bringup.report.load import MissingPartError, RecordView
from pg_bringup.report.raster import plt, png
from pg_core.robot import default_robot


def _series(rows: Iterable, width: int) -> np.ndarray:
    """History rows → float array (k, width); JSON nulls (non-finite values) become NaN."""
    out = [[np.nan if v is None else float(v) for v in row[:width]] for row in rows if len(row) >= width]
    return np.array(out, dtype=float).reshape(-1, width)


def _log_or_linear(ax, values: np.ndarray, axis: str = "y") -> None:
    finite = values[np.isfinite(values)]
    scale = "log" if finite.size and np.all(finite > 0) else "symlog"
    (ax.set_yscale if axis == "y" else ax.set_xscale)(scale)


def plot_convergence(view: RecordView) -> bytes:
    """Best cost of the trajectory optimizer against evaluations (log scale) and compliance and volume
    fraction of the topology optimization against iterations."""
    history = view.record.get("history") or {}
    traj = _series(history.get("trajectory") or [], 2)
    topo = _series(history.get("topology") or [], 3)
    panels = [p for p, rows in (("trajectory", traj), ("topology", topo)) if len(rows)]
    if not panels:
        raise MissingPartError("the record holds no optimizer history")
    fig, axes = plt.subplots(1, len(panels), figsize=(5.5 * len(panels), 3.6), squeeze=False)
    for ax, panel in zip(axes[0], panels):
        if panel == "trajectory":
            ok = np.isfinite(traj[:, 1])
            ax.step(traj[ok, 0], traj[ok, 1], where="post", color="#1f77b4", lw=1.6)
            _log_or_linear(ax, traj[ok, 1])
            ax.set_xlabel("objective evaluations")
            ax.set_ylabel("best cost")
            ax.set_title(f"Trajectory + skeleton (CRS2): best {np.nanmin(traj[:, 1]):.4g}", fontsize=10)
        else:
            ax.plot(topo[:, 0], topo[:, 1], color="#d62728", lw=1.6, marker=".", ms=4)
            _log_or_linear(ax, topo[:, 1])
            ax.set_xlabel("iteration")
            ax.set_ylabel("compliance [J]", color="#d62728")
            twin = ax.twinx()
            twin.plot(topo[:, 0], topo[:, 2], color="#2ca02c", lw=1.4, ls="--")
            twin.set_ylabel("volume fraction", color="#2ca02c")
            twin.set_ylim(0, max(1e-3, float(np.nanmax(topo[:, 2])) * 1.15))
            ax.set_title(f"Topology (SIMP, OC): {len(topo)} iterations", fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return png(fig)


def phase_spans(t: np.ndarray, phases: Sequence[str]) -> list[tuple[str, float, float]]:
    """(name, start s, end s) of each run of equal phase names. A phase starts at the previous phase's
    last sample (the trajectory CSV gives each segment's shared first sample to the phase before)."""
    spans: list[tuple[str, float, float]] = []
    start = 0
    for k in range(1, len(phases) + 1):
        if k == len(phases) or phases[k] != phases[start]:
            spans.append((phases[start], float(t[max(start - 1, 0)]), float(t[k - 1])))
            start = k
    return spans


def _velocity_limit(view: RecordView) -> float | None:
    driver = (view.record.get("parameters") or {}).get("driver") or {}
    if "max_velocity" not in driver:
        return None
    limit = min(float(driver["max_velocity"]), float(np.min(default_robot().velocity_limit)))
    return limit * float(driver.get("speed_scaling", 1.0))


def plot_joints(view: RecordView) -> bytes:
    """Joint positions and velocities against time from trajectory.csv, phases shaded and named; dashed:
    the velocity limit used for timing."""
    if view.trajectory is None:
        raise MissingPartError(view.missing.get("trajectory", "the record holds no trajectory"))
    t, phases, q, qd = view.trajectory
    names = [n.removesuffix("_joint") for n in (view.record.get("robot") or {}).get("joint_names", [])]
    names = names if len(names) == 6 else [f"joint {j + 1}" for j in range(6)]
    fig, (ax_q, ax_v) = plt.subplots(2, 1, figsize=(11, 6.2), sharex=True)
    colors = plt.get_cmap("tab10").colors
    for j in range(6):
        ax_q.plot(t, q[:, j], color=colors[j], lw=1.4, label=names[j])
        ax_v.plot(t, qd[:, j], color=colors[j], lw=1.4)
    limit = _velocity_limit(view)
    if limit is not None:
        for sign in (-1, 1):
            ax_v.axhline(sign * limit, color="0.4", lw=0.8, ls="--")
    shades = ("#eef3fb", "#fdf3e7", "#eef8ee", "#f6eef8", "#f2f2f2")
    order = list(dict.fromkeys(phases))
    for name, a, b in phase_spans(t, phases):
        for ax in (ax_q, ax_v):
            ax.axvspan(a, b, color=shades[order.index(name) % len(shades)], zorder=0)
            ax.axvline(a, color="0.7", lw=0.6, zorder=0)
        ax_q.text((a + b) / 2, 1.01, name, transform=ax_q.get_xaxis_transform(), ha="center", va="bottom", fontsize=9)
    ax_q.set_ylabel("position [rad]")
    ax_v.set_ylabel("velocity [rad/s]")
    ax_v.set_xlabel("time [s]")
    ax_q.legend(ncol=6, fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.02), frameon=False)
    for ax in (ax_q, ax_v):
        ax.grid(True, alpha=0.3)
        ax.set_xlim(t[0], t[-1])
    fig.tight_layout(h_pad=2.2)
    return png(fig)
