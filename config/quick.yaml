# Tiny-budget profile of the same DAG, for CI and smoke tests:
#   snakemake -j2 --configfile config/quick.yaml
# Same rules and outputs as the default config; only the budgets shrink (2 generations of 6
# evaluations per optimization, 6 s gaits, 2 starts per scenario, the hamstrings' scenarios
# only), so its numbers are not study results.
optimization:
  duration_s: 6.0
  popsize: 6
  max_generations: 2
  sigma0: 0.3
  workers: 2
  # 6 walks per generation hardly fill a block of lanes, and the scalar engine needs no
  # population-loop compile (3-4 min); the walks are the same bit for bit either way
  engine: scalar
simulation:
  duration_s: 6.0
scenarios:
  # one muscle's 6 scenarios: every rule and file kind of the study, a third of its jobs
  muscles: [hamstrings]
  max_generations: 2
  starts: 2
  normal_starts: 2
exo_loop:
  scenarios: [hams_weakness_mild]
  max_generations: 2
