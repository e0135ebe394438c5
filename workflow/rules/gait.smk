# Gait optimization of the normal scenario (self-selected and prescribed speeds), its gait
# summary and the comparison with normative gait (the paper's Fig. 7).

rule optimize_normal:
    """CMA-ES re-optimization of the normal gait (self-selected speed) from the shipped
    parameters; checkpoints in the run folder (not a Snakemake output, so an interrupted job
    resumes instead of restarting); publishes the best gait and parameters."""
    input:
        init=shipped_params("normal", "self"),
    output:
        sim=results("scenarios", "normal.h5"),
        par=results("params", "normal.par"),
    params:
        run_dir=results("optim", "normal"),
        speed="self",
    log:
        results("logs", "optimize", "normal.log"),
    benchmark:
        results("benchmarks", "optimize", "normal.tsv")
    priority: NORMAL_PRIORITY
    threads: int(config["optimization"]["workers"])
    resources:
        mem_mb=2000,
        runtime=60,
    run:
        optimize_job(input, output, params, log, threads, rule)


rule optimize_normal_speed:
    """The same at a prescribed speed (0.6, 1.0, 1.4 m/s; the paper's Fig. 7)."""
    input:
        init=lambda wc: shipped_params("normal", wc.speed),
    output:
        sim=results("speeds", "normal_{speed}.h5"),
        par=results("params", "normal_{speed}.par"),
    params:
        run_dir=lambda wc: results("optim", f"normal_{wc.speed}"),
        speed=lambda wc: speed_value(wc.speed),
    log:
        results("logs", "optimize", "normal_{speed}.log"),
    benchmark:
        results("benchmarks", "optimize", "normal_{speed}.tsv")
    # one core: runs next to the study's last, long impaired optimizations instead of
    # waiting for both cores (the result does not depend on the number of workers)
    threads: 1
    resources:
        mem_mb=2000,
        runtime=60,
    run:
        optimize_job(input, output, params, log, threads, rule)


rule gait_summary:
    """Steady-stride mean curves, speed and phase windows of a simulated gait (JSON)."""
    input:
        sim=results("{kind}", "{name}.h5"),
    output:
        summary=results("gait", "{kind}", "{name}.json"),
    log:
        results("logs", "gait", "{kind}", "{name}.log"),
    benchmark:
        results("benchmarks", "gait", "{kind}", "{name}.tsv")
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    run:
        gait_summary_job(input, output, log)


rule normal_gait_figure:
    """Hip, knee and ankle angles of the normal gait at the four speeds over the normative
    bands of their speed groups (the paper's Fig. 7), and the correlation table."""
    input:
        sims=normal_speed_results(),
    output:
        png=report(results("figures", "fig7_normal_gait.png"), caption="../report/fig7.rst",
                   category="Normal gait"),
        svg=results("figures", "fig7_normal_gait.svg"),
        validation=results("gait", "normal_validation.json"),
    log:
        results("logs", "gait", "normal_gait_figure.log"),
    benchmark:
        results("benchmarks", "gait", "normal_gait_figure.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    run:
        normal_gait_figure_job(input, output, log)
