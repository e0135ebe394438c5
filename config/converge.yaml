# Converging profile of the same DAG: every optimization runs to its plateau (or 3000
# generations), the normal gaits too, all refining at the small step size that
# docs/convergence.md measured as the fastest from a warm start:
#   snakemake -j2 --configfile config/converge.yaml
# It takes hours on a 2-core machine (bfsh_contracture_severe was still improving after 1061
# generations, 10 min on one core), so it suits an overnight run or a cluster
# (workflow/profiles/slurm). Results go to their own folder; the default study stays as it is.
results_dir: results_converge
optimization:
  sigma0: 0.1
  max_generations: 3000
scenarios:
  sigma0: 0.1
  explore_after: 50
