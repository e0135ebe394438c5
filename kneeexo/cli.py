"""The ``kneeexo`` command.

Subcommands::

    kneeexo simulate --scenario NAME [--params PARAMS] [--duration S] --out FILE.h5
    kneeexo simulate [--model FILE] [--config FILE] [--duration S] [--excitation U] --out FILE.h5
    kneeexo optimize --scenario normal [--speed self|0.6|1.0|1.4] [--init PARAMS] --out DIR
                     [--live [ADDRESS]]
    kneeexo gait-summary FILE.h5 --json
    kneeexo exo-track FILE.h5 [--config config/exo.yaml] [--json] [--out OUT.h5] [--figure STEM]
    kneeexo scenarios [--config FILE] [--dry-run] [--names]
    kneeexo table [--results results/] [--out results/sensitivity/] [--config FILE]
    kneeexo compare-studies RESULTS_A RESULTS_B [--json] [--out DIR] [--objective-tolerance F]
    kneeexo bench [--json] [--quick]
    kneeexo config-check FILE
    kneeexo record scenario|exo FILE.h5 --out OUT.rrd
    kneeexo record compare NORMAL.h5 IMPAIRED.h5 [IMPAIRED.h5 ...] --out OUT.rrd
    kneeexo export opensim FILE.h5 --out DIR [--source MODEL.osim]

User errors (bad config, model or result file, missing file, bad arguments) print one line
``kneeexo: error: <message>`` to stderr and exit with status 2, without a traceback.
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import json
import math
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import yaml

from kneeexo import __version__
from kneeexo.config import ConfigError, load_config, validate_config
from kneeexo.control.params import ParameterError
from kneeexo.io import ResultFileError
from kneeexo.model.spec import ModelError
from kneeexo.pipeline import simulate_to_file
from kneeexo.project import config_bases, project_file, resolve_config_paths, shipped_params

__all__ = ["USER_ERRORS", "main"]

PROG = "kneeexo"
EXIT_USER_ERROR = 2
BENCHMARKS_MODULE = "kneeexo.benchmarks"
DEFAULTS_SOURCE = "(built-in defaults)"

USER_ERRORS: tuple[type[BaseException], ...] = (
    ConfigError,
    ModelError,
    ParameterError,  # a bad .par file (was a traceback: it is a user's file, not a bug)
    ResultFileError,
    FileNotFoundError,
    IsADirectoryError,
    NotADirectoryError,
    PermissionError,
    ConnectionError,  # kneeexo optimize --live: no Rerun viewer at the address
)


class UsageError(Exception):
    """Bad command-line arguments (argparse's errors, made one line)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise UsageError(f"{message} (see '{self.prog} --help')")


# --------------------------------------------------------------------------------------------
# simulate


def _number(text: str, accepted: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number; accepted: {accepted}") \
            from None


def _excitation(text: str) -> float:
    value = _number(text, "0..1")
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text} is outside [0, 1]")
    return value


def _duration(text: str) -> float:
    value = _number(text, "a positive number of seconds")
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"{text} is not a positive number of seconds")
    return value


def _speed(text: str) -> str:
    if text == "self":
        return text
    v = _number(text, "self or a speed in m/s")
    if not 0.1 <= v <= 3.0:
        raise argparse.ArgumentTypeError(f"{text}: accepted: self or 0.1..3.0 m/s")
    return text


def _load_cfg(args: argparse.Namespace, overrides: dict[str, Any]) -> dict[str, Any]:
    """The validated config of --config (or the defaults) with overrides, its project files
    found where the command runs (kneeexo.project)."""
    path = getattr(args, "config", None)
    cfg = (load_config(path, overrides) if path is not None
           else validate_config(overrides, DEFAULTS_SOURCE))
    return resolve_config_paths(cfg, config_bases(path))


def _scenario_changes(cfg: dict[str, Any], name: str, source: str) -> dict:
    """The muscle changes of a named scenario of the config's impairment matrix."""
    from kneeexo.model.spec import load_model
    from kneeexo.scenarios import ScenarioError, resolve_scenarios

    muscles = load_model(cfg["model"]["file"]).muscle_names
    try:
        scenarios = {sc.name: sc for sc in resolve_scenarios(cfg, muscles, source)}
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None
    if name not in scenarios:
        raise UsageError(f"--scenario: unknown scenario {name!r}; accepted: "
                         f"{', '.join(scenarios)}")
    return scenarios[name].changes


def _cmd_simulate_gait(args: argparse.Namespace, argv: list[str]) -> int:
    from kneeexo.optim.objective import objective_terms, run_gait
    from kneeexo.optim.run import make_task
    from kneeexo.sim.output import write_simulation

    overrides: dict[str, Any] = {}
    if args.model is not None:
        overrides["model"] = {"file": args.model}
    cfg = _load_cfg(args, overrides)
    changes = _scenario_changes(cfg, args.scenario, args.config or DEFAULTS_SOURCE)
    params = args.params or shipped_params(args.scenario, "self", config_bases(args.config))
    if not Path(params).exists():
        raise FileNotFoundError(f"{params}: parameter file not found (give --params; only the "
                                "normal gait has shipped parameters)")
    task = make_task(cfg, "self", params, muscle_changes=changes)
    duration = args.duration or float(cfg["simulation"]["duration_s"])
    res = run_gait(task, task.params.value, record_hz=float(cfg["simulation"]["record_hz"]),
                   duration_s=duration)
    task.duration_s = duration
    terms = objective_terms(task, res)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_simulation(out, task.model, res, cfg, cfg.get("seed"), [PROG, *argv],
                     extra_attrs={"scenario": args.scenario, "params_file": str(params),
                                  "muscle_changes": json.dumps(changes, sort_keys=True),
                                  "objective_terms": json.dumps(terms, sort_keys=True)})
    print(f"{out}: {res.status_name} after {res.simulated_s:.3f} s of {duration:g} s, "
          f"speed {terms['speed_m_per_s']:.3f} m/s")
    return 0


def _cmd_optimize(args: argparse.Namespace, argv: list[str]) -> int:
    import logging

    from kneeexo.config import deep_merge
    from kneeexo.optim.run import run_optimization, settings_section

    overrides: dict[str, Any] = {"optimization": {}}
    if args.workers is not None:
        overrides["optimization"]["workers"] = args.workers
    if args.duration is not None:
        overrides["optimization"]["duration_s"] = args.duration
    if args.seed is not None:
        overrides["seed"] = args.seed
    changes = _scenario_changes(_load_cfg(args, overrides), args.scenario,
                                args.config or DEFAULTS_SOURCE)
    # the budget and step size go where the scenario's optimization reads them
    own = {k: v for k, v in (("max_generations", args.generations), ("sigma0", args.sigma0))
           if v is not None}
    cfg = _load_cfg(args, deep_merge(overrides, {settings_section(bool(changes)): own}))
    # impaired scenarios start from the optimized normal gait (the paper's pre-optimization)
    init = args.init or (None if not changes else
                         shipped_params("normal", "self", config_bases(args.config)))
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s",
                        stream=sys.stderr)
    # the pipeline's seed of this scenario (kneeexo.scenarios.scenario_seed), so that the
    # command reproduces the study's optimization; --seed is taken as given
    from kneeexo.scenarios import scenario_seed

    seed = args.seed if args.seed is not None else scenario_seed(int(cfg["seed"]),
                                                                 args.scenario, 1)
    live: Any = contextlib.nullcontext()
    if args.live is not None:  # connect before the search, so a wrong address fails at once
        from kneeexo.recording.live import LiveSearch

        live = LiveSearch(args.live or None, name=f"{PROG} optimize {args.scenario} ({args.out})")
    with live as viewer:
        summary = run_optimization(cfg, args.out, scenario=args.scenario, speed=args.speed,
                                   init=init, command=[PROG, *argv], muscle_changes=changes,
                                   seed=seed, watch=viewer.watch if viewer else None)
    t = summary["terms"]
    print(f"{args.out}: objective {t['objective']:.4f} after {summary['generations']} "
          f"generations ({summary['stop_reason']}); speed {t['speed_m_per_s']:.3f} m/s, "
          f"walked {t['walked_s']:.2f} s")
    return 0


def _cmd_gait_summary(args: argparse.Namespace, argv: list[str]) -> int:
    from kneeexo.analysis.gait import gait_summary

    summary = gait_summary(args.file)
    if args.json:
        print(json.dumps(summary, default=float))
    else:
        for key in ("speed_m_per_s", "walked_s", "fell", "strides"):
            print(f"{key}: {summary[key]}")
    return 0


def _cmd_exo_track(args: argparse.Namespace, argv: list[str]) -> int:
    # Imported here: kneeexo.exo loads numba and scipy. Its two error types are user errors,
    # turned into one-line messages like every other user error.
    from kneeexo.exo.config import ExoConfigError
    from kneeexo.exo.gait_input import ExoInputError
    from kneeexo.exo.pipeline import exo_track

    try:
        config = args.config or project_file("config/exo.yaml")
        rows = exo_track(args.file, config, out=args.out, figure_stem=args.figure,
                         command=[PROG, *argv])
    except (ExoInputError, ExoConfigError) as exc:
        raise UsageError(str(exc)) from None
    if args.json:
        print(json.dumps(rows, indent=1, allow_nan=False))
    else:
        for r in rows:
            print(f"B_d {r['B_d']:g} N*m*s/rad, K_d {r['K_d']:g} N*m/rad: knee RMSE "
                  f"{r['knee_rmse_deg']:.4f} deg, max dev in disturbance "
                  f"{r['knee_max_dev_during_disturbance_deg']:.4f} deg, recovery "
                  f"{r['recovery_time_s']:.3f} s, knee torque RMSE "
                  f"{r['knee_torque_rmse_Nm']:.2f} N*m")
    return 0


def _cmd_simulate(args: argparse.Namespace, argv: list[str]) -> int:
    if args.scenario is not None or args.params is not None:
        if args.scenario is None:
            args.scenario = "normal"
        return _cmd_simulate_gait(args, argv)
    overrides: dict[str, Any] = {}
    if args.model is not None:
        overrides["model"] = {"file": args.model}
    if args.duration is not None:
        overrides["simulation"] = {"duration_s": args.duration}
    cfg = _load_cfg(args, overrides)
    source = args.config if args.config is not None else DEFAULTS_SOURCE
    result = simulate_to_file(
        cfg,
        args.out,
        excitation=args.excitation,
        command=[PROG, *argv],
        source=source,
    )
    print(
        f"{args.out}: {result.status_name} after {result.simulated_s:.3f} s of "
        f"{result.duration_s:g} s ({result.steps} steps at {result.step_hz} Hz)"
    )
    return 0


# --------------------------------------------------------------------------------------------
# scenarios


def _cmd_scenarios(args: argparse.Namespace, argv: list[str]) -> int:
    from kneeexo.model.spec import load_model
    from kneeexo.scenarios import ScenarioError, describe, resolve_scenarios

    cfg = _load_cfg(args, {})
    source = args.config if args.config is not None else DEFAULTS_SOURCE
    model = load_model(cfg["model"]["file"])
    try:
        scenarios = resolve_scenarios(cfg, model.muscle_names, source)
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None
    for scenario in scenarios:
        print(scenario.name if args.names else describe(scenario, model))
    return 0


# --------------------------------------------------------------------------------------------
# table


def _cmd_table(args: argparse.Namespace, argv: list[str]) -> int:
    from kneeexo.analysis.sensitivity import SensitivityError
    from kneeexo.scenarios import ScenarioError
    from kneeexo.study import build_table

    cfg = _load_cfg(args, {})
    source = args.config if args.config is not None else DEFAULTS_SOURCE
    # an interim table goes beside the study's own, which Snakemake writes when it is done
    folder = "sensitivity_partial" if args.finished_only else "sensitivity"
    out = args.out if args.out is not None else str(Path(args.results) / folder)
    try:
        built = build_table(cfg, args.results, out, source=source, figures=not args.no_figures,
                            finished_only=args.finished_only)
    except (ScenarioError, SensitivityError) as exc:
        raise UsageError(str(exc)) from None
    rows = built["rows"]
    graded = sum(r["intensity"] is not None for r in rows)
    print(f"{out}: {len(rows)} cells ({graded} graded, {len(rows) - graded} marked); "
          + ", ".join(Path(p).name for p in built["paths"]))
    if built["left_out"]:
        print(f"left out ({len(built['left_out'])}, starts not all finished): "
              + ", ".join(built["left_out"]))
    return 0


def _cmd_compare_studies(args: argparse.Namespace, argv: list[str]) -> int:
    from kneeexo.analysis import agreement

    try:
        targets = agreement.Targets(args.same_sign_share, args.objective_tolerance,
                                    args.scenario_share)
        report, cells = agreement.compare_studies(args.results_a, args.results_b, targets)
    except agreement.AgreementError as exc:
        raise UsageError(str(exc)) from None
    written = agreement.write_agreement(report, cells, args.out) if args.out else []
    if args.json:
        print(agreement.report_json(report), end="")
    else:
        print(agreement.agreement_markdown(report, cells), end="")
        if written:
            print(f"\nwritten: {', '.join(str(p) for p in written)}")
    return 0


# --------------------------------------------------------------------------------------------
# bench


def _cmd_bench(args: argparse.Namespace, argv: list[str]) -> int:
    try:
        benchmarks = importlib.import_module(BENCHMARKS_MODULE)
    except ModuleNotFoundError as exc:
        if exc.name != BENCHMARKS_MODULE:
            raise  # a dependency of the benchmarks is missing: a real bug, keep the traceback
        raise UsageError(
            f"the benchmarks are not available: module {BENCHMARKS_MODULE} is missing "
            "from this installation"
        ) from None
    report = benchmarks.run(quick=args.quick)
    if args.json:
        print(json.dumps(report, indent=2, sort_keys=True, default=str))
    else:
        for key, value in report.items():
            print(f"{key}: {value}")
    return 0


# --------------------------------------------------------------------------------------------
# record


def _cmd_record(args: argparse.Namespace, argv: list[str]) -> int:
    # Imported here so that only this command loads rerun.
    from kneeexo.recording import record_comparison, record_exo, record_scenario, scenario_label

    if args.kind == "scenario":
        info = record_scenario(args.file, args.out)
    elif args.kind == "exo":
        info = record_exo(args.file, args.out)
    else:
        impaired: dict[str, str] = {}
        for path in args.impaired:
            name = scenario_label(path)
            if name in impaired or name == "normal":
                name = f"{name} ({path})"  # two files of one scenario: keep both apart
            impaired[name] = path
        info = record_comparison(args.normal, impaired, args.out)
    print(f"{info['rrd']}: {info['entities']} entities, {info['n_frames']} frames, written in "
          f"{info['write_s']:.3f} s, {info['bytes'] / 1e6:.2f} MB")
    return 0


# --------------------------------------------------------------------------------------------
# export


def _cmd_export(args: argparse.Namespace, argv: list[str]) -> int:
    from kneeexo.io.opensim_files import OpenSimExportError, export_opensim

    try:
        paths = export_opensim(args.file, args.out, source=args.source)
    except OpenSimExportError as exc:
        raise UsageError(str(exc)) from None
    for kind, path in paths.items():
        print(f"{path}: {kind}")
    return 0


# --------------------------------------------------------------------------------------------
# config-check


def _cmd_config_check(args: argparse.Namespace, argv: list[str]) -> int:
    from kneeexo.model.spec import load_model
    from kneeexo.scenarios import ScenarioError, resolve_scenarios

    cfg = resolve_config_paths(load_config(args.file), config_bases(args.file))
    # The scenario matrix too, against the model's muscles: the schema alone cannot know that
    # `scenarios.muscles: [quads]` names no muscle of the model, which config-check used to
    # accept and the pipeline then refused.
    try:
        resolve_scenarios(cfg, load_model(cfg["model"]["file"]).muscle_names, args.file)
    except ScenarioError as exc:
        raise UsageError(str(exc)) from None
    sys.stdout.write(yaml.safe_dump(cfg, sort_keys=False, default_flow_style=False))
    return 0


# --------------------------------------------------------------------------------------------
# entry point


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog=PROG,
        description="Predictive gait simulation of knee-muscle impairments and exoskeleton "
        "control settings.",
    )
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    sim = sub.add_parser(
        "simulate",
        help="simulate a scenario's reflex-controlled gait (or a constant excitation) into an "
        "HDF5 result",
        description="Simulate the reflex-controlled gait of a scenario (--scenario, --params: "
        "the shipped normal gait or a parameter file, the scenario's impairment applied) or, "
        "without them, the walker under a constant excitation of every muscle (--excitation), "
        "and write the samples to an HDF5 result file (kind 'simulation').",
    )
    sim.add_argument("--model", metavar="FILE", help="model file (default: config model.file)")
    sim.add_argument(
        "--config", metavar="FILE", help="pipeline config (default: the built-in defaults)"
    )
    sim.add_argument(
        "--duration",
        metavar="S",
        type=_duration,
        help="simulated seconds (default: config simulation.duration_s)",
    )
    sim.add_argument(
        "--excitation",
        metavar="U",
        type=_excitation,
        default=0.0,
        help="constant excitation of every muscle, 0..1 (default: 0.0)",
    )
    sim.add_argument("--scenario", metavar="NAME",
                     help="simulate the reflex-controlled gait of a scenario (normal, or a name "
                     "from `kneeexo scenarios --names`; its impairment is applied)")
    sim.add_argument("--params", metavar="PARAMS",
                     help="parameter file (default: the scenario's shipped parameters)")
    sim.add_argument("--out", metavar="FILE.h5", required=True, help="result file to write")
    sim.set_defaults(func=_cmd_simulate)

    opt = sub.add_parser(
        "optimize",
        help="optimize the gait controller of a scenario with CMA-ES",
        description="CMA-ES over the controller's free parameters; checkpoints into DIR "
        "(after the first generation, every 30 s and after the last) and resumes from them; "
        "writes DIR/best.par and DIR/result.h5.",
    )
    opt.add_argument("--scenario", metavar="NAME", default="normal",
                     help="normal (default) or an impaired scenario from `kneeexo scenarios "
                     "--names`: its muscle changes are locked, the start is the normal gait")
    opt.add_argument("--speed", type=_speed, default="self",
                     help="self (0.5-1.5 m/s) or a prescribed speed in m/s")
    opt.add_argument("--init", metavar="PARAMS", help="start parameters (default: config)")
    opt.add_argument("--config", metavar="FILE", help="pipeline config")
    opt.add_argument("--generations", type=int,
                     help="generation budget (default: config optimization.max_generations "
                          "for normal, scenarios.max_generations for an impaired scenario)")
    opt.add_argument("--workers", type=int, help="worker processes (default: config)")
    opt.add_argument("--sigma0", type=float,
                     help="initial step size in stds (default: config optimization.sigma0 for "
                          "normal, scenarios.sigma0 for an impaired scenario)")
    opt.add_argument("--duration", type=_duration,
                     help="simulated seconds per evaluation (default: config)")
    opt.add_argument("--seed", type=int, help="optimizer seed (default: the pipeline's seed of the "
                     "scenario, derived from the config's seed by kneeexo.scenarios.scenario_seed)")
    opt.add_argument("--out", metavar="DIR", required=True, help="run folder")
    opt.add_argument("--live", nargs="?", const="", metavar="ADDRESS",
                     help="stream each generation's curves and best walker to a running Rerun "
                          "viewer: a gRPC URL or a port (without ADDRESS: "
                          "rerun+http://127.0.0.1:9876/proxy, the viewer `rerun` opens)")
    opt.set_defaults(func=_cmd_optimize)

    gs = sub.add_parser(
        "gait-summary",
        help="speed, strides and mean joint curves of a simulated gait",
        description="Gait summary of a simulation result file (kneeexo.analysis.gait).",
    )
    gs.add_argument("file", metavar="FILE.h5")
    gs.add_argument("--json", action="store_true", help="print JSON")
    gs.set_defaults(func=_cmd_gait_summary)

    exo = sub.add_parser(
        "exo-track",
        help="track a simulated gait with the exoskeleton's impedance sets",
        description="Track the mean steady stride of a simulation result with the two-link "
        "exoskeleton, once per impedance set of the exo config (kneeexo.exo), and print the "
        "tracking metrics of each set.",
    )
    exo.add_argument("file", metavar="FILE.h5", help="simulation result (a walking gait)")
    exo.add_argument("--config", metavar="FILE",
                     help="exoskeleton config (default: config/exo.yaml of the working "
                     "directory, else the shipped one)")
    exo.add_argument("--json", action="store_true", help="print the metrics as JSON")
    exo.add_argument("--out", metavar="OUT.h5", help="write the tracking runs (HDF5, kind exo)")
    exo.add_argument("--figure", metavar="STEM",
                     help="write the Fig. 12 knee-tracking figure as STEM.png and STEM.svg")
    exo.set_defaults(func=_cmd_exo_track)

    scen = sub.add_parser(
        "scenarios",
        help="list the impairment scenarios of the config",
        description="Resolve the config's scenario matrix (kneeexo.scenarios) and print one "
        "line per scenario: its name and each changed muscle parameter, before -> after. "
        "The study itself (one optimization per scenario) runs through snakemake.",
    )
    scen.add_argument("--config", metavar="FILE",
                      help="pipeline config (default: the built-in defaults)")
    scen.add_argument("--dry-run", action="store_true",
                      help="only list the scenarios (for now the command never runs them)")
    scen.add_argument("--names", action="store_true",
                      help="print only the scenario names, one per line")
    scen.set_defaults(func=_cmd_scenarios)

    table = sub.add_parser(
        "table",
        help="build the sensitivity table (Table 2) and the study figures from HDF5 results",
        description="Read every scenario result of the config's study (each start's "
        "results/starts/<name>/start<k>.h5 and the predictions results/scenarios/<name>.h5) "
        "and write table2.csv, table2.md, table2.html and Figs. 8, 9 and 11 "
        "(kneeexo.study.build_table).",
    )
    table.add_argument("--results", metavar="DIR", default="results",
                       help="results directory of the pipeline (default: results)")
    table.add_argument("--out", metavar="DIR",
                       help="output directory (default: RESULTS/sensitivity)")
    table.add_argument("--config", metavar="FILE",
                       help="pipeline config (default: the built-in defaults)")
    table.add_argument("--no-figures", action="store_true", help="only the table files")
    table.add_argument("--finished-only", action="store_true",
                       help="an interim table of a study still running: only the impaired "
                       "scenarios all of whose starts have finished, no figures (default "
                       "--out: RESULTS/sensitivity_partial); its rows are those the whole "
                       "study's table will have")
    table.set_defaults(func=_cmd_table)

    cmp_ = sub.add_parser(
        "compare-studies",
        help="how far two runs of the study agree (Table 2 signs, robust flips, objectives)",
        description="Compare two results folders of the study (two seeds, machines or "
        "commits) through their sensitivity/table2.csv and study/scenarios.csv: the share of "
        "cells with the same sign, the robust cells that flip sign, the impaired scenarios "
        "whose predictions agree in objective, and the cells identical in both "
        "(kneeexo.analysis.agreement; docs/table2.md, 'Comparing two runs').",
    )
    cmp_.add_argument("results_a", metavar="RESULTS_A", help="results folder of run A")
    cmp_.add_argument("results_b", metavar="RESULTS_B", help="results folder of run B")
    cmp_.add_argument("--json", action="store_true", help="print the report as JSON")
    cmp_.add_argument("--out", metavar="DIR",
                      help="write agreement.json, agreement.md and cells.csv into DIR")
    cmp_.add_argument("--objective-tolerance", type=float, default=0.02, metavar="F",
                      help="relative objective difference of two predictions that agree "
                      "(default: 0.02)")
    cmp_.add_argument("--same-sign-share", type=float, default=0.90, metavar="F",
                      help="target share of cells with the same sign (default: 0.90)")
    cmp_.add_argument("--scenario-share", type=float, default=16 / 18, metavar="F",
                      help="target share of impaired scenarios within the tolerance "
                      "(default: 16/18, i.e. 16 of the study's 18)")
    cmp_.set_defaults(func=_cmd_compare_studies)

    bench = sub.add_parser(
        "bench",
        help="benchmark the simulation engine",
        description=f"Run the engine benchmarks ({BENCHMARKS_MODULE}.run) and print a report.",
    )
    bench.add_argument("--json", action="store_true", help="print the report as JSON")
    bench.add_argument("--quick", action="store_true", help="short runs (smoke test)")
    bench.set_defaults(func=_cmd_bench)

    check = sub.add_parser(
        "config-check",
        help="validate a config file and print it with all defaults filled in",
        description="Validate a pipeline config against the schema and print the resolved "
        "configuration (defaults filled in) as YAML.",
    )
    check.add_argument("file", metavar="FILE", help="config file (YAML)")
    check.set_defaults(func=_cmd_config_check)

    rec = sub.add_parser(
        "record",
        help="write a Rerun recording (.rrd) of a result file",
        description="Write a Rerun recording with its layout (open it with `rerun OUT.rrd`): "
        "the animated walker and time series of a simulation, the gait-cycle comparison of "
        "scenarios, or the tracking runs of an exo file (kneeexo.recording).",
    )
    rsub = rec.add_subparsers(dest="kind", metavar="KIND", parser_class=_Parser)
    rsub.required = True
    r_sc = rsub.add_parser("scenario", help="walker, joint angles, moments and activations")
    r_sc.add_argument("file", metavar="IN.h5", help="simulation result")
    r_exo = rsub.add_parser("exo", help="desired vs actual hip and knee, per impedance set")
    r_exo.add_argument("file", metavar="IN.h5", help="exo tracking result (exo-track --out)")
    r_cmp = rsub.add_parser("compare", help="normal vs impaired gaits over the gait cycle")
    r_cmp.add_argument("normal", metavar="NORMAL.h5", help="simulation of the normal gait")
    r_cmp.add_argument("impaired", metavar="IMPAIRED.h5", nargs="+",
                       help="simulations of impaired scenarios")
    for p in (r_sc, r_exo, r_cmp):
        p.add_argument("--out", metavar="OUT.rrd", required=True, help="recording to write")
    rec.set_defaults(func=_cmd_record)

    exp = sub.add_parser(
        "export",
        help="write a result in another tool's formats",
        description="Write a simulation result in another tool's file formats.",
    )
    esub = exp.add_subparsers(dest="format", metavar="FORMAT", parser_class=_Parser)
    esub.required = True
    e_os = esub.add_parser(
        "opensim",
        help="the scenario's model (.osim), motion (.mot), states, muscles, moments and GRF "
        "(.sto)",
        description="Write the OpenSim files of a simulation result into DIR: the source "
        "OpenSim model with the result's muscle changes (.osim), the motion in degrees (.mot), "
        "and the states, muscle quantities, joint moments and ground reaction forces as "
        "Storage files (.sto); kneeexo.io.opensim_files documents each file.",
    )
    e_os.add_argument("file", metavar="FILE.h5", help="simulation result")
    e_os.add_argument("--out", metavar="DIR", required=True, help="folder to write into")
    e_os.add_argument("--source", metavar="MODEL.osim",
                      help="OpenSim model to start from (default: the packaged source model of "
                      "the result's model)")
    exp.set_defaults(func=_cmd_export)
    return parser


def _one_line(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.filename is not None and exc.strerror:
        text = f"{exc.filename}: {exc.strerror}"
    else:
        text = str(exc) or type(exc).__name__
    return " ".join(text.split())


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``kneeexo`` command; returns the exit status (0 success, 2 user error)."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    try:
        args = _parser().parse_args(args_list)
        return int(args.func(args, args_list))
    except (UsageError, *USER_ERRORS) as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except BrokenPipeError:
        # the reader closed the pipe (`kneeexo scenarios | head`): not an error; keep Python
        # from complaining again when it flushes stdout at exit
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
