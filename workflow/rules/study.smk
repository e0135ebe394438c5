# The impairment study: one optimization per impaired scenario (warm-started from its parent,
# impairment locked), optional replicates with derived seeds, and the sensitivity table.

from kneeexo.pipeline import optimize_step, scenario_summary_step, sensitivity_step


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
        sim=LAYOUT.scenario("{impaired}"),
        par=LAYOUT.params("{impaired}"),
    params:
        run_dir=lambda wc: LAYOUT.run_dir(wc.impaired),
        changes=lambda wc: STUDY[wc.impaired].changes,
        replicate=1,
    log:
        LAYOUT.log("optimize", "{impaired}"),
    benchmark:
        LAYOUT.benchmark("optimize", "{impaired}")
    priority: lambda wc: study_priority(wc.impaired)
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    run:
        logged(log[0], optimize_step, config, wildcards.impaired, "self", input.init,
               params.run_dir, output.sim, output.par, threads=threads,
               muscle_changes=params.changes, replicate=params.replicate, command=command(rule))


rule optimize_replicate:
    """Replicate k >= 2 of a scenario (config scenarios.seeds): the same optimization with the
    seed kneeexo.scenarios.scenario_seed(seed, scenario, k)."""
    input:
        init=lambda wc: warm_start(wc.scenario),
    output:
        sim=LAYOUT.replicate("{scenario}", "{replicate}"),
        par=LAYOUT.replicate_params("{scenario}", "{replicate}"),
    params:
        run_dir=lambda wc: LAYOUT.run_dir(f"{wc.scenario}_seed{wc.replicate}"),
        changes=lambda wc: STUDY[wc.scenario].changes,
        replicate=lambda wc: int(wc.replicate),
    log:
        LAYOUT.log("optimize", "{scenario}_seed{replicate}"),
    benchmark:
        LAYOUT.benchmark("optimize", "{scenario}_seed{replicate}")
    priority: lambda wc: study_priority(wc.scenario)
    threads: 1
    resources:
        mem_mb=1500,
        runtime=60,
    run:
        logged(log[0], optimize_step, config, wildcards.scenario, "self", input.init,
               params.run_dir, output.sim, output.par, threads=threads,
               muscle_changes=params.changes, replicate=params.replicate, command=command(rule))


rule sensitivity_table:
    """The paper's Table 2 (tidy CSV, Markdown, HTML heatmap) and Figs. 8, 9 and 11, from the
    scenario HDF5 files alone (the same as `kneeexo table`)."""
    input:
        sims=study_results(),
    output:
        csv=LAYOUT.sensitivity("table2.csv"),
        md=LAYOUT.sensitivity("table2.md"),
        html=report(LAYOUT.sensitivity("table2.html"), caption="../report/table2.rst",
                    category="Sensitivity (Table 2)"),
        fig8=report(LAYOUT.sensitivity("fig8_contracture.png"),
                    caption="../report/fig8.rst", category="Sensitivity (Table 2)"),
        fig9=report(LAYOUT.sensitivity("fig9_weakness.png"),
                    caption="../report/fig8.rst", category="Sensitivity (Table 2)"),
        fig11=report(LAYOUT.sensitivity("fig11_activation.png"),
                     caption="../report/fig11.rst", category="Sensitivity (Table 2)"),
        svgs=expand(LAYOUT.sensitivity("{fig}.svg"),
                    fig=["fig8_contracture", "fig9_weakness", "fig11_activation"]),
    log:
        LAYOUT.log("sensitivity", "table2"),
    benchmark:
        LAYOUT.benchmark("sensitivity", "table2")
    threads: 1
    resources:
        mem_mb=2000,
        runtime=10,
    run:
        logged(log[0], sensitivity_step, config, LAYOUT.root, LAYOUT.sensitivity(), config_source())


rule scenario_summary:
    """Key numbers per scenario and replicate (speed, walking duration, objective,
    convergence) from the result files: CSV and Markdown."""
    input:
        sims=study_results(),
    output:
        csv=report(LAYOUT.path("study", "scenarios.csv"), caption="../report/scenarios.rst",
                   category="Study"),
        md=LAYOUT.path("study", "scenarios.md"),
    log:
        LAYOUT.log("study", "scenarios"),
    benchmark:
        LAYOUT.benchmark("study", "scenarios")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    run:
        logged(log[0], scenario_summary_step, config, LAYOUT.root, output.csv, output.md, config_source())
