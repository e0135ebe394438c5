# Forward simulations (no optimization): smoke runs of the engine.

from kneeexo.pipeline import simulate_to_file

rule passive_drop:
    """Two seconds of the walker under a constant 5 % excitation of every muscle; the run
    ends early (status "fell") once the centre of mass drops below the configured fraction
    of its initial height."""
    input:
        model=config["model"]["file"],
    output:
        sim=LAYOUT.path("simulations", "passive_drop.h5"),
    params:
        duration_s=2.0,
        excitation=0.05,
    log:
        LAYOUT.log("simulate", "passive_drop"),
    benchmark:
        LAYOUT.benchmark("simulate", "passive_drop")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    run:
        logged(log[0], simulate_to_file, config, output.sim, model_file=input.model,
                         duration_s=params.duration_s, excitation=params.excitation,
                         command=command(rule), source=config_source())
