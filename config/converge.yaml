# Converging profile of the same DAG: the normal gaits (self-selected and prescribed speeds)
# also run to their plateau (or 3000 generations), refining at the small step size that
# docs/convergence.md measured as the fastest from a warm start (the impaired scenarios do so
# in the default config already):
#   snakemake -j2 --configfile config/converge.yaml
# The prescribed-speed gaits then improve on their shipped parameters (normal_1p0: 6.22 to
# 5.05 in 600 generations) but take longer. Results go to their own folder.
results_dir: results_converge
optimization:
  sigma0: 0.1
  max_generations: 3000
