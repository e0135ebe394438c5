# Exoskeleton tracking of each scenario's predicted gait with the three impedance sets (the
# paper's Fig. 12), the rehabilitation stages of each impaired scenario (its gait blended
# toward the normal one, stage by stage), and the summary tables over scenarios.

EXO_CONFIG = project_file("config/exo.yaml")


rule exo_track:
    """The two-link exoskeleton tracks the mean steady stride of a scenario's gait once per
    impedance set of config/exo.yaml (disturbance at 35-40 % of every cycle): tracking runs
    (HDF5), metrics (JSON) and the knee tracking figure."""
    input:
        sim=results("scenarios", "{scenario}.h5"),
        config=EXO_CONFIG,
    output:
        tracking=results("exo", "{scenario}.h5"),
        metrics=results("exo", "{scenario}.json"),
        png=report(results("exo", "{scenario}_fig12.png"), caption="../report/fig12.rst",
                   category="Exoskeleton", subcategory="{scenario}"),
        svg=results("exo", "{scenario}_fig12.svg"),
    params:
        figure_stem=lambda wc: results("exo", f"{wc.scenario}_fig12"),
    log:
        results("logs", "exo", "{scenario}.log"),
    benchmark:
        results("benchmarks", "exo", "{scenario}.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    run:
        with job_log(log[0]):
            exo_track_job(input, output, params, wildcards, rule)


rule exo_summary:
    """Tracking metrics of every scenario x impedance set in one table."""
    input:
        metrics=expand(results("exo", "{scenario}.json"), scenario=scenario_names()),
    output:
        summary=report(results("exo", "summary.csv"), caption="../report/exo.rst",
                       category="Exoskeleton"),
    log:
        results("logs", "exo", "summary.log"),
    benchmark:
        results("benchmarks", "exo", "summary.tsv")
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    run:
        with job_log(log[0]):
            exo_summary_job(input, output)


rule exo_stages:
    """The rehabilitation stages of config/exo.yaml on an impaired scenario's gait: each
    stage's impedance tracks the blend of the scenario's predicted gait and the normal
    scenario's (kneeexo/exo/schedule.py): stage runs (HDF5), metrics (JSON) and figure."""
    input:
        sim=results("scenarios", "{scenario}.h5"),
        normal=results("scenarios", "normal.h5"),
        config=EXO_CONFIG,
    output:
        tracking=results("exo", "stages", "{scenario}.h5"),
        metrics=results("exo", "stages", "{scenario}.json"),
        png=report(results("exo", "stages", "{scenario}.png"),
                   caption="../report/exo_stages_fig.rst", category="Exoskeleton",
                   subcategory="rehabilitation stages"),
        svg=results("exo", "stages", "{scenario}.svg"),
    params:
        figure_stem=lambda wc: results("exo", "stages", wc.scenario),
    log:
        results("logs", "exo", "stages", "{scenario}.log"),
    benchmark:
        results("benchmarks", "exo", "stages", "{scenario}.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    run:
        from kneeexo.exo.pipeline import exo_stages_step

        with job_log(log[0]):
            exo_stages_step(input.sim, input.normal, input.config, scenario=wildcards.scenario,
                            out=output.tracking, json_out=output.metrics,
                            figure_stem=params.figure_stem, command=["snakemake", f"rule {rule}"])


rule exo_stages_summary:
    """Stage metrics of every impaired scenario x rehabilitation stage in one table."""
    input:
        metrics=expand(results("exo", "stages", "{scenario}.json"), scenario=IMPAIRED),
    output:
        summary=report(results("exo", "stages.csv"), caption="../report/exo_stages.rst",
                       category="Exoskeleton"),
    log:
        results("logs", "exo", "stages_summary.log"),
    benchmark:
        results("benchmarks", "exo", "stages_summary.tsv")
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    run:
        from kneeexo.exo.pipeline import exo_stages_summary

        with job_log(log[0]):
            exo_stages_summary(dict(zip(IMPAIRED, input.metrics)), output.summary)
