# Rerun recordings (.rrd) of every scenario, of its exoskeleton tracking, and one comparison
# per impaired muscle (normal against its six scenarios). Open with `rerun FILE.rrd`.

from kneeexo.pipeline import record_step


wildcard_constraints:
    muscle="|".join(STUDY_MUSCLES) or "(?!)",


rule record_scenario:
    """The walker (segments, muscles coloured by activation, contact, GRF, controller state)
    and its joint angle, moment and activation curves over time."""
    input:
        sim=LAYOUT.scenario("{scenario}"),
    output:
        rrd=LAYOUT.recording("{scenario}"),
    log:
        LAYOUT.log("record", "{scenario}"),
    benchmark:
        LAYOUT.benchmark("record", "{scenario}")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    run:
        logged(log[0], record_step, "scenario", [input.sim], output.rrd)


rule record_exo:
    """Desired and actual knee and hip angles and torques of the three impedance sets, the
    disturbance window marked."""
    input:
        tracking=LAYOUT.exo("{scenario}.h5"),
    output:
        rrd=LAYOUT.recording("{scenario}_exo"),
    log:
        LAYOUT.log("record", "{scenario}_exo"),
    benchmark:
        LAYOUT.benchmark("record", "{scenario}_exo")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=5,
    run:
        logged(log[0], record_step, "exo", [input.tracking], output.rrd)


rule record_comparison:
    """Normal against each impaired scenario of one muscle: knee angle and moment over the
    gait cycle overlaid, the walkers side by side."""
    input:
        normal=LAYOUT.scenario("normal"),
        impaired=lambda wc: [LAYOUT.scenario(f"{n}") for n in muscle_scenarios(wc.muscle)],
    output:
        rrd=LAYOUT.recording("compare_{muscle}"),
    log:
        LAYOUT.log("record", "compare_{muscle}"),
    benchmark:
        LAYOUT.benchmark("record", "compare_{muscle}")
    threads: 1
    resources:
        mem_mb=1500,
        runtime=5,
    run:
        logged(log[0], record_step, "compare", [input.normal, *input.impaired], output.rrd,
                    names=muscle_scenarios(wildcards.muscle))

