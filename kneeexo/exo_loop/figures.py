"""Knee angle per muscle: normal, impaired, and impaired with each assistance setting."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

__all__ = ["pareto", "plot_muscle", "plot_tradeoff"]


def plot_muscle(muscle: str, normal: Mapping[str, Any],
                scenarios: Mapping[str, Mapping[str, Mapping[str, Any]]],
                settings: Sequence[str], stem: str | Path) -> list[Path]:
    """One panel per impaired scenario of ``muscle`` (``scenarios[name]["none"]`` its
    unassisted gait summary, ``[setting]`` each assisted one): mean knee flexion over the
    gait cycle; writes ``stem.png`` and ``stem.svg``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from kneeexo.analysis.figures import save_figure

    names = list(scenarios)
    ncol = min(3, max(1, len(names)))
    nrow = (len(names) + ncol - 1) // ncol
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False,
                             sharey=True)
    # tab10 without its red, which is the unassisted gait's
    colours = [c for i, c in enumerate(plt.get_cmap("tab10").colors) if i != 3]
    for ax, name in zip(axes.flat, names, strict=False):
        runs = scenarios[name]
        ax.plot(normal["gait_cycle_pct"], normal["knee_flexion_deg"], color="k", lw=2,
                label="normal")
        base = runs.get("none", {})
        if base.get("knee_flexion_deg"):
            ax.plot(base["gait_cycle_pct"], base["knee_flexion_deg"], color="tab:red", lw=2,
                    ls="--", label="impaired")
        for i, s in enumerate(settings):
            run = runs.get(s, {})
            if run.get("knee_flexion_deg"):
                ax.plot(run["gait_cycle_pct"], run["knee_flexion_deg"], lw=1.2,
                        color=colours[(i + 1) % len(colours)], label=f"impaired + {s}")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("gait cycle [%]")
        ax.set_xlim(0, 100)
    for ax in axes[:, 0]:
        ax.set_ylabel("knee flexion [deg]")
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    axes.flat[0].legend(fontsize=7, loc="upper left")
    fig.suptitle(f"{muscle}: knee angle, device in the walker", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, stem)


def pareto(points: Sequence[tuple[float, float]]) -> list[int]:
    """Indices of the points no other point beats in both coordinates (lower is better)."""
    out = []
    for i, (a, b) in enumerate(points):
        if not any((c <= a and d <= b) and (c < a or d < b) for j, (c, d) in enumerate(points)
                   if j != i):
            out.append(i)
    return out


def plot_tradeoff(muscle: str, rows: Sequence[Mapping[str, Any]], stem: str | Path
                  ) -> list[Path]:
    """Per impaired scenario of ``muscle`` (prescription rows): knee RMSE to the normal gait
    against the RMS interaction torque of every setting whose walker walked, the unassisted
    scenario at zero torque, the non-dominated settings joined and the best one ringed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from kneeexo.analysis.figures import save_figure

    names = list(dict.fromkeys(r["scenario"] for r in rows if r.get("muscle") == muscle))
    ncol = min(3, max(1, len(names)))
    nrow = max(1, (len(names) + ncol - 1) // ncol)
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.4 * nrow), squeeze=False)
    for ax, name in zip(axes.flat, names, strict=False):
        mine = [r for r in rows if r["scenario"] == name and r["walked"]
                and r.get("knee_rmse_deg") is not None]
        pts = [(float(r["rms_torque_Nm"] or 0.0), float(r["knee_rmse_deg"])) for r in mine]
        for r, (x, y) in zip(mine, pts, strict=True):
            ax.scatter(x, y, color="tab:red" if r["setting"] == "none" else "tab:blue", s=18)
            ax.annotate(r["setting"], (x, y), fontsize=6, xytext=(3, 2),
                        textcoords="offset points")
            if r.get("best"):
                ax.scatter(x, y, s=120, facecolors="none", edgecolors="k")
        front = sorted(pareto(pts), key=lambda i: pts[i][0])
        if len(front) > 1:
            ax.plot([pts[i][0] for i in front], [pts[i][1] for i in front], "k--", lw=0.8)
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("RMS interaction torque [N m]")
        ax.set_ylabel("knee RMSE to normal [deg]")
    for ax in list(axes.flat)[len(names):]:
        ax.set_visible(False)
    fig.suptitle(f"{muscle}: knee RMSE against interaction torque", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, stem)
