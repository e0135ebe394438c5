# Forward simulations (no optimization): smoke runs of the engine.

rule passive_drop:
    """Two seconds of the walker under a constant 5 % excitation of every muscle; the run
    ends early (status "fell") once the centre of mass drops below the configured fraction
    of its initial height."""
    input:
        model=config["model"]["file"],
    output:
        sim=passive_drop_result(),
    params:
        duration_s=2.0,
        excitation=0.05,
    log:
        results("logs", "simulate", "passive_drop.log"),
    benchmark:
        results("benchmarks", "simulate", "passive_drop.tsv")
    threads: 1
    resources:
        mem_mb=1000,
        runtime=10,
    run:
        open_loop_simulation(input, output, params, log, rule)
