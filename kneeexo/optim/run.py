"""One gait optimization from config to files: the run folder and its result file.

Run folder (`--out DIR`): `checkpoint.pkl` (+ `.prev`), `best.par` (the best parameters, with a
header naming objective, generations, seed and stop reason), `optimization.log` lines go to
the `kneeexo.optim` logger, and `result.h5`: the best gait simulated again with full
recording (kneeexo.sim.output layout) plus the groups `optimizer` (per-generation telemetry)
`parameters` (best vector, final CMA-ES mean and bounds; column names = parameter names) and
`events` (heel strikes and toe-offs of each leg [s], kneeexo.analysis.gait.gait_events), and
root attributes naming the scenario, speed condition, muscle changes, seed, objective terms,
convergence (generations, stop reason, `explore_generation`: the generation of the latest wider
restart of kneeexo.optim.cmaes, 0 when there was none; `restarts`: JSON list of the restarts of a
search that had not walked when it would have stopped; `search_sigma0`: the initial step size of
the latest (re)start, against which the plateau measures CMA-ES's contraction), whether the
best gait walked the full duration, and ``perturbation_survival``: the share of
``perturbations`` copies of the best vector, each moved by ``perturbation_step`` stds along a
random direction from the run's seed, that also walk it (kneeexo.optim.perturbation).
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from kneeexo.control.params import ParameterError, ParameterSet, read_parameters
from kneeexo.control.reflex import load_structure
from kneeexo.model.spec import load_model
from kneeexo.optim.cmaes import CmaSettings, OnGeneration, optimize
from kneeexo.optim.objective import GaitTask, objective_terms, run_gait, speed_range
from kneeexo.optim.perturbation import PERTURBATION_STEP, PERTURBATIONS, perturbation_survival
from kneeexo.optim.progress import walking_progress
from kneeexo.portable import numerics_report, run_pinned
from kneeexo.sim.output import write_simulation

log = logging.getLogger("kneeexo.optim")
TELEMETRY_UNITS = {"generation": "1", "best": "1", "best_so_far": "1", "median": "1",
                   "sigma": "1", "evals_per_s": "1/s", "fall_rate": "1", "wall_s": "s",
                   "speed_best": "m/s", "walked_best": "s"}


def make_task(cfg: dict[str, Any], speed: str | float = "self",
              init: str | Path | None = None, muscle_changes: dict | None = None) -> GaitTask:
    """The gait task of a resolved config (model, controller, parameters, speed condition)."""
    opt = cfg["optimization"]
    model = load_model(cfg["model"]["file"])
    if muscle_changes:
        model = model.with_muscle_changes(muscle_changes)
    base = [n[:-2] for n in model.muscle_names[: model.nmus // 2]]
    structure = load_structure(opt["controller"], base)
    params = read_parameters(init or opt["init"])
    check_parameter_names(params, structure.parameter_names(), model.coordinate_names,
                          init or opt["init"])
    return GaitTask(model=model, structure=structure, params=params,
                    speed_range=speed_range(speed), duration_s=float(opt["duration_s"]),
                    step_hz=int(cfg["simulation"]["step_hz"]),
                    initial_load=float(opt["initial_load"]),
                    fall_height_fraction=float(cfg["simulation"]["fall_height_fraction"]))


def check_parameter_names(params: ParameterSet, controller: list[str],
                          coordinates: list[str], source: str | Path) -> None:
    """Refuse a parameter file with missing controller parameters or unknown entries.

    Every controller parameter of the structure is required. The initial-state offsets
    ``<coordinate>.offset`` / ``<coordinate>_u.offset`` are optional (0 when absent, SCONE's
    initial_state_offset; the shipped files leave out pelvis_tx and pelvis_ty). Anything else
    is refused: an unknown name would silently become a dimension of the search that changes
    nothing (a typo of a controller parameter is reported as both missing and unknown).
    Raises ``ParameterError`` naming the file and the entries.
    """
    offsets = {f"{c}.offset" for c in coordinates} | {f"{c}_u.offset" for c in coordinates}
    missing = [n for n in controller if n not in params.names]
    known = set(controller) | offsets
    unknown = [n for n in params.names if n not in known]
    problems = []
    if missing:
        problems.append(f"missing controller parameters: {', '.join(missing)}")
    if unknown:
        problems.append(f"unknown parameters: {', '.join(unknown)} (accepted: the controller's "
                        "parameters and <coordinate>.offset / <coordinate>_u.offset of "
                        f"{', '.join(coordinates)})")
    if problems:
        raise ParameterError(f"{source}: " + "; ".join(problems))


def settings_section(impaired: bool) -> str:
    """The config section that holds an optimization's step size (``sigma0``) and budget
    (``max_generations``): ``scenarios`` for an impaired scenario, else ``optimization``."""
    return "scenarios" if impaired else "optimization"


def cma_settings(cfg: dict[str, Any], seed: int, impaired: bool) -> CmaSettings:
    """The optimizer settings of a scenario: the ``optimization`` section for the normal gait;
    an impaired scenario (muscle changes locked in the model) refines its warm start at the
    small step ``scenarios.sigma0``, searches wider at ``scenarios.explore_sigma0`` only if
    no gait near the start walks after ``scenarios.explore_after`` generations
    (kneeexo.optim.cmaes), and runs to its plateau with ``scenarios.max_generations`` as a
    safety cap (0: the normal runs' budget)."""
    opt = cfg["optimization"]
    settings = CmaSettings(seed=int(seed), sigma0=float(opt["sigma0"]),
                           popsize=int(opt["popsize"]),
                           max_generations=int(opt["max_generations"]),
                           plateau_generations=int(opt["plateau_generations"]),
                           plateau_tol=float(opt["plateau_tol"]),
                           plateau_sigma=float(opt["plateau_sigma"]), workers=int(opt["workers"]),
                           engine=str(opt["engine"]))
    if impaired:
        sc = cfg[settings_section(True)]
        settings.sigma0 = float(sc["sigma0"])
        settings.explore_after = int(sc["explore_after"])
        settings.explore_sigma0 = float(sc["explore_sigma0"])
        settings.max_generations = int(sc["max_generations"]) or settings.max_generations
    return settings


def run_optimization(cfg: dict[str, Any], out: str | Path, scenario: str = "normal",
                     speed: str | float = "self", init: str | Path | None = None,
                     command: list[str] | None = None,
                     muscle_changes: dict | None = None,
                     seed: int | None = None,
                     watch: Callable[[GaitTask], OnGeneration] | None = None,
                     wear: Callable[[GaitTask], Any] | None = None,
                     settings: CmaSettings | None = None,
                     extra_attrs: dict[str, Any] | None = None,
                     start: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Optimize (resuming from the folder's checkpoint if any) and write the result file.
    ``seed`` (default: the config's) is the optimizer's seed, recorded as the root attribute
    ``seed``; the recorded ``config`` stays the config as given. The settings are
    ``cma_settings`` of the scenario (impaired when ``muscle_changes`` are given).
    ``watch``, given the gait task, returns the observer called after every generation
    (kneeexo.optim.cmaes ``on_generation``; e.g. kneeexo.recording.live.LiveSearch.watch).
    ``wear``, given the gait task, returns the exoskeleton the walker wears
    (kneeexo.sim.device.WornDevice; kneeexo.exo_loop): every evaluation and the published
    gait wear it, on the scalar engine (the population engine has no device).
    ``settings`` replace ``cma_settings``; ``extra_attrs`` are added to the result's root.
    ``start`` (kneeexo.starts: ``number``, ``origin``, ``sigma0``) is one start of a scenario:
    its ``sigma0`` replaces the config's initial step size, and all three are recorded as the
    root attributes ``start``, ``start_origin`` and ``sigma0``."""
    out = Path(out)
    seed = int(cfg["seed"]) if seed is None else int(seed)
    task = make_task(cfg, speed, init, muscle_changes)
    if wear is not None:
        task.device = wear(task)
    opt = cfg["optimization"]
    if settings is None:
        settings = cma_settings(cfg, seed, bool(muscle_changes))
    if start is not None:
        settings.sigma0 = float(start["sigma0"])
    from kneeexo.io.provenance import collect_provenance

    prov = collect_provenance(None, seed, None, command)
    header = (f"scenario {scenario}, speed {speed}, init {init or opt['init']}\n"
              f"git {prov['git_revision']} (dirty: {prov['git_dirty']}), "
              f"command: {' '.join(command or [])}")
    if watch is None:
        summary, numerics = run_pinned(_optimize_reporting, task, settings, out, header)
    else:
        # a live observer cannot be sent to another process: this one's numerics, recorded
        summary, numerics = _optimize_reporting(task, settings, out, header, watch(task))
    best = np.clip(summary["best_x"], task.params.lower, task.params.upper)
    # the published gait is simulated for the pipeline's duration (it may exceed the
    # optimization's), so that its steady strides can be analysed
    duration = float(cfg["simulation"]["duration_s"])
    res = run_gait(task, best, record_hz=float(cfg["simulation"]["record_hz"]),
                   duration_s=duration)
    task.duration_s = duration
    terms = objective_terms(task, res)
    survival = perturbation_survival(task, best, seed)
    tel = summary["telemetry"]
    groups: dict[str, dict[str, tuple[np.ndarray, dict[str, Any]]]] = {"optimizer": {}}
    for key, unit in TELEMETRY_UNITS.items():
        groups["optimizer"][key] = (np.array([row[key] for row in tel], float),
                                    {"unit": unit, "description": f"per generation: {key}"})
    names = list(task.params.names)
    mean = np.clip(summary["mean_x"], task.params.lower, task.params.upper)
    groups["parameters"] = {
        "best": (best[None, :], {"unit": "1", "description": "best parameter vector",
                                 "columns": names}),
        "mean": (mean[None, :], {"unit": "1", "description": "final CMA-ES mean (clipped "
                                 "to the bounds)", "columns": names}),
        "lower": (task.params.lower[None, :], {"unit": "1", "description": "lower bounds",
                                               "columns": names}),
        "upper": (task.params.upper[None, :], {"unit": "1", "description": "upper bounds",
                                               "columns": names}),
    }
    groups["events"] = _event_datasets(res, task.model.total_mass)
    attrs = {"scenario": scenario, "speed_condition": str(speed),
             "muscle_changes": json.dumps(muscle_changes or {}, sort_keys=True),
             "speed_range_m_per_s": list(task.speed_range),
             "objective_terms": json.dumps(terms, sort_keys=True),
             "objective": float(terms["objective"]), "generations": int(summary["generations"]),
             "stop_reason": summary["stop_reason"],
             "explore_generation": summary["explore_generation"],
             "search_sigma0": summary["search_sigma0"],
             "restarts": json.dumps(summary.get("restarts", [])), "walked_full_duration": bool(
                 res.status == 0), "numerics": json.dumps(numerics, sort_keys=True),
             "sigma0": float(settings.sigma0), "perturbation_survival": survival,
             "perturbations": PERTURBATIONS, "perturbation_step": PERTURBATION_STEP,
             **(extra_attrs or {})}
    if start is not None:
        attrs["start"] = int(start["number"])
        attrs["start_origin"] = str(start["origin"])
    # with a worn device the file keeps the patient's own mass (total_mass_kg: per-kg moments
    # and the cost of transport are the patient's); the device's is in device_mass_kg
    if task.device is not None:
        attrs["device_mass_kg"] = float(task.device.model.total_mass - task.model.total_mass)
    write_simulation(out / "result.h5", task.model, res, cfg, seed, command,
                     extra_groups=groups, extra_attrs=attrs)
    log.info("%s: objective %.4f after %d generations (%s; SCONE progress %.2e per "
             "generation); speed %.3f m/s, walked %.2f s; %d of %d small changes of its "
             "parameters walk too", out, terms["objective"],
             summary["generations"], summary["stop_reason"],
             walking_progress([r["best"] for r in tel], [r["walked_best"] for r in tel]),
             terms["speed_m_per_s"], terms["walked_s"], round(survival * PERTURBATIONS),
             PERTURBATIONS)
    return {**summary, "terms": terms}


def _optimize_reporting(task: GaitTask, settings: CmaSettings, out: Path, header: str,
                        on_generation: OnGeneration | None = None
                        ) -> tuple[dict[str, Any], dict[str, Any]]:
    """The CMA-ES loop (kneeexo.optim.cmaes.optimize) and the numerics it ran with
    (kneeexo.portable.numerics_report: the pins, OpenBLAS's kernels, NumPy's vector code)."""
    summary = optimize(task, task.params.value, settings, out, provenance=header,
                       on_generation=on_generation)
    return summary, numerics_report()


def _event_datasets(res: Any, total_mass_kg: float) -> dict[str, tuple[np.ndarray, dict]]:
    import pandas as pd

    from kneeexo.analysis.gait import gait_events

    rec = res.recording
    grf = np.asarray(rec.grf, float)
    frame = pd.DataFrame({"fy.r": grf[:, 0, 1], "fy.l": grf[:, 1, 1]},
                         index=np.asarray(rec.time, float))
    events = gait_events({"grf": frame}, total_mass_kg)
    return {key: (times, {"unit": "s", "description": f"{key.replace('_', ' ')} times "
                          "(vertical GRF through 0.1 body weight)"})
            for key, times in events.items()}


def optimize_scenario(cfg: dict[str, Any], scenario: str, speed: str, init: str | Path,
                      run_dir: str | Path, result: str | Path, params_out: str | Path,
                      command: list[str] | None = None, muscle_changes: dict | None = None,
                      seed: int | None = None,
                      start: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """Pipeline step: optimize in `run_dir` (resumable), then publish the result file and
    the best parameters under their final names (atomic copies). ``muscle_changes`` lock a
    scenario's impairment in the model; ``seed`` replaces the config's seed as the
    optimizer's seed (root attribute ``seed``), while the recorded ``config`` keeps the study's
    own ``seed`` it was derived from (it used to record the derived seed there too, so the base
    seed of an impaired scenario could not be read back from its file). ``start``: see
    ``run_optimization``."""
    summary = run_optimization(cfg, run_dir, scenario=scenario, speed=speed, init=init,
                               command=command, muscle_changes=muscle_changes, seed=seed,
                               start=start)
    publish_run(run_dir, result, params_out)
    return summary


def publish_run(run_dir: str | Path, result: str | Path, params_out: str | Path) -> None:
    """Copy a finished run folder's result file and best parameters to their final names,
    each atomically."""
    import shutil

    from kneeexo.io.atomic import atomic_path

    for src, dst in ((Path(run_dir) / "result.h5", Path(result)),
                     (Path(run_dir) / "best.par", Path(params_out))):
        dst.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(dst) as tmp:
            shutil.copyfile(src, tmp)
