"""One scenario x setting: the patient's controller re-optimized while wearing the device.

Warm start: the scenario's own optimum (``results/params/<scenario>.par``); objective:
eq. 18 unchanged (kneeexo.optim.objective; the cost of transport stays per the patient's own
mass); settings: the impaired scenarios' (``scenarios``: exploration restarts) with the step
size, budget and plateau of config section ``exo_loop``; seed: kneeexo.scenarios.scenario_seed
of ``<scenario>_<setting>``. Always the scalar engine: the population engine has no device
(a config asking for it is overridden here, and the log says so). Resumable: the run folder
keeps CMA-ES checkpoints (kneeexo.optim.cmaes), so an interrupted job continues where it
stopped.

The result file is an optimization result (kneeexo.optim.run) with the device's torque in
``moments/tau_device``, its phase, reference and power in group ``device``, its energy sums
as root attributes (kneeexo.sim.output.device_attrs) and ``exo_loop`` (JSON: scenario,
setting, law, gains, device).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from kneeexo.exo_loop.settings import assist_settings, describe, reference_from_summary, worn_device

__all__ = ["exo_loop_step", "load_settings"]

log = logging.getLogger("kneeexo.exo_loop")


def load_settings(cfg: Mapping[str, Any], exo_config: str | Path) -> dict:
    """The assistance settings of a resolved config and its config/exo.yaml."""
    from kneeexo.exo.config import load_exo_config

    exo = load_exo_config(exo_config)
    return assist_settings(cfg["exo_loop"], [(s.B_d, s.K_d) for s in exo.impedance_sets])


def exo_loop_step(cfg: Mapping[str, Any], scenario: str, setting: str, init: str | Path,
                  normal_sim: str | Path, exo_config: str | Path, run_dir: str | Path,
                  sim: str | Path, par: str | Path, *, threads: int = 1,
                  muscle_changes: dict | None = None,
                  command: list[str] | None = None) -> dict[str, Any]:
    """Re-optimize ``scenario``'s controller wearing ``setting`` (resumable in ``run_dir``);
    publish the result file ``sim`` and the best parameters ``par`` (atomic copies)."""
    from kneeexo.analysis.gait import gait_summary
    from kneeexo.optim.run import cma_settings, publish_run, run_optimization
    from kneeexo.pipeline import with_workers
    from kneeexo.scenarios import scenario_seed

    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s",
                        force=True)
    settings_by_name = load_settings(cfg, exo_config)
    if setting not in settings_by_name:
        raise ValueError(f"exo_loop setting {setting!r}; accepted: "
                         f"{', '.join(settings_by_name)}")
    chosen = settings_by_name[setting]
    section = cfg["exo_loop"]
    reference, stride_s = reference_from_summary(gait_summary(normal_sim))
    step_hz = int(cfg["simulation"]["step_hz"])
    seed = scenario_seed(int(cfg["seed"]), f"{scenario}_{setting}", 1)
    cfg = with_workers(cfg, threads)
    opt = cma_settings(cfg, seed, True)
    if opt.engine != "scalar":
        log.info("optimization.engine %s: the exo_loop runs on the scalar engine (the "
                 "population engine simulates no device)", opt.engine)
    opt.engine = "scalar"
    opt.sigma0 = float(section["sigma0"])
    opt.max_generations = int(section["max_generations"])
    opt.plateau_generations = int(section["plateau_generations"])
    opt.plateau_tol = float(section["plateau_tol"])
    opt.plateau_sigma = math.inf  # no step-size condition: config/config.yaml, exo_loop
    info = {"scenario": scenario, **describe(chosen, section),
            "reference": str(normal_sim), "reference_stride_s": stride_s}

    def wear(task):
        return worn_device(task.model, chosen, section, reference, stride_s, step_hz)

    summary = run_optimization(cfg, run_dir, scenario=scenario, speed="self", init=init,
                               command=command, muscle_changes=muscle_changes or None,
                               seed=seed, wear=wear, settings=opt,
                               extra_attrs={"exo_loop": json.dumps(info, sort_keys=True),
                                            "exo_loop_setting": setting})
    publish_run(run_dir, sim, par)
    return summary
