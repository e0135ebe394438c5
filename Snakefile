# kneeexo pipeline: `snakemake -j2` builds every result in rule all.
# One .smk per stage in workflow/rules/; the config schema is workflow/schemas/config.schema.yaml.


import os


# Found from the Snakefile's folder, so that a study can run in any working directory (-d).
configfile: os.path.join(workflow.basedir, "config", "config.yaml")


report: "workflow/report/workflow.rst"


include: "workflow/rules/common.smk"
include: "workflow/rules/simulate.smk"
include: "workflow/rules/gait.smk"
include: "workflow/rules/exo.smk"
include: "workflow/rules/study.smk"
include: "workflow/rules/record.smk"
include: "workflow/rules/export.smk"


rule all:
    input:
        passive_drop_result(),
        results("figures", "fig7_normal_gait.png"),
        results("gait", "scenarios", "normal.json"),
        expand(results("gait", "speeds", "normal_{speed}.json"), speed=SPEEDS[1:]),
        results("exo", "summary.csv"),
        expand(results("exo", "{scenario}_fig12.png"), scenario=scenario_names()),
        expand(results("gait", "scenarios", "{scenario}.json"), scenario=scenario_names()),
        rules.sensitivity_table.output,
        all_recordings(),
        rules.scenario_summary.output,
        opensim_exports(),
    default_target: True
