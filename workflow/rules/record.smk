# Rerun recordings (.rrd) of every scenario, of its exoskeleton tracking, and one comparison
# per impaired muscle (normal against its six scenarios). Open with `rerun FILE.rrd`.


wildcard_constraints:
    muscle="|".join(STUDY_MUSCLES) or "(?!)",


rule record_scenario:
    """The walker (segments, muscles coloured by activation, contact, GRF, controller state)
    and its joint angle, moment and activation curves over time."""
    input:
        sim=results("scenarios", "{scenario}.h5"),
    output:
        rrd=results("recordings", "{scenario}.rrd"),
    log:
        results("logs", "record", "{scenario}.log"),
    benchmark:
        results("benchmarks", "record", "{scenario}.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    run:
        record_job("scenario", [input.sim], output.rrd, log)


rule record_exo:
    """Desired and actual knee and hip angles and torques of the three impedance sets, the
    disturbance window marked."""
    input:
        tracking=results("exo", "{scenario}.h5"),
    output:
        rrd=results("recordings", "{scenario}_exo.rrd"),
    log:
        results("logs", "record", "{scenario}_exo.log"),
    benchmark:
        results("benchmarks", "record", "{scenario}_exo.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    run:
        record_job("exo", [input.tracking], output.rrd, log)


rule record_comparison:
    """Normal against each impaired scenario of one muscle: knee angle and moment over the
    gait cycle overlaid, the walkers side by side."""
    input:
        normal=results("scenarios", "normal.h5"),
        impaired=lambda wc: [results("scenarios", f"{n}.h5") for n in muscle_scenarios(wc.muscle)],
    output:
        rrd=results("recordings", "compare_{muscle}.rrd"),
    log:
        results("logs", "record", "compare_{muscle}.log"),
    benchmark:
        results("benchmarks", "record", "compare_{muscle}.tsv")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    run:
        record_job("compare", [input.normal, *input.impaired], output.rrd, log,
                   names=muscle_scenarios(wildcards.muscle))

