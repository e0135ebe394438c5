"""Figure like the paper's Fig. 12: knee angle and knee torque tracking for the impedance sets,
and the figure of the rehabilitation stages.

One gait cycle (default: the last simulated one) against the desired trajectory, with the
disturbance window shaded; a third panel magnifies the knee deviation, which is a fraction of a
degree for these stiff settings. The stage figure shows each stage's own target (the blend of
the patient's and the normal gait) with the knee it got. Written as PNG and SVG, each atomically
(``kneeexo.analysis.figures.save_figure``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from kneeexo.analysis.figures import save_figure  # noqa: E402
from kneeexo.exo.types import Stage, TrackingResult  # noqa: E402


def plot_knee_tracking(
    results: Sequence[TrackingResult], out_stem: str | Path, cycle: int = -1
) -> list[Path]:
    """Write ``<out_stem>.png`` and ``.svg``; returns the two paths."""
    if not results:
        raise ValueError("plot_knee_tracking needs at least one TrackingResult")
    ref = results[0]
    c = cycle % ref.n_cycles
    n = ref.steps_per_cycle
    rows = slice(c * n, (c + 1) * n + 1)
    pct = np.linspace(0.0, 100.0, n + 1)
    i0, i1 = ref.window_steps

    fig, axes = plt.subplots(3, 1, figsize=(7.0, 8.0), sharex=True,
                             gridspec_kw={"height_ratios": [3, 3, 2]})
    axes[0].plot(pct, np.rad2deg(ref.q_d[rows, 1]), "k--", lw=1.5, label="desired")
    axes[1].plot(pct, ref.tau_desired[rows, 1], "k--", lw=1.5,
                 label=f"desired ({ref.torque_reference.replace('_', ' ')})")
    if ref.torque_reference != "inverse_dynamics":
        axes[1].plot(pct, ref.tau_inverse_dynamics[rows, 1], ":", color="0.4", lw=1.2,
                     label="exo inverse dynamics along q_d")
    for r in results:
        label = f"B_d = {r.B_d:g} N·m·s/rad, K_d = {r.K_d:g} N·m/rad"
        axes[0].plot(pct, np.rad2deg(r.q[rows, 1]), lw=1.0, label=label)
        axes[1].plot(pct, r.tau_cmd[rows, 1], lw=1.0, label=label)
        axes[2].plot(pct, np.rad2deg(r.q[rows, 1] - r.q_d[rows, 1]), lw=1.0, label=label)
    for ax in axes:
        if i1 > i0:
            ax.axvspan(100.0 * i0 / n, 100.0 * i1 / n, color="tab:red", alpha=0.15, lw=0)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("knee flexion [deg]")
    axes[1].set_ylabel("knee torque, flexion + [N·m]")
    axes[2].set_ylabel("knee deviation q - q_d [deg]")
    axes[2].set_xlabel(f"gait cycle [%] (cycle {c + 1} of {ref.n_cycles}; shaded: disturbance)")
    axes[0].legend(fontsize=7, loc="upper left")
    axes[1].legend(fontsize=7, loc="lower right")
    axes[2].set_xlim(0.0, 100.0)
    fig.tight_layout()
    return save_figure(fig, out_stem)


def _last_cycle(r: TrackingResult, cycle: int) -> tuple[slice, np.ndarray]:
    c = cycle % r.n_cycles
    n = r.steps_per_cycle
    return slice(c * n, (c + 1) * n + 1), np.linspace(0.0, 100.0, n + 1)


def plot_stages(
    runs: Sequence[tuple[Stage, TrackingResult]], out_stem: str | Path, scenario: str = "",
    cycle: int = -1,
) -> list[Path]:
    """Write ``<out_stem>.png`` and ``.svg`` of the stage runs (``run_schedule``): per stage its
    target and actual knee angle, the knee deviation and the commanded knee torque over one
    cycle (default: the last), the disturbance window shaded."""
    if not runs:
        raise ValueError("plot_stages needs at least one stage run")
    fig, axes = plt.subplots(3, 1, figsize=(7.0, 8.0), sharex=True,
                             gridspec_kw={"height_ratios": [3, 2, 3]})
    for k, (stage, r) in enumerate(runs):
        rows, pct = _last_cycle(r, cycle)
        color = f"C{k}"
        label = (f"{stage.name}: blend {stage.blend:g}, B_d = {r.B_d:g} N·m·s/rad, "
                 f"K_d = {r.K_d:g} N·m/rad")
        axes[0].plot(pct, np.rad2deg(r.q_d[rows, 1]), "--", color=color, lw=1.2)
        axes[0].plot(pct, np.rad2deg(r.q[rows, 1]), color=color, lw=1.0, label=label)
        axes[1].plot(pct, np.rad2deg(r.q[rows, 1] - r.q_d[rows, 1]), color=color, lw=1.0)
        axes[2].plot(pct, r.tau_cmd[rows, 1], color=color, lw=1.0)
    i0, i1 = runs[0][1].window_steps
    n = runs[0][1].steps_per_cycle
    for ax in axes:
        if i1 > i0:
            ax.axvspan(100.0 * i0 / n, 100.0 * i1 / n, color="tab:red", alpha=0.15, lw=0)
        ax.grid(alpha=0.3)
    title = f"{scenario}: " if scenario else ""
    axes[0].set_title(f"{title}rehabilitation stages (dashed: the stage's target)", fontsize=9)
    axes[0].set_ylabel("knee flexion [deg]")
    axes[1].set_ylabel("knee deviation q - q_d [deg]")
    axes[2].set_ylabel("knee torque commanded,\nflexion + [N·m]")
    axes[2].set_xlabel("gait cycle of each stage's target [%] (last cycle; shaded: disturbance)")
    axes[0].legend(fontsize=7, loc="upper left")
    axes[2].set_xlim(0.0, 100.0)
    fig.tight_layout()
    return save_figure(fig, out_stem)


def plot_untracked(scenario: str, reason: str, out_stem: str | Path) -> list[Path]:
    """The figure slot of a scenario whose gait could not be tracked: the reason, stated."""
    import textwrap

    fig, ax = plt.subplots(figsize=(7.0, 2.5))
    ax.axis("off")
    ax.text(0.5, 0.5, f"{scenario}: not tracked\n" + textwrap.fill(reason, 80), ha="center",
            va="center", fontsize=9, transform=ax.transAxes)
    return save_figure(fig, out_stem)
