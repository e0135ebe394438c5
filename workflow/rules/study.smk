# The impairment study: one optimization per impaired scenario (warm-started from its parent,
# impairment locked), optional replicates with derived seeds, and the sensitivity table.


wildcard_constraints:
    impaired="|".join(IMPAIRED) or "(?!)",
    replicate="[0-9]+",


rule optimize_impaired:
    """CMA-ES optimization of an impaired scenario at self-selected speed, from the optimized
    parameters of its parent (normal, or the previous severity with scenarios.chain);
    resumable from the checkpoints of its run folder."""
    input:
        init=lambda wc: warm_start(wc.impaired),
    output:
        sim=results("scenarios", "{impaired}.h5"),
        par=results("params", "{impaired}.par"),
    params:
        run_dir=lambda wc: results("optim", wc.impaired),
        replicate=1,
    log:
        results("logs", "optimize", "{impaired}.log"),
    benchmark:
        results("benchmarks", "optimize", "{impaired}.tsv")
    priority: lambda wc: study_priority(wc.impaired)
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    run:
        scenario_optimize_job(input, output, params, log, threads, rule, wildcards.impaired)


rule optimize_replicate:
    """Replicate k >= 2 of a scenario (config scenarios.seeds): the same optimization with the
    seed kneeexo.scenarios.scenario_seed(seed, scenario, k)."""
    input:
        init=lambda wc: warm_start(wc.scenario),
    output:
        sim=results("replicates", "{scenario}_seed{replicate}.h5"),
        par=results("params", "{scenario}_seed{replicate}.par"),
    params:
        run_dir=lambda wc: results("optim", f"{wc.scenario}_seed{wc.replicate}"),
        replicate=lambda wc: int(wc.replicate),
    log:
        results("logs", "optimize", "{scenario}_seed{replicate}.log"),
    benchmark:
        results("benchmarks", "optimize", "{scenario}_seed{replicate}.tsv")
    priority: lambda wc: study_priority(wc.scenario)
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    run:
        scenario_optimize_job(input, output, params, log, threads, rule, wildcards.scenario)


rule sensitivity_table:
    """The paper's Table 2 (tidy CSV, Markdown, HTML heatmap) and Figs. 8, 9 and 11, from the
    scenario HDF5 files alone (the same as `kneeexo table`)."""
    input:
        sims=study_results(),
    output:
        csv=results("sensitivity", "table2.csv"),
        md=results("sensitivity", "table2.md"),
        html=report(results("sensitivity", "table2.html"), caption="../report/table2.rst",
                    category="Sensitivity (Table 2)"),
        fig8=report(results("sensitivity", "fig8_contracture.png"),
                    caption="../report/fig8.rst", category="Sensitivity (Table 2)"),
        fig9=report(results("sensitivity", "fig9_weakness.png"),
                    caption="../report/fig8.rst", category="Sensitivity (Table 2)"),
        fig11=report(results("sensitivity", "fig11_activation.png"),
                     caption="../report/fig11.rst", category="Sensitivity (Table 2)"),
        svgs=expand(results("sensitivity", "{fig}.svg"),
                    fig=["fig8_contracture", "fig9_weakness", "fig11_activation"]),
    log:
        results("logs", "sensitivity", "table2.log"),
    benchmark:
        results("benchmarks", "sensitivity", "table2.tsv")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    run:
        sensitivity_job(output, log)


rule scenario_summary:
    """Key numbers per scenario and replicate (speed, walking duration, objective,
    convergence) from the result files: CSV and Markdown."""
    input:
        sims=study_results(),
    output:
        csv=report(results("study", "scenarios.csv"), caption="../report/scenarios.rst",
                   category="Study"),
        md=results("study", "scenarios.md"),
    log:
        results("logs", "study", "scenarios.log"),
    benchmark:
        results("benchmarks", "study", "scenarios.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    run:
        scenario_summary_job(output, log)
