# Default configuration of the kneeexo pipeline.
# Every key is described (with its accepted range) in workflow/schemas/config.schema.yaml;
# unknown keys are errors. Override single keys with `snakemake --config key=value`.

model:
  # Musculoskeletal model file (Ong et al. 2019: planar, 9 DOF, 18 muscles).
  file: config/model/ong2019.yaml

simulation:
  # Simulated time of one run [s], > 0.
  duration_s: 10.0
  # Integration steps per second [Hz], integer >= 100 (the paper: h = 1/2400 s).
  step_hz: 2400
  # Samples per second written to result files [Hz], integer >= 1.
  record_hz: 100
  # Fallen when the centre-of-mass height drops below this fraction of its initial value (0..1).
  fall_height_fraction: 0.85

# Random seed, integer >= 1 (cma reads 0 as "seed from the clock").
seed: 20261213

# Directory for all outputs (HDF5 results, tables, figures, recordings).
results_dir: results

optimization:
  # Controller structure (reflex laws per muscle and gait state).
  controller: config/controller/ong2019.yaml
  # Start of an optimization without --init: name value std lower upper per line (the
  # pipeline starts each normal-gait optimization from config/params/normal_<speed>.par).
  init: config/controller/ong2019_dr_best.par
  # Simulated time of each evaluation [s], > 0.
  duration_s: 10.0
  # Initial CMA-ES step size of the normal-gait optimizations in units of each parameter's
  # std, > 0 (0.3: re-optimization from the shipped parameters; 1.0 suits a start from
  # literature values). Impaired scenarios have their own (scenarios.sigma0).
  sigma0: 0.3
  # Population size, integer >= 0 (0: 4 + floor(3 ln n) = 17 for 90 parameters).
  popsize: 0
  # Generation budget of the normal optimizations, integer >= 1 (time per generation:
  # docs/convergence.md); runs stopped by it say stop_reason "generation budget" (see
  # results/study/). Impaired scenarios have their own (scenarios.max_generations).
  max_generations: 500
  # Plateau: stop when the best improved by less than plateau_tol (relative) in this many
  # generations, CMA-ES's step size did not grow over them, and it has contracted to at most
  # plateau_sigma (> 0) times the search's initial step size; a search whose step has not
  # contracted stops once its best has stalled for 3 times as many generations
  # (kneeexo.optim.cmaes; 0.5 from the default study's starts: docs/convergence.md).
  plateau_generations: 100
  plateau_tol: 0.001
  plateau_sigma: 0.5
  # Worker processes per optimization, integer >= 1.
  workers: 2
  # How a worker simulates its share of a generation: population (all stepped together in
  # one compiled loop, about twice as fast per core) or scalar (one walk after the other);
  # the same results either way, bit for bit.
  engine: population
  # Body weights on the feet at t = 0, >= 0.
  initial_load: 0.5

bench:
  # Simulated time of one benchmarked run [s], > 0.
  duration_s: 10.0
  # Timed repetitions, integer >= 5.
  repeats: 5
  # Untimed warm-up runs before timing, integer >= 1.
  warmup: 1

scenarios:
  # Impaired muscles, base names of the model without _r/_l (the paper: HAMS, GAS, BFSH).
  muscles: [hamstrings, gastroc, bifemsh]
  # Impaired legs: both | r | l (r or l: unilateral impairment).
  sides: both
  # Contracture: parameter scaled per severity, factors 0 < f <= 1 (the paper, section III).
  contracture:
    parameter: optimal_fiber_length
    factors: {mild: 0.85, moderate: 0.70, severe: 0.55}
  # Weakness: parameter scaled per severity, factors 0 < f <= 1 (the paper, section III).
  weakness:
    parameter: max_isometric_force
    factors: {mild: 0.25, moderate: 0.125, severe: 0.0625}
  # Independent starts per impaired scenario, integer >= 1: each its own job with its own seed
  # scenario_seed(seed, name, k) (kneeexo/starts.py, docs/table2.md). Impaired scenario:
  #   start 1: from its warm start (the parent's prediction: normal, or with chain the
  #            previous severity), step size sigma0
  #   start 2: from the normal gait's prediction, sigma0 (without chain: the same point as
  #            start 1, another seed)
  #   start 3, 5, ...: the warm start again, 4, 6, ...: the normal gait again, wide_sigma0
  # The prediction is the start with the lowest objective among those that walked the full
  # duration; the others give each Table 2 cell its robustness. (Replaces `seeds`.)
  starts: 4
  # Starts of the normal gait, integer >= 1, counted on their own: every one from its shipped
  # parameters at optimization.sigma0 (each has ended on the shipped gait in every measured
  # run), and a fixed count lets a finished study take more impaired starts (raise `starts`)
  # without re-running those it has.
  normal_starts: 4
  # Warm-start chain: moderate from mild, severe from moderate (false: all from normal).
  chain: false
  # Initial step size of each impaired optimization in stds, > 0: small, because its warm start
  # is an optimized, fragile gait (docs/convergence.md).
  sigma0: 0.1
  # Initial step size of starts 3, 4, ... in stds, > 0: wider, to search beyond the
  # neighbourhood of the starting point.
  wide_sigma0: 0.2
  # If none of its gaits has walked the full duration after this many generations (integer
  # >= 0, 0: never), it restarts once from the warm start with step size explore_sigma0 (> 0).
  explore_after: 50
  explore_sigma0: 0.3
  # Generation budget of each impaired optimization, integer >= 0 (0: optimization's). A safety
  # cap: each runs to its plateau (generations to the plateau: docs/convergence.md).
  max_generations: 5000

sensitivity:
  # Table 2 grading: intensity = how many of these thresholds |change| reaches (0-3), sign +
  # for more knee flexion / a larger knee moment / faster walking. Three increasing numbers > 0;
  # defaults justified in kneeexo/analysis/sensitivity.py.
  knee_angle_deg: [2.0, 5.0, 10.0]
  knee_moment_Nm_per_kg: [0.04, 0.10, 0.20]
  speed_pct: [4.0, 8.0, 20.0]
  # Phase windows of the graded columns: normal (both gaits over the normal gait's window of
  # the phase: the paper's reading) | own (each gait over its own window). table2.csv has
  # both (docs/table2.md).
  phase_windows: normal
  # Robustness of a cell: the starts whose objective is within robust_tolerance (fraction,
  # >= 0) of the prediction's are equally good optima; robustness = the share of them that
  # agree with the prediction (a signed cell: a delta of the same sign; a 0 cell: also
  # below the first threshold). Robust: at least two such starts and robustness >=
  # robust_share (0..1).
  robust_tolerance: 0.05
  robust_share: 0.75

exo_loop:
  # The knee exoskeleton worn inside the walking simulation (`snakemake -j2 exo_loop`, not in
  # the default target; kneeexo/exo_loop/). Impaired scenarios to assist ([] = all).
  scenarios: []
  # Torque law of the impedance sets of config/exo.yaml: pd | pd_ff | paper_eq20.
  law: pd_ff
  # Also the transparent setting (no commanded torque, the device's mass only).
  transparent: true
  # Driven joints (knee | hip_knee) and worn legs (both | r | l).
  joints: knee
  sides: both
  # Actuator: peak torque [N m] and torque bandwidth [Hz], the quasi-direct-drive knee
  # exoskeleton of Huang et al. 2022 (IEEE Trans. Robotics 38(3):1442-1459): 14 N m, 16 Hz.
  torque_limit_Nm: 14.0
  bandwidth_hz: 16.0
  # Device mass per worn leg [kg] at its position in the femur / tibia frame [m]: a project
  # estimate (motor and thigh cuff near the knee, shank cuff).
  mass:
    thigh_kg: 1.0
    thigh_com_m: [0.0, -0.30]
    shank_kg: 0.4
    shank_com_m: [0.0, -0.10]
  # Each re-optimization: step size [stds], generation cap, plateau (without the step-size
  # contraction of optimization.plateau_sigma: not measured on these warm-started searches).
  sigma0: 0.1
  max_generations: 300
  plateau_generations: 50
  plateau_tol: 0.001
  # The outer search: every (B_d [N m s/rad], K_d [N m/rad]) of this grid one more setting.
  grid:
    enabled: false
    B_d_Nm_s_per_rad: [1.0, 10.0, 100.0]
    K_d_Nm_per_rad: [50.0, 500.0, 5000.0]
