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

bench:
  # Simulated time of one benchmarked run [s], > 0.
  duration_s: 10.0
  # Timed repetitions, integer >= 5.
  repeats: 5
  # Untimed warm-up runs before timing, integer >= 1.
  warmup: 1
