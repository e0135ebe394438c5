"""The impairment study's files: where each scenario's starts and prediction live, and Table 2
from them.

The files are where ``kneeexo.layout.ResultsLayout`` puts them (the pipeline writes them;
``kneeexo table`` reads them). Every start's seed is
``kneeexo.scenarios.scenario_seed(config seed, name, k)``; which start is a scenario's
prediction is decided again here from the start files by ``kneeexo.starts.choose_prediction``
(the same rule the pipeline's ``prediction`` job applied), so the table needs nothing but the
HDF5 files.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from kneeexo.layout import ResultsLayout
from kneeexo.scenarios import NORMAL, Scenario, resolve_scenarios
from kneeexo.starts import start_count

__all__ = ["build_table", "scenario_paths", "scenario_starts_results", "scenario_table",
           "study_scenarios", "write_scenario_table"]


def study_scenarios(cfg: Mapping[str, Any], source: str = "config") -> list[Scenario]:
    """The resolved scenarios of a validated config (normal first)."""
    from kneeexo.model.spec import load_model

    model = load_model(cfg["model"]["file"])
    return resolve_scenarios(cfg, list(model.muscle_names), source)


def scenario_paths(cfg: Mapping[str, Any], results_dir: str | Path,
                   scenarios: list[Scenario]) -> dict[str, list[Path]]:
    """Every start's result file per scenario name (start 1 first)."""
    layout = ResultsLayout(str(results_dir))
    return {s.name: [Path(layout.start(s.name, k))
                     for k in range(1, start_count(cfg, s.name) + 1)] for s in scenarios}


def _check_files(paths: list[Path]) -> None:
    missing = [str(p) for p in paths if not p.is_file()]
    if missing:
        raise FileNotFoundError(f"{missing[0]}: scenario result not found (run the pipeline, "
                                "or check --results)")


def scenario_starts_results(paths: list[Path]) -> Any:
    """A scenario's starts for the table (kneeexo.analysis.sensitivity.ScenarioStarts): each
    start's gait summary, objective and walked flag, and the prediction among them."""
    from kneeexo.analysis.gait import gait_summary
    from kneeexo.analysis.sensitivity import ScenarioStarts, StartGait
    from kneeexo.starts import choose_prediction, start_record

    _check_files(paths)
    records = [start_record(p, k) for k, p in enumerate(paths, start=1)]
    gaits = [StartGait(r["start"], gait_summary(p), r["objective"], r["walked"])
             for r, p in zip(records, paths, strict=True)]
    return ScenarioStarts(gaits, choose_prediction(records))


def build_table(cfg: Mapping[str, Any], results_dir: str | Path, out_dir: str | Path,
                source: str = "config", figures: bool = True,
                finished_only: bool = False) -> dict[str, Any]:
    """Table 2 (CSV, Markdown, HTML) and the study figures from the HDF5 files alone (every
    start of every scenario, and the normal gait's and each scenario's prediction); returns
    the rows, the written paths and ``left_out``.

    ``finished_only``: an interim table of a study still running, from the impaired
    scenarios all of whose starts have finished (and the normal gait's prediction) and
    without figures; the others are ``left_out``. Each row is the one the whole study's table
    will have: a scenario's prediction and robustness come from its own starts only."""
    from kneeexo.analysis.gait import gait_summary
    from kneeexo.analysis.sensitivity import Cell, sensitivity_rows, table_settings
    from kneeexo.analysis.table2 import write_table_files

    settings = table_settings(cfg.get("sensitivity"), source)
    scenarios = study_scenarios(cfg, source)
    paths = scenario_paths(cfg, results_dir, scenarios)
    left_out: list[str] = []
    if finished_only:
        left_out = [s.name for s in scenarios
                    if s.name != NORMAL and not all(p.is_file() for p in paths[s.name])]
        if len(left_out) == len(scenarios) - 1:
            raise FileNotFoundError(f"{results_dir}: no impaired scenario has all its "
                                    f"{cfg['scenarios']['starts']} starts yet (results/starts/"
                                    "<name>/start<k>.h5)")
        scenarios = [s for s in scenarios if s.name not in left_out]
        figures = False
    layout = ResultsLayout(str(results_dir))
    predictions = {s.name: Path(layout.scenario(s.name)) for s in scenarios}
    # the table reads the starts and the normal gait; the other published predictions are for
    # the figures (and may lag behind the starts of a study still running)
    read = [NORMAL] if finished_only else list(predictions)
    summaries = {}
    for name in read:  # normal first: a bad reference fails first
        _check_files([predictions[name]])
        summaries[name] = gait_summary(predictions[name])
    cells = [Cell(s.name, s.muscle, s.impairment, s.severity) for s in scenarios
             if s.name != NORMAL]
    starts = {c.name: scenario_starts_results(paths[c.name]) for c in cells}
    rows = sensitivity_rows(cells, summaries[NORMAL], starts, settings)
    written = write_table_files(rows, out_dir, settings)
    if figures:
        # Figs. 8 and 9 get the study's own muscles: with the defaults (all three muscles)
        # a reduced study such as `scenarios: {muscles: [gastroc]}` failed here with
        # "no summary for scenario 'hams_contracture_mild'" (found by tests/test_reliability.py).
        muscles = list(dict.fromkeys(s.muscle for s in scenarios if s.muscle))
        written += study_figures(summaries, predictions[NORMAL], out_dir, muscles=muscles)
    return {"rows": rows, "paths": written, "left_out": left_out}


def study_figures(summaries: Mapping[str, Mapping[str, Any]], normal_h5: Path,
                  out_dir: str | Path, muscles: list[str] | None = None) -> list[Path]:
    """Figs. 8 and 9 (knee angle and moment per impairment, one row per muscle of
    ``muscles``, default the paper's three) and Fig. 11 (activations vs EMG of the normal
    gait, always the paper's three muscles)."""
    from kneeexo.analysis.study_figures import (
        STUDY_MUSCLES,
        plot_activation_vs_emg,
        plot_impairment_curves,
    )

    out = Path(out_dir)
    rows = list(muscles) if muscles else list(STUDY_MUSCLES)
    paths = plot_impairment_curves(summaries, "contracture", str(out / "fig8_contracture"),
                                   muscles=rows)
    paths += plot_impairment_curves(summaries, "weakness", str(out / "fig9_weakness"),
                                    muscles=rows)
    paths += plot_activation_vs_emg(normal_h5, str(out / "fig11_activation"))
    return [Path(p) for p in paths]


SUMMARY_COLUMNS = ("scenario", "start", "origin", "sigma0", "seed", "is_prediction",
                   "speed_m_per_s", "walked_s", "walked_full_duration", "steady_strides",
                   "objective", "generations", "stop_reason", "restarts", "step_contraction",
                   "perturbation_survival", "optimization_wall_s", "progress_per_generation")


def scenario_table(cfg: Mapping[str, Any], results_dir: str | Path,
                   source: str = "config") -> list[dict[str, Any]]:
    """The key numbers of every start of every scenario (``SUMMARY_COLUMNS``): where it
    started (``origin``: the scenario whose prediction it began from, or ``shipped``; its
    ``sigma0`` and ``seed``; kneeexo.starts), whether it is the scenario's prediction, speed,
    walking duration, objective and convergence, from the result files' attributes and
    telemetry. A scenario none of whose starts walked has no ``is_prediction`` row; its rows
    are what was tried. ``restarts``: how often a search that had not walked restarted wider
    instead of stopping (kneeexo.optim.cmaes). ``step_contraction``: CMA-ES's step size at the
    stop over the initial one of its latest (re)start (root attribute ``search_sigma0``; empty
    for files without it): a plateau at ``optimization.plateau_sigma`` or less is a converged
    search, one above it stopped after three stalled plateau windows.
    ``perturbation_survival``: the share of small random changes of the start's best
    parameters that still walk the full duration (root attribute of the same name,
    kneeexo.optim.perturbation; empty for files without it): near 1 a gait that walks with a
    margin, low one on the edge of falling.
    ``progress_per_generation`` is SCONE's measure
    over the run's last 500 generations, counted from its first walking generation
    (``kneeexo.optim.progress``): how fast the per-generation best was still improving when
    the run stopped."""
    import h5py
    import numpy as np

    from kneeexo.analysis.gait import gait_summary
    from kneeexo.optim.progress import walking_progress
    from kneeexo.starts import choose_prediction, start_record

    rows = []
    for name, paths in scenario_paths(cfg, results_dir, study_scenarios(cfg, source)).items():
        _check_files(paths)
        records = [start_record(p, k) for k, p in enumerate(paths, start=1)]
        prediction = choose_prediction(records)
        for record, path in zip(records, paths, strict=True):
            wall = contraction = trend = None
            with h5py.File(path, "r") as fh:
                survival = fh.attrs.get("perturbation_survival")
                if "optimizer" in fh:
                    tel = fh["optimizer"]
                    wall = float(np.sum(tel["wall_s"][()]))
                    sigma0 = fh.attrs.get("search_sigma0")
                    if sigma0 is not None and tel["sigma"].size:
                        contraction = float(tel["sigma"][-1]) / float(sigma0)
                    trend = walking_progress(tel["best"][()], tel["walked_best"][()])
            summary = gait_summary(path)
            rows.append({"scenario": name, "start": record["start"],
                         "origin": record["origin"], "sigma0": record["sigma0"],
                         "seed": record["seed"],
                         "is_prediction": record["start"] == prediction,
                         "speed_m_per_s": summary["speed_m_per_s"],
                         "walked_s": summary["walked_s"],
                         "walked_full_duration": record["walked"],
                         "steady_strides": summary["strides"],
                         "objective": record["objective"],
                         "generations": record["generations"],
                         "stop_reason": record["stop_reason"],
                         "restarts": record["restarts"], "step_contraction": contraction,
                         "perturbation_survival": (None if survival is None
                                                   else float(survival)),
                         "optimization_wall_s": wall, "progress_per_generation": trend})
    return rows


def write_scenario_table(rows: list[dict[str, Any]], csv_path: str | Path,
                         md_path: str | Path) -> None:
    """The scenario table as CSV and as a Markdown table, atomically."""
    import pandas as pd

    from kneeexo.io.atomic import write_text_atomic

    frame = pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))
    write_text_atomic(csv_path, frame.to_csv(index=False, float_format="%.6g"))
    head = "| " + " | ".join(SUMMARY_COLUMNS) + " |\n|" + "---|" * len(SUMMARY_COLUMNS) + "\n"

    def cell(v: Any) -> str:
        return f"{v:.4g}" if isinstance(v, float) else ("" if v is None else str(v))

    body = "".join("| " + " | ".join(cell(r[c]) for c in SUMMARY_COLUMNS) + " |\n" for r in rows)
    write_text_atomic(md_path, head + body)
