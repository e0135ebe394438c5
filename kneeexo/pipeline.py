"""The pipeline's steps: the body of every Snakemake job, callable without Snakemake.

Each step takes a resolved config (``kneeexo.config.validate_config`` and
``kneeexo.project.resolve_config_paths``) and the job's files, writes its outputs atomically
and returns what it produced. The rules in ``workflow/rules/`` call one step each inside
``job_log``; the exoskeleton's steps are in ``kneeexo.exo.pipeline``.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import logging
import sys
import traceback
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from kneeexo.config import ConfigError

__all__ = ["gait_summary_step", "job_log", "logged", "normal_gait_figure_step", "optimize_step",
           "prediction_step", "record_step", "scenario_summary_step", "sensitivity_step",
           "simulate_to_file", "with_workers"]


@contextlib.contextmanager
def job_log(path: str | Path) -> Iterator[None]:
    """Send a job's stderr (warnings, and the traceback if it fails) to its log file,
    appended: a job resumed after an interruption keeps the progress lines of its first
    attempt, after a line marking the new one."""
    with open(path, "a") as stream, contextlib.redirect_stderr(stream):
        now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        print(f"=== job started {now}", file=stream, flush=True)
        try:
            yield
        except BaseException:
            traceback.print_exc()
            raise


def logged(log: str | Path, step: Any, *args: Any, **kwargs: Any) -> Any:
    """``step(*args, **kwargs)`` inside ``job_log(log)``: a rule's whole run directive."""
    with job_log(log):
        return step(*args, **kwargs)


def with_workers(cfg: Mapping[str, Any], threads: int) -> dict[str, Any]:
    """The config with as many optimization workers as the job has threads."""
    out = dict(cfg)
    out["optimization"] = {**cfg["optimization"], "workers": max(1, int(threads))}
    return out


def simulate_to_file(
    config: Mapping[str, Any],
    out: str | Path,
    *,
    model_file: str | Path | None = None,
    duration_s: float | None = None,
    excitation: float = 0.0,
    command: list[str] | None = None,
    source: str = "config",
) -> Any:
    """Run one open-loop simulation (constant ``excitation`` on every muscle) and write it.

    The model file and duration default to the config's ``model.file`` and
    ``simulation.duration_s``. Returns the ``SimResult``.
    """
    # Imported here so that `kneeexo config-check` and `--help` do not load numba.
    from kneeexo.control.arrays import constant
    from kneeexo.model.spec import load_model
    from kneeexo.sim.output import write_simulation
    from kneeexo.sim.run import simulate

    cfg = dict(config)
    sim = cfg["simulation"]
    if sim["step_hz"] % sim["record_hz"] != 0:
        raise ConfigError(
            f"{source}: simulation.record_hz: {sim['record_hz']} does not divide step_hz "
            f"{sim['step_hz']}; accepted: a divisor of step_hz"
        )
    model = load_model(model_file if model_file is not None else cfg["model"]["file"])
    duration = float(sim["duration_s"] if duration_s is None else duration_s)
    result = simulate(model, constant(model.nmus, float(excitation)), duration_s=duration,
                      step_hz=sim["step_hz"], record_hz=sim["record_hz"],
                      fall_height_fraction=sim["fall_height_fraction"])
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_simulation(out, model, result, cfg, cfg.get("seed"), command)
    return result


def optimize_step(cfg: Mapping[str, Any], scenario: str, speed: str, init: str | Path,
                  run_dir: str | Path, sim: str | Path, par: str | Path, *, threads: int = 1,
                  muscle_changes: dict | None = None, start: int = 1,
                  command: list[str] | None = None) -> dict[str, Any]:
    """One optimization of the study: resumable CMA-ES in ``run_dir`` with the job's threads
    as workers, progress lines to stderr; publishes the result file and the best parameters
    (kneeexo.optim.run.optimize_scenario). At self-selected speed it is start ``start`` of
    a scenario of the study (kneeexo.starts: its seed, initial step size and origin, recorded
    in the file); the normal gait at a prescribed speed is one run with the config's seed and
    step size."""
    from kneeexo.optim.run import optimize_scenario

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s",
                        force=True)
    if speed != "self":
        return optimize_scenario(with_workers(cfg, threads), scenario, speed, init, run_dir,
                                 sim, par, command=command,
                                 muscle_changes=muscle_changes or None, seed=int(cfg["seed"]))
    plan = _start_plan(cfg, scenario, int(start))
    logging.getLogger("kneeexo.optim").info("%s %s", scenario, plan.describe())
    return optimize_scenario(with_workers(cfg, threads), scenario, speed, init, run_dir, sim,
                             par, command=command, muscle_changes=muscle_changes or None,
                             seed=plan.seed, start={"number": plan.number,
                                                    "origin": plan.origin,
                                                    "sigma0": plan.sigma0})


def _start_plan(cfg: Mapping[str, Any], scenario: str, start: int) -> Any:
    """Start ``start`` of ``scenario`` (kneeexo.starts.scenario_starts)."""
    from kneeexo.starts import scenario_starts
    from kneeexo.study import study_scenarios

    scenarios = {s.name: s for s in study_scenarios(cfg)}
    if scenario not in scenarios:
        raise ValueError(f"{scenario}: not a scenario of the study; accepted: "
                         f"{', '.join(scenarios)}")
    plans = scenario_starts(cfg, scenarios[scenario])
    if not 1 <= start <= len(plans):
        raise ValueError(f"{scenario}: start {start}; accepted: 1..{len(plans)} "
                         "(config scenarios.starts, for the normal gait "
                         "scenarios.normal_starts)")
    return plans[start - 1]


def prediction_step(scenario: str, sims: Sequence[str | Path], pars: Sequence[str | Path],
                    sim: str | Path, par: str | Path, record: str | Path) -> dict[str, Any]:
    """The scenario's prediction among its starts, published under the scenario's names
    (kneeexo.starts.publish_prediction)."""
    from kneeexo.starts import publish_prediction

    out = publish_prediction(scenario, list(sims), list(pars), sim, par, record)
    print(f"{scenario}: prediction start {out['prediction']} (published start "
          f"{out['published']}); {out['note'] or 'walked the full duration'}",
          file=sys.stderr)
    return out


def gait_summary_step(sim: str | Path, out: str | Path) -> dict[str, Any]:
    """The gait summary of a result file as JSON (kneeexo.analysis.gait.gait_summary)."""
    from kneeexo.analysis.gait import gait_summary
    from kneeexo.io.atomic import write_text_atomic

    summary = gait_summary(sim)
    write_text_atomic(out, json.dumps(summary, indent=1, allow_nan=False))
    return summary


def normal_gait_figure_step(sims: Mapping[str, str | Path], png: str | Path,
                            validation: str | Path) -> dict[str, Any]:
    """Fig. 7 (the normal gait at each speed condition over the normative bands) and the
    comparison with normative data per speed condition as JSON."""
    from kneeexo.analysis.figures import plot_gait_vs_normative
    from kneeexo.analysis.gait import gait_summary
    from kneeexo.analysis.validation import compare_with_normative
    from kneeexo.io.atomic import write_text_atomic

    summaries = {tag: gait_summary(path) for tag, path in sims.items()}
    plot_gait_vs_normative(summaries, str(Path(png).with_suffix("")))
    table = {tag: compare_with_normative(s, speed_group=None) for tag, s in summaries.items()}
    write_text_atomic(validation, json.dumps(table, indent=1, allow_nan=False))
    return table


def record_step(kind: str, inputs: Sequence[str | Path], rrd: str | Path,
                names: Sequence[str] | None = None) -> dict[str, Any]:
    """One Rerun recording (kneeexo.recording) from the job's HDF5 inputs: ``scenario``,
    ``exo`` and ``assisted`` (a walker wearing the exoskeleton) record their one input;
    ``compare`` records the normal gait (first input) against the others, labelled by
    ``names``."""
    from kneeexo import recording

    if kind == "scenario":
        return recording.record_scenario(inputs[0], rrd)
    if kind == "exo":
        return recording.record_exo(inputs[0], rrd)
    if kind == "assisted":
        return recording.record_assisted(inputs[0], rrd)
    if kind == "compare":
        return recording.record_comparison(inputs[0], dict(zip(names or [], inputs[1:],
                                                               strict=True)), rrd)
    raise ValueError(f"recording kind {kind!r}; accepted: scenario, exo, assisted, compare")


def scenario_summary_step(cfg: Mapping[str, Any], results_dir: str | Path, csv: str | Path,
                          md: str | Path, source: str = "config") -> list[dict[str, Any]]:
    """The scenario table (kneeexo.study.scenario_table) as CSV and Markdown."""
    from kneeexo.study import scenario_table, write_scenario_table

    rows = scenario_table(cfg, results_dir, source)
    write_scenario_table(rows, csv, md)
    return rows


def sensitivity_step(cfg: Mapping[str, Any], results_dir: str | Path, out_dir: str | Path,
                     source: str = "config") -> dict[str, Any]:
    """Table 2 and the study figures from the scenario HDF5 files (kneeexo.study)."""
    from kneeexo.study import build_table

    return build_table(cfg, results_dir, out_dir, source=source)
