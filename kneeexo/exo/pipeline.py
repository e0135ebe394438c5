"""One call per pipeline step: track a simulated gait (``kneeexo exo-track``, rule exo_track),
run the rehabilitation stages of an impaired gait toward the normal one (rule exo_stages), and
collect the per-scenario metrics into the summary tables (rules exo_summary, exo_stages_summary).

Each step runs the tracking (``kneeexo.exo.tracking``, pure), then the metrics
(``kneeexo.exo.metrics``), then writes the files (``kneeexo.exo.output``, figures)."""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

from kneeexo.exo.config import load_exo_config
from kneeexo.exo.desired import DesiredGait
from kneeexo.exo.gait_input import ExoInputError, UntrackableGaitError, load_simulation_gait
from kneeexo.exo.metrics import set_metrics, stage_metrics
from kneeexo.exo.output import (
    STAGE_SUMMARY_COLUMNS,
    SUMMARY_COLUMNS,
    summary_rows,
    write_summary_csv,
    write_tracking,
    write_untracked,
)
from kneeexo.exo.schedule import run_schedule
from kneeexo.exo.tracking import track_sets
from kneeexo.exo.types import ExoConfig
from kneeexo.io import write_text_atomic

__all__ = ["exo_stages", "exo_stages_step", "exo_stages_summary", "exo_summary", "exo_track",
           "exo_track_step", "track_default_sets"]

DEFAULT_CONFIG = Path("config") / "exo.yaml"
NORMAL_GAIT_GROUP = "normal_gait"  # the stage files' record of the normal cycle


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
    metrics = set_metrics(results, cfg.tracking.recovery_fraction)
    if out is not None:
        write_tracking(_parent(out), scenario, results, desired, cfg, metrics=metrics,
                       source=source, command=command)
    _write_json(json_out, metrics)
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
    return _or_untracked(
        lambda: exo_track(simulation, config, scenario=scenario, out=out, json_out=json_out,
                          figure_stem=figure_stem, command=command),
        simulation, config, scenario=scenario, out=out, json_out=json_out,
        figure_stem=figure_stem, command=command)


def exo_stages(
    patient_simulation: str | os.PathLike[str],
    normal_simulation: str | os.PathLike[str],
    config: str | os.PathLike[str] = DEFAULT_CONFIG,
    *,
    scenario: str | None = None,
    out: str | os.PathLike[str] | None = None,
    json_out: str | os.PathLike[str] | None = None,
    figure_stem: str | os.PathLike[str] | None = None,
    command: list[str] | None = None,
) -> list[dict[str, Any]]:
    """Run the rehabilitation stages of ``config`` (``kneeexo.exo.schedule``) on a patient's
    predicted gait: each stage's impedance tracks the blend of the patient's mean steady stride
    and the normal gait's (``normal_simulation``, the normal scenario's predicted gait).

    Returns the metrics per stage (``stage``, ``blend``, then those of ``exo_track``). Writes
    the stage HDF5 (``out``, layout in kneeexo.exo.output), the metrics JSON (``json_out``)
    and the stage figure (``figure_stem`` + .png/.svg) when asked. Raises ``ExoInputError``
    (``UntrackableGaitError`` if either gait fell or has no steady stride) / ``ExoConfigError``.
    """
    cfg = load_exo_config(config)
    patient, source = load_simulation_gait(patient_simulation)
    normal, normal_source = load_simulation_gait(normal_simulation)
    if scenario is None:
        scenario = str(source.get("scenario") or Path(patient_simulation).stem)
    runs = run_schedule(patient, normal, cfg)
    metrics = stage_metrics(runs, cfg.tracking.recovery_fraction)
    if out is not None:
        write_tracking(_parent(out), scenario, [r for _, r in runs], patient, cfg,
                       metrics=metrics, source=source, command=command,
                       targets={NORMAL_GAIT_GROUP: (normal, normal_source)},
                       extra_attrs=_stage_attrs(cfg, normal_simulation))
    _write_json(json_out, metrics)
    if figure_stem is not None:
        from kneeexo.exo.figures import plot_stages  # matplotlib only when asked

        plot_stages(runs, _parent(figure_stem), scenario)
    return metrics


def exo_stages_step(
    patient_simulation: str | os.PathLike[str],
    normal_simulation: str | os.PathLike[str],
    config: str | os.PathLike[str],
    *,
    scenario: str,
    out: str | os.PathLike[str],
    json_out: str | os.PathLike[str],
    figure_stem: str | os.PathLike[str],
    command: list[str] | None = None,
) -> list[dict[str, Any]]:
    """The pipeline's stage step: ``exo_stages`` with every output, or, when the patient's or
    the normal gait fell or has no steady stride, the same files marking the scenario as not
    tracked (as ``exo_track_step`` does). Other errors propagate."""
    return _or_untracked(
        lambda: exo_stages(patient_simulation, normal_simulation, config, scenario=scenario,
                           out=out, json_out=json_out, figure_stem=figure_stem,
                           command=command),
        patient_simulation, config, scenario=scenario, out=out, json_out=json_out,
        figure_stem=figure_stem, command=command,
        extra_attrs={"normal_simulation": str(normal_simulation)})


def track_default_sets(desired: DesiredGait, cfg: ExoConfig) -> list[dict[str, Any]]:
    """JSON-ready metrics per impedance set of the config (keys: B_d, K_d, knee_rmse_deg, ...
    see kneeexo/exo/metrics.py): the tracking runs, then their metrics."""
    return set_metrics(track_sets(desired, cfg), cfg.tracking.recovery_fraction)


def _stage_attrs(cfg: ExoConfig, normal_simulation: str | os.PathLike[str]) -> dict[str, Any]:
    return {"stages": [s.name for s in cfg.stages], "normal_simulation": str(normal_simulation)}


def _write_json(path: str | os.PathLike[str] | None, metrics: list[dict[str, Any]]) -> None:
    if path is not None:
        write_text_atomic(_parent(path), json.dumps(metrics, indent=1, allow_nan=False))


def _or_untracked(
    step: Callable[[], list[dict[str, Any]]],
    simulation: str | os.PathLike[str],
    config: str | os.PathLike[str],
    *,
    scenario: str,
    out: str | os.PathLike[str],
    json_out: str | os.PathLike[str],
    figure_stem: str | os.PathLike[str],
    command: list[str] | None,
    extra_attrs: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """``step()``, or for an untrackable gait the files that mark the scenario as not tracked:
    a tracking file without runs, ``[{"tracked": False, "reason": ...}]`` as the metrics and a
    figure that states the reason, so that the study goes on and shows it as such."""
    try:
        return step()
    except UntrackableGaitError as exc:
        reason = str(exc)
    cfg = load_exo_config(config)
    write_untracked(_parent(out), scenario, reason, str(simulation), cfg, command=command,
                    extra_attrs=extra_attrs)
    metrics = [{"tracked": False, "reason": reason}]
    _write_json(json_out, metrics)
    from kneeexo.exo.figures import plot_untracked

    plot_untracked(scenario, reason, _parent(figure_stem))
    return metrics


def exo_summary(
    metrics_json: Mapping[str, str | os.PathLike[str]],
    out: str | os.PathLike[str],
    columns: Sequence[str] = SUMMARY_COLUMNS,
) -> list[dict[str, Any]]:
    """Write the summary CSV of ``{scenario: metrics JSON of exo_track}`` (leading
    ``columns``); returns its rows."""
    loaded = {}
    for name, path in metrics_json.items():
        data = json.loads(Path(path).read_text(encoding="utf-8"))
        if not isinstance(data, list) or not all(isinstance(m, dict) for m in data):
            raise ExoInputError(f"{path}: expected a JSON list of metric objects (exo_track)")
        loaded[name] = data
    rows = summary_rows(loaded)
    write_summary_csv(_parent(out), rows, columns)
    return rows


def exo_stages_summary(
    metrics_json: Mapping[str, str | os.PathLike[str]], out: str | os.PathLike[str]
) -> list[dict[str, Any]]:
    """Write the stage table of ``{scenario: metrics JSON of exo_stages}``; returns its rows."""
    return exo_summary(metrics_json, out, STAGE_SUMMARY_COLUMNS)
