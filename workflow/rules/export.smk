# OpenSim files of every scenario (`kneeexo export opensim`, kneeexo.io.opensim_files): the
# scenario's model (the source .osim with its muscle changes), its motion (.mot) and its states,
# muscle quantities, joint moments and ground reaction forces (.sto), to open in OpenSim.

from kneeexo.io import opensim_files


rule export_opensim:
    """The OpenSim files of one scenario's optimized gait, in results/opensim/<scenario>/."""
    input:
        sim=LAYOUT.scenario("{scenario}"),
    output:
        **{kind: LAYOUT.path("opensim", "{scenario}", f"{{scenario}}{suffix}")
           for kind, suffix in opensim_files.FILE_SUFFIXES.items()},
    log:
        LAYOUT.log("export", "opensim_{scenario}"),
    benchmark:
        LAYOUT.benchmark("export", "opensim_{scenario}")
    threads: 1
    resources:
        mem_mb=500,
        runtime=5,
    run:
        logged(log[0], opensim_files.export_opensim, input.sim, os.path.dirname(output.model))


rule opensim:
    """Target: the OpenSim files of every scenario (`snakemake -j2 opensim`)."""
    input:
        opensim_exports(),
