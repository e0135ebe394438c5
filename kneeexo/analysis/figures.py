"""Figure like the paper's Fig. 7: simulated hip, knee and ankle angles over the gait cycle
against the Schwartz 2008 normative mean +- 1 SD.

Each summary is drawn over the band of its speed group: the group nearest to its walking
speed (``validation.speed_group_for``), or one shared group when ``speed_group`` is given
(e.g. ``"free"``). A group's band is drawn once however many summaries use it. Written as PNG
and SVG, each atomically through ``kneeexo.io.atomic_path``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from kneeexo.analysis.validation import MODEL_LEG_LENGTH_M, speed_group_for  # noqa: E402
from kneeexo.data import SPEED_GROUPS, normative_gait  # noqa: E402
from kneeexo.io import atomic_path  # noqa: E402

__all__ = ["PANELS", "plot_gait_vs_normative"]

# summary key, panel title (sign convention in the axis label)
PANELS = (
    ("hip_flexion_deg", "Hip", "flexion (+) [deg]"),
    ("knee_flexion_deg", "Knee", "flexion (+) [deg]"),
    ("ankle_dorsiflexion_deg", "Ankle", "dorsiflexion (+) [deg]"),
)
# One light colour per speed group, so that several bands stay distinguishable.
_BAND_COLOURS = dict(zip(SPEED_GROUPS, ("#c6dbef", "#c7e9c0", "#d9d9d9", "#fdd0a2", "#dadaeb"),
                         strict=True))


def _group_of(summary: Mapping[str, Any], speed_group: str | None, leg_length_m: float) -> str:
    if speed_group is not None:
        return speed_group
    speed = summary.get("speed_m_per_s")
    # A run without a measurable speed is shown against the self-selected (free) band.
    return "free" if speed is None else speed_group_for(float(speed), leg_length_m)


def plot_gait_vs_normative(
    summaries: Mapping[str, Mapping[str, Any]],
    out_stem: str | os.PathLike[str],
    speed_group: str | None = None,
    leg_length_m: float = MODEL_LEG_LENGTH_M,
) -> list[Path]:
    """Write ``<out_stem>.png`` and ``<out_stem>.svg``; returns the two paths.

    ``summaries`` maps a legend label to a ``gait_summary`` dict. A summary without steady
    strides has no curve; its label is kept in the legend, marked "no steady strides".
    """
    if not summaries:
        raise ValueError("plot_gait_vs_normative needs at least one summary")
    if speed_group is not None and speed_group not in SPEED_GROUPS:
        raise ValueError(f"speed_group must be one of {SPEED_GROUPS}; got {speed_group!r}")
    groups = {label: _group_of(s, speed_group, leg_length_m) for label, s in summaries.items()}
    bands = [g for g in SPEED_GROUPS if g in groups.values()]

    fig, axes = plt.subplots(1, 3, figsize=(12.0, 3.8), sharex=True)
    for ax, (key, joint, ylabel) in zip(axes, PANELS, strict=True):
        for group in bands:
            ref = normative_gait(group)
            pct = ref["gait_cycle_pct"]
            mean, sd = ref[f"{key}_mean"], ref[f"{key}_sd"]
            ax.fill_between(pct, mean - sd, mean + sd, color=_BAND_COLOURS[group], alpha=0.7,
                            lw=0, label=f"Schwartz 2008 {group.replace('_', ' ')} (mean ± 1 SD)")
            ax.plot(pct, mean, color="0.45", lw=0.8, ls="--")
        for i, (label, summary) in enumerate(summaries.items()):
            curve = summary.get(key)
            colour = f"C{i % 10}"
            if curve is not None and len(curve):
                n = summary.get("strides", 0)
                ax.plot(summary["gait_cycle_pct"], curve, color=colour, lw=1.8,
                        label=f"{label} ({n} strides, vs {groups[label].replace('_', ' ')})")
            else:
                ax.plot([], [], color=colour, lw=1.8, label=f"{label} (no steady strides)")
        ax.set_title(joint)
        ax.set_xlabel("gait cycle [%]")
        ax.set_ylabel(ylabel)
        ax.set_xlim(0.0, 100.0)
        ax.axhline(0.0, color="0.7", lw=0.6)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(3, len(labels)), fontsize=8,
               frameon=False)
    fig.tight_layout(rect=(0.0, 0.06 + 0.04 * ((len(labels) - 1) // 3), 1.0, 1.0))

    return save_figure(fig, out_stem)


def save_figure(fig: plt.Figure, out_stem: str | os.PathLike[str]) -> list[Path]:
    """Write ``out_stem.png`` and ``out_stem.svg`` (text kept as text, so the SVG stays
    editable), each atomically; closes ``fig``; returns the two paths."""
    stem = Path(out_stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    written = []
    try:
        for fmt in ("png", "svg"):
            target = stem.with_name(f"{stem.name}.{fmt}")
            with atomic_path(target) as tmp, plt.rc_context({"svg.fonttype": "none"}):
                # The temporary name ends in .tmp, so the format must be explicit.
                fig.savefig(tmp, format=fmt, dpi=150)
            written.append(target)
    finally:
        plt.close(fig)
    return written
