# Exoskeleton tracking of each scenario's predicted gait with the three impedance sets (the
# paper's Fig. 12), and the summary table over scenarios.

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
