# Config validation, wildcard constraints and helpers shared by every rule file.

import contextlib
import traceback
from pathlib import Path

from snakemake.exceptions import WorkflowError

from kneeexo.cli import simulate_to_file
from kneeexo.config import validate_config


def config_source():
    """Where the config came from, for error messages: its files, and --config if given."""
    sources = [str(f) for f in workflow.configfiles]
    if getattr(getattr(workflow, "config_settings", None), "config", None):
        sources.append("--config")
    return " + ".join(sources) or "config"


# Validate the merged config (config files + --config overrides) and fill in every default.
config.update(validate_config(config, config_source()))

# The project's own files (model, controller, shipped parameters, exo config) are found from
# the Snakefile's folder, so that a study can run in any working directory
# (`snakemake -s kneeexo/Snakefile -d study1`) without copying them.
PROJECT = Path(workflow.basedir)


def project_file(path):
    """A config path: as given if absolute or present in the working directory, else the
    project's file of that relative name."""
    p = Path(path)
    return str(p) if p.is_absolute() or p.exists() else str(PROJECT / p)


config["model"]["file"] = project_file(config["model"]["file"])
for _key in ("controller", "init"):
    config["optimization"][_key] = project_file(config["optimization"][_key])

RESULTS = config["results_dir"]


wildcard_constraints:
    name="[a-z0-9_]+",
    scenario="[a-z0-9_]+",


def results(*parts):
    """A path under the configured results directory."""
    return "/".join([RESULTS, *parts])


# Speed conditions of the normal gait: self-selected and the paper's prescribed speeds.
SPEEDS = ["self", "0p6", "1p0", "1p4"]


wildcard_constraints:
    speed="[0-9]p[0-9]",
    kind="scenarios|speeds",


def normal_speed_results():
    """Result files of the normal gait at each speed condition, in SPEEDS order."""
    return [results("scenarios", "normal.h5")] + [
        results("speeds", f"normal_{s}.h5") for s in SPEEDS[1:]
    ]


def optimize_job(input, output, params, log, threads, rule):
    """Body of an optimization job: resumable CMA-ES, stderr and progress to the log."""
    import logging

    from kneeexo.optim.run import optimize_scenario

    with job_log(log[0]):
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s",
                            force=True)
        optimize_scenario(config_with_workers(threads), "normal", params.speed, input.init,
                          params.run_dir, output.sim, output.par,
                          command=["snakemake", f"rule {rule}"])


def speed_value(tag):
    """'self' or the prescribed speed in m/s of a speed tag (0p6 -> '0.6')."""
    return tag if tag == "self" else tag.replace("p", ".")


def shipped_params(scenario, speed):
    """The shipped optimized parameters a scenario's optimization starts from."""
    return project_file(f"config/params/{scenario}_{speed}.par")


def config_with_workers(threads):
    """The config with as many optimization workers as the job has threads."""
    cfg = dict(config)
    cfg["optimization"] = {**config["optimization"], "workers": max(1, int(threads))}
    return cfg


def gait_summary_job(input, output, log):
    with job_log(log[0]):
        write_gait_summary(input.sim, output.summary)


def normal_gait_figure_job(input, output, log):
    with job_log(log[0]):
        write_normal_gait_figure(dict(zip(SPEEDS, input.sims)), output.png, output.validation)


def write_gait_summary(sim, out):
    import json

    from kneeexo.analysis.gait import gait_summary
    from kneeexo.io.atomic import write_text_atomic

    write_text_atomic(out, json.dumps(gait_summary(sim), indent=1, allow_nan=False))


def write_normal_gait_figure(sims, png, validation):
    import json
    from pathlib import Path

    from kneeexo.analysis.figures import plot_gait_vs_normative
    from kneeexo.analysis.gait import gait_summary
    from kneeexo.analysis.validation import compare_with_normative
    from kneeexo.io.atomic import write_text_atomic

    summaries = {tag: gait_summary(path) for tag, path in sims.items()}
    plot_gait_vs_normative(summaries, str(Path(png).with_suffix("")))
    table = {tag: compare_with_normative(s, speed_group=None) for tag, s in summaries.items()}
    write_text_atomic(validation, json.dumps(table, indent=1, allow_nan=False))


def _resolve_study():
    from kneeexo.scenarios import ScenarioError
    from kneeexo.study import study_scenarios

    try:
        return study_scenarios(config, config_source())
    except ScenarioError as exc:
        raise WorkflowError(str(exc)) from None


# The study's scenarios (kneeexo.scenarios, config section `scenarios`): normal first.
STUDY = {s.name: s for s in _resolve_study()}
IMPAIRED = [name for name in STUDY if name != "normal"]
SEEDS = range(2, int(config["scenarios"]["seeds"]) + 1)  # replicates beyond the first
STUDY_MUSCLES = list(dict.fromkeys(s.muscle for s in STUDY.values() if s.muscle))


def muscle_scenarios(muscle):
    """The impaired scenarios of one muscle, in study order."""
    return [n for n, s in STUDY.items() if s.muscle == muscle]


def record_job(kind, inputs, rrd, log, names=None):
    """Body of a recording job (kneeexo.recording): one .rrd from the job's HDF5 inputs."""
    from kneeexo import recording

    with job_log(log[0]):
        if kind == "scenario":
            recording.record_scenario(inputs[0], rrd)
        elif kind == "exo":
            recording.record_exo(inputs[0], rrd)
        else:
            recording.record_comparison(inputs[0], dict(zip(names, inputs[1:])), rrd)


def scenario_names():
    """Every scenario of the study, normal first (results/scenarios/<name>.h5)."""
    return list(STUDY)


def replicate_results():
    """The result files of the replicates beyond the first (config scenarios.seeds)."""
    return [results("replicates", f"{n}_seed{k}.h5") for n in STUDY for k in SEEDS]


def study_results():
    """Every scenario result file the sensitivity table reads."""
    return [results("scenarios", f"{n}.h5") for n in STUDY] + replicate_results()


def warm_start(name, replicate=1):
    """The parameters a scenario's optimization starts from: the normal gait's own shipped
    parameters, or the optimized parameters of the scenario's parent (normal, or with
    scenarios.chain the previous severity)."""
    if name == "normal":
        return shipped_params("normal", "self")
    return results("params", f"{STUDY[name].parent}.par")


# Job order on a few cores (Snakemake runs the highest priority first): the normal gait,
# which every impaired scenario starts from, then the impaired optimizations, most severe
# first because those took the most generations to their plateau (docs/convergence.md), so
# the longest jobs do not start last and leave a core idle; everything else after them.
NORMAL_PRIORITY = 20


def study_priority(name):
    """Priority of an impaired scenario's optimization: 10 + the rank of its severity within
    its impairment (0 for the mildest factor)."""
    s = STUDY[name]
    factors = config["scenarios"][s.impairment]["factors"]
    return 10 + sorted(factors.values(), reverse=True).index(factors[s.severity])


def scenario_optimize_job(input, output, params, log, threads, rule, name):
    """Body of an impaired scenario's (or replicate's) optimization: the impairment locked in
    the model, warm start from its parent, the scenario's own derived seed."""
    import logging

    from kneeexo.optim.run import optimize_scenario
    from kneeexo.scenarios import scenario_seed

    seed = scenario_seed(int(config["seed"]), name, int(params.replicate))
    with job_log(log[0]):
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(message)s",
                            force=True)
        optimize_scenario(config_with_workers(threads), name, "self", input.init,
                          params.run_dir, output.sim, output.par,
                          command=["snakemake", f"rule {rule}"],
                          muscle_changes=STUDY[name].changes, seed=seed)


def scenario_summary_job(output, log):
    """Body of the scenario_summary job (kneeexo.study.scenario_table)."""
    from kneeexo.study import scenario_table, write_scenario_table

    with job_log(log[0]):
        write_scenario_table(scenario_table(config, RESULTS, config_source()), output.csv,
                             output.md)


def sensitivity_job(output, log):
    """Body of the sensitivity_table job: Table 2 and the study figures from the HDF5 files."""
    from pathlib import Path

    from kneeexo.study import build_table

    with job_log(log[0]):
        build_table(config, RESULTS, Path(output.csv).parent, source=config_source())


def exo_track_job(input, output, params, wildcards, rule):
    """Body of an exo_track job: the package's exo step with the rule's files (a fallen gait
    gives files that mark it as not tracked)."""
    from kneeexo.exo.pipeline import exo_track_step

    exo_track_step(
        input.sim,
        input.config,
        scenario=wildcards.scenario,
        out=output.tracking,
        json_out=output.metrics,
        figure_stem=params.figure_stem,
        command=["snakemake", f"rule {rule}"],
    )


def exo_summary_job(input, output):
    """Body of the exo_summary job: one table of the metrics JSON of every scenario."""
    from kneeexo.exo.pipeline import exo_summary

    exo_summary(dict(zip(scenario_names(), input.metrics)), output.summary)


def passive_drop_result():
    return results("simulations", "passive_drop.h5")


@contextlib.contextmanager
def job_log(path):
    """Send a job's stderr (warnings, and the traceback if it fails) to its log file,
    appended: a job resumed after an interruption keeps the progress lines of its first
    attempt, after a line marking the new one."""
    import datetime

    with open(path, "a") as stream, contextlib.redirect_stderr(stream):
        now = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        print(f"=== job started {now}", file=stream, flush=True)
        try:
            yield
        except BaseException:
            traceback.print_exc()
            raise


def open_loop_simulation(input, output, params, log, rule):
    """Body of a simulation job: a constant-excitation run of the package, stderr to the log."""
    with job_log(log[0]):
        simulate_to_file(
            config,
            output.sim,
            model_file=input.model,
            duration_s=params.duration_s,
            excitation=params.excitation,
            command=["snakemake", f"rule {rule}"],
            source=config_source(),
        )


def all_recordings():
    """Every recording the study makes: per scenario, per exo tracking, per muscle."""
    names = scenario_names()
    return (
        [results("recordings", f"{n}.rrd") for n in names]
        + [results("recordings", f"{n}_exo.rrd") for n in names]
        + [results("recordings", f"compare_{m}.rrd") for m in STUDY_MUSCLES]
    )
