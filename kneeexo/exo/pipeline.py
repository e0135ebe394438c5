"""One call per pipeline step: track a simulated gait (``kneeexo exo-track``, rule exo_track) and
collect the per-scenario metrics into the summary table (rule exo_summary)."""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from kneeexo.exo.config import load_exo_config
from kneeexo.exo.gait_input import ExoInputError, UntrackableGaitError, load_simulation_gait
from kneeexo.exo.output import (
    summary_rows,
    write_summary_csv,
    write_tracking,
    write_untracked,
)
from kneeexo.exo.tracking import track_sets
from kneeexo.io import write_text_atomic

__all__ = ["exo_summary", "exo_track", "exo_track_step"]

DEFAULT_CONFIG = Path("config") / "exo.yaml"


def _parent(path: str | os.PathLike[str]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    return path


def exo_track(
    simulation: str | os.PathLike[str],
    config: str | os.PathLike[str] = DEFAULT_CONFIG,
    *,
    scenario: str | None = None,
    out: str | os.PathLike[str] | None = None,
    json_out: str | os.PathLike[str] | None = None,
    figure_stem: str | os.PathLike[str] | None = None,
    command: list[str] | None = None,
) -> list[dict[str, Any]]:
    """Track the mean steady stride of ``simulation`` with every impedance set of ``config``.

    Returns the metrics per set (JSON-ready dicts, config order). Optionally writes the
    tracking HDF5 (``out``), the metrics as JSON (``json_out``) and the Fig. 12 figure
    (``figure_stem`` + .png/.svg). ``scenario`` (recorded in the HDF5) defaults to the source's
    ``scenario`` attribute, else the file name. Raises ``ExoInputError`` / ``ExoConfigError``
    (one-line messages naming the file) for an unusable gait or config.
    """
    cfg = load_exo_config(config)
    desired, source = load_simulation_gait(simulation)
    if scenario is None:
        scenario = str(source.get("scenario") or Path(simulation).stem)
    results = track_sets(desired, cfg)
    metrics = [dict(r.metrics) for r in results]
    if out is not None:
        write_tracking(_parent(out), scenario, results, desired, cfg, source=source,
                       command=command)
    if json_out is not None:
        write_text_atomic(_parent(json_out), json.dumps(metrics, indent=1, allow_nan=False))
    if figure_stem is not None:
        from kneeexo.exo.figures import plot_knee_tracking  # matplotlib only when asked

        plot_knee_tracking(results, _parent(figure_stem))
    return metrics


def exo_track_step(
    simulation: str | os.PathLike[str],
    config: str | os.PathLike[str],
    *,
    scenario: str,
    out: str | os.PathLike[str],
    json_out: str | os.PathLike[str],
    figure_stem: str | os.PathLike[str],
    command: list[str] | None = None,
) -> list[dict[str, Any]]:
    """The pipeline's exo step: ``exo_track`` with every output, or, for a gait that fell or
    has no steady stride, the same files marking the scenario as not tracked (the reason in
    the HDF5 attributes, the metrics JSON, the summary table and the figure), so that the
    study goes on and shows the fallen scenario as such. Other errors propagate."""
    try:
        return exo_track(simulation, config, scenario=scenario, out=out, json_out=json_out,
                         figure_stem=figure_stem, command=command)
    except UntrackableGaitError as exc:
        reason = str(exc)
    cfg = load_exo_config(config)
    write_untracked(_parent(out), scenario, reason, str(simulation), cfg, command=command)
    metrics = [{"tracked": False, "reason": reason}]
    write_text_atomic(_parent(json_out), json.dumps(metrics, indent=1, allow_nan=False))
    from kneeexo.exo.figures import plot_untracked

    plot_untracked(scenario, reason, _parent(figure_stem))
    return metrics


def exo_summary(
    metrics_json: Mapping[str, str | os.PathLike[str]], out: str | os.PathLike[str]
) -> list[dict[str, Any]]:
    """Write the summary CSV of ``{scenario: metrics JSON of exo_track}``; returns its rows."""
    loaded = {}
    for name, path in metrics_json.items():
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        if not isinstance(data, list) or not all(isinstance(m, dict) for m in data):
            raise ExoInputError(f"{path}: expected a JSON list of metric objects (exo_track)")
        loaded[name] = data
    rows = summary_rows(loaded)
    write_summary_csv(_parent(out), rows)
    return rows
