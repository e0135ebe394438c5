# Short profile of the same DAG: the whole study (19 scenarios, the normal gait at three
# prescribed speeds, Table 2, the exoskeleton, recordings) on a 2-core machine in 54 min
# (README: a fresh clone, alone on the 2 cores); the default config takes about 4.5 hours
# (8.3 core-hours of optimization in two runs of it):
#   snakemake -j2 --configfile config/short.yaml
# 2 starts per scenario instead of 4 (every cell still gets a robustness figure, from 2
# starts), and budgets that cap the optimizations before most reach their plateau: each
# stopped by a cap records stop_reason "generation budget" in results/study/scenarios.csv, so
# its cells are the best gait found in that budget, not a converged prediction.
scenarios:
  starts: 2
  normal_starts: 2
  max_generations: 250
optimization:
  max_generations: 300
