# Short profile of the same DAG: the whole study (19 scenarios, the normal gait at three
# prescribed speeds, Table 2, the exoskeleton, recordings) on a 2-core machine in 1 h 55 min
# beside a second run on the same cores, so about an hour alone; the default config takes
# about 4.5 (README: projected from the starts of two runs of it):
#   snakemake -j2 --configfile config/short.yaml
# 2 starts per scenario instead of 4 (every cell still gets a robustness figure, from 2
# starts), and budgets that cap the optimizations before most reach their plateau: each
# stopped by a cap records stop_reason "generation budget" in results/study/scenarios.csv, so
# its cells are the best gait found in that budget, not a converged prediction.
scenarios:
  starts: 2
  max_generations: 250
optimization:
  max_generations: 300
