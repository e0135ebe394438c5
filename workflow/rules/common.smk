# Config validation, wildcard constraints and helpers shared by every rule file.

import contextlib
import traceback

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

RESULTS = config["results_dir"]


wildcard_constraints:
    name="[a-z0-9_]+",
    scenario="[a-z0-9_]+",


def results(*parts):
    """A path under the configured results directory."""
    return "/".join([RESULTS, *parts])


def passive_drop_result():
    return results("simulations", "passive_drop.h5")


@contextlib.contextmanager
def job_log(path):
    """Send a job's stderr (warnings, and the traceback if it fails) to its log file."""
    with open(path, "w") as stream, contextlib.redirect_stderr(stream):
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
