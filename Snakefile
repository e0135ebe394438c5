# kneeexo pipeline: `snakemake -j2` builds every result in rule all.
# One .smk per stage in workflow/rules/; the config schema is workflow/schemas/config.schema.yaml.


configfile: "config/config.yaml"


include: "workflow/rules/common.smk"
include: "workflow/rules/simulate.smk"


rule all:
    input:
        passive_drop_result(),
    default_target: True
