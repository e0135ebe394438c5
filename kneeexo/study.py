"""The impairment study's files: where each scenario's results live, and Table 2 from them.

Layout under the results directory (the pipeline writes it; ``kneeexo table`` reads it):

- ``scenarios/<name>.h5``                 the optimized gait of replicate 1 of each scenario
- ``replicates/<name>_seed<k>.h5``        replicate k >= 2 (config ``scenarios.seeds``)
- ``params/<name>.par``                   its best parameters (warm start of the chain)
- ``sensitivity/table2.{csv,md,html}``    the sensitivity matrix, and the figures of the study

Every replicate's seed is ``kneeexo.scenarios.scenario_seed(config seed, name, k)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from kneeexo.scenarios import NORMAL, Scenario, resolve_scenarios

__all__ = ["build_table", "replicate_path", "scenario_paths", "study_scenarios"]


def replicate_path(results_dir: str | Path, name: str, replicate: int) -> Path:
    """The result file of replicate ``replicate`` (1-based) of scenario ``name``."""
    root = Path(results_dir)
    if replicate == 1:
        return root / "scenarios" / f"{name}.h5"
    return root / "replicates" / f"{name}_seed{replicate}.h5"


def study_scenarios(cfg: Mapping[str, Any], source: str = "config") -> list[Scenario]:
    """The resolved scenarios of a validated config (normal first)."""
    from kneeexo.model.spec import load_model

    model = load_model(cfg["model"]["file"])
    return resolve_scenarios(cfg, list(model.muscle_names), source)


def scenario_paths(cfg: Mapping[str, Any], results_dir: str | Path,
                   scenarios: list[Scenario]) -> dict[str, list[Path]]:
    """Every replicate's result file per scenario name."""
    n = int(cfg["scenarios"]["seeds"])
    return {s.name: [replicate_path(results_dir, s.name, k) for k in range(1, n + 1)]
            for s in scenarios}


def _summaries(paths: list[Path]) -> list[dict[str, Any]]:
    from kneeexo.analysis.gait import gait_summary

    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"{missing[0]}: scenario result not found (run the pipeline, "
                                "or check --results)")
    return [gait_summary(p) for p in paths]


def build_table(cfg: Mapping[str, Any], results_dir: str | Path, out_dir: str | Path,
                source: str = "config", figures: bool = True) -> dict[str, Any]:
    """Table 2 (CSV, Markdown, HTML) and the study figures from the scenario HDF5 files
    alone; returns the rows and the written paths."""
    from kneeexo.analysis.sensitivity import Cell, sensitivity_rows, validate_thresholds
    from kneeexo.analysis.table2 import write_table_files

    thresholds = validate_thresholds(cfg.get("sensitivity"), source)
    scenarios = study_scenarios(cfg, source)
    paths = scenario_paths(cfg, results_dir, scenarios)
    summaries = {name: _summaries(p) for name, p in paths.items()}
    cells = [Cell(s.name, s.muscle, s.impairment, s.severity) for s in scenarios
             if s.name != NORMAL]
    rows = sensitivity_rows(cells, summaries[NORMAL],
                            {c.name: summaries[c.name] for c in cells}, thresholds)
    written = write_table_files(rows, out_dir)
    if figures:
        written += study_figures({n: s[0] for n, s in summaries.items()},
                                 paths[NORMAL][0], out_dir)
    return {"rows": rows, "paths": written}


def study_figures(summaries: Mapping[str, Mapping[str, Any]], normal_h5: Path,
                  out_dir: str | Path) -> list[Path]:
    """Figs. 8 and 9 (knee angle and moment per impairment) and Fig. 11 (activations vs EMG)."""
    from kneeexo.analysis.study_figures import plot_activation_vs_emg, plot_impairment_curves

    out = Path(out_dir)
    paths = plot_impairment_curves(summaries, "contracture", str(out / "fig8_contracture"))
    paths += plot_impairment_curves(summaries, "weakness", str(out / "fig9_weakness"))
    paths += plot_activation_vs_emg(normal_h5, str(out / "fig11_activation"))
    return [Path(p) for p in paths]
