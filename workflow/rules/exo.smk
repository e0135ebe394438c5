# Exoskeleton tracking of each scenario's predicted gait with the three impedance sets (the
# paper's Fig. 12), the rehabilitation stages of each impaired scenario (its gait blended
# toward the normal one, stage by stage), and the summary tables over scenarios.

from kneeexo.exo.pipeline import (
    exo_stages_step,
    exo_stages_summary,
    exo_summary,
    exo_track_step,
)

EXO_CONFIG = project_file("config/exo.yaml", [PROJECT])


rule exo_track:
    """The two-link exoskeleton tracks the mean steady stride of a scenario's gait once per
    impedance set of config/exo.yaml (disturbance at 35-40 % of every cycle): tracking runs
    (HDF5), metrics (JSON) and the knee tracking figure."""
    input:
        sim=LAYOUT.scenario("{scenario}"),
        config=EXO_CONFIG,
    output:
        tracking=LAYOUT.exo("{scenario}.h5"),
        metrics=LAYOUT.exo("{scenario}.json"),
        png=report(LAYOUT.exo("{scenario}_fig12.png"), caption="../report/fig12.rst",
                   category="Exoskeleton", subcategory="{scenario}"),
        svg=LAYOUT.exo("{scenario}_fig12.svg"),
    params:
        figure_stem=lambda wc: LAYOUT.exo(f"{wc.scenario}_fig12"),
    log:
        LAYOUT.log("exo", "{scenario}"),
    benchmark:
        LAYOUT.benchmark("exo", "{scenario}")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    run:
        logged(log[0], exo_track_step, input.sim, input.config, scenario=wildcards.scenario,
                       out=output.tracking, json_out=output.metrics,
                       figure_stem=params.figure_stem, command=command(rule))


rule exo_summary:
    """Tracking metrics of every scenario x impedance set in one table."""
    input:
        metrics=expand(LAYOUT.exo("{scenario}.json"), scenario=scenario_names()),
    output:
        summary=report(LAYOUT.exo("summary.csv"), caption="../report/exo.rst",
                       category="Exoskeleton"),
    log:
        LAYOUT.log("exo", "summary"),
    benchmark:
        LAYOUT.benchmark("exo", "summary")
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    run:
        logged(log[0], exo_summary, dict(zip(scenario_names(), input.metrics)), output.summary)


rule exo_stages:
    """The rehabilitation stages of config/exo.yaml on an impaired scenario's gait: each
    stage's impedance tracks the blend of the scenario's predicted gait and the normal
    scenario's (kneeexo/exo/schedule.py): stage runs (HDF5), metrics (JSON) and figure."""
    input:
        sim=LAYOUT.scenario("{scenario}"),
        normal=LAYOUT.scenario("normal"),
        config=EXO_CONFIG,
    output:
        tracking=LAYOUT.exo("stages/{scenario}.h5"),
        metrics=LAYOUT.exo("stages/{scenario}.json"),
        png=report(LAYOUT.exo("stages/{scenario}.png"),
                   caption="../report/exo_stages_fig.rst", category="Exoskeleton",
                   subcategory="rehabilitation stages"),
        svg=LAYOUT.exo("stages/{scenario}.svg"),
    params:
        figure_stem=lambda wc: LAYOUT.exo(f"stages/{wc.scenario}"),
    log:
        LAYOUT.log("exo", "stages", "{scenario}"),
    benchmark:
        LAYOUT.benchmark("exo", "stages", "{scenario}")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    run:
        logged(log[0], exo_stages_step, input.sim, input.normal, input.config, scenario=wildcards.scenario,
                        out=output.tracking, json_out=output.metrics,
                        figure_stem=params.figure_stem, command=command(rule))


rule exo_stages_summary:
    """Stage metrics of every impaired scenario x rehabilitation stage in one table."""
    input:
        metrics=expand(LAYOUT.exo("stages/{scenario}.json"), scenario=IMPAIRED),
    output:
        summary=report(LAYOUT.exo("stages.csv"), caption="../report/exo_stages.rst",
                       category="Exoskeleton"),
    log:
        LAYOUT.log("exo", "stages_summary"),
    benchmark:
        LAYOUT.benchmark("exo", "stages_summary")
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    run:
        logged(log[0], exo_stages_summary, dict(zip(IMPAIRED, input.metrics)), output.summary)
