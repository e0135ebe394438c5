# Configuration schema of the kneeexo pipeline (JSON Schema draft 2020-12, written in YAML).
#
# The one copy: kneeexo.config validates every config with it (the command and the Snakefile).
# Measured results (timings, generation counts) belong in docs/, not in descriptions.
#
# Rules for every section added later: each property has a `description` and a `default`;
# every object has `additionalProperties: false` (unknown keys are errors) and `default: {}`
# so that its own defaults are filled in when the whole section is missing.
$schema: "https://json-schema.org/draft/2020-12/schema"
title: kneeexo configuration
description: Configuration of the kneeexo predictive gait simulation pipeline.
type: object
additionalProperties: false
properties:
  model:
    description: Musculoskeletal model to simulate.
    type: object
    additionalProperties: false
    default: {}
    properties:
      file:
        description: Path of the model file (YAML), relative to the working directory.
        type: string
        minLength: 1
        default: config/model/ong2019.yaml

  simulation:
    description: Forward simulation settings.
    type: object
    additionalProperties: false
    default: {}
    properties:
      duration_s:
        description: Simulated time of one run in seconds.
        type: number
        exclusiveMinimum: 0
        default: 10.0
      step_hz:
        description: Integration steps per second (the paper uses h = 1/2400 s).
        type: integer
        minimum: 100
        default: 2400
      record_hz:
        description: Samples per second written to the result files.
        type: integer
        minimum: 1
        default: 100
      fall_height_fraction:
        description: >-
          A run ends as fallen when the centre-of-mass height drops below this fraction
          of its initial value.
        type: number
        exclusiveMinimum: 0
        exclusiveMaximum: 1
        default: 0.85

  seed:
    description: >-
      Seed of the random number generators (CMA-ES and disturbances). Must be >= 1 because
      cma treats 0 as "seed from the clock", which would make runs irreproducible.
    type: integer
    minimum: 1
    default: 20261213

  results_dir:
    description: Directory that receives all results (HDF5 files, tables, figures, recordings).
    type: string
    minLength: 1
    default: results

  optimization:
    description: Gait optimization (CMA-ES over the reflex controller's free parameters).
    type: object
    additionalProperties: false
    default: {}
    properties:
      controller:
        description: Controller structure file (which reflex law acts on which muscle when).
        type: string
        minLength: 1
        default: config/controller/ong2019.yaml
      init:
        description: >-
          Parameter file (name value std lower upper) that starts the normal-gait
          optimization; its std column sets the initial search widths.
        type: string
        minLength: 1
        default: config/controller/ong2019_dr_best.par
      duration_s:
        description: Simulated time of each evaluation in seconds.
        type: number
        exclusiveMinimum: 0
        default: 10.0
      sigma0:
        description: >-
          Initial CMA-ES step size of the normal-gait optimizations in units of each
          parameter's std (0.3: re-optimization from the shipped parameters; 1.0 from
          literature values); impaired scenarios use scenarios.sigma0.
        type: number
        exclusiveMinimum: 0
        default: 0.3
      popsize:
        description: Population size; 0 means 4 + floor(3 ln n) (pycma and SCONE default).
        type: integer
        minimum: 0
        default: 0
      max_generations:
        description: >-
          Generation budget of one optimization; a run stopped by it records stop_reason
          "generation budget" instead of "plateau" (reported per scenario). The time a
          generation takes is in docs/convergence.md.
        type: integer
        minimum: 1
        default: 500
      plateau_generations:
        description: >-
          Stop when the best objective improved too little over this many generations and
          CMA-ES's step size did not grow over them (and see plateau_sigma).
        type: integer
        minimum: 1
        default: 100
      plateau_tol:
        description: Relative improvement below which the plateau criterion counts as met.
        type: number
        minimum: 0
        default: 0.001
      plateau_sigma:
        description: >-
          A plateau also needs CMA-ES's step size contracted to at most this fraction of
          the search's initial one; a search whose step has not contracted stops once its
          best has stalled for 3 plateau windows (kneeexo.optim.cmaes, docs/convergence.md).
        type: number
        exclusiveMinimum: 0
        default: 0.5
      workers:
        description: >-
          Worker processes that evaluate a generation in parallel: the threads of the normal
          gait's optimization jobs (impaired scenarios run one worker each, side by side).
        type: integer
        minimum: 1
        default: 2
      engine:
        description: >-
          How a worker simulates its share of a generation: population (its candidates stepped
          together in one compiled loop, kneeexo.sim.population) or scalar (one walk after
          the other). Both give every walk the same numbers bit for bit, so the optimization
          is the same; only the time differs (environment.md).
        type: string
        enum: [scalar, population]
        default: population
      initial_load:
        description: >-
          Body weights carried by the feet at t = 0 (the pelvis height is set to match;
          SCONE initial_load, 0.5 in the Ong re-implementation).
        type: number
        minimum: 0
        default: 0.5

  bench:
    description: Benchmark settings for the simulation engine.
    type: object
    additionalProperties: false
    default: {}
    properties:
      duration_s:
        description: Simulated time of one benchmarked run in seconds.
        type: number
        exclusiveMinimum: 0
        default: 10.0
      repeats:
        description: Timed repetitions; at least 5 so that the spread can be reported.
        type: integer
        minimum: 5
        default: 5
      warmup:
        description: Untimed runs before timing (JIT compilation, caches).
        type: integer
        minimum: 1
        default: 1

  scenarios:
    description: >-
      Impairment scenario matrix: normal plus every muscle x impairment (contracture, weakness)
      x severity (mild, moderate, severe), 19 scenarios with the defaults (the kneeexo paper,
      section III / GUIDE notes). Resolved by kneeexo.scenarios; list with `kneeexo scenarios`.
    type: object
    additionalProperties: false
    default: {}
    properties:
      muscles:
        description: >-
          Base muscle names of the model (without _r/_l) that are impaired, one at a time
          (the paper: hamstrings, gastroc, bifemsh = HAMS, GAS, BFSH).
        type: array
        items:
          type: string
          pattern: "^[a-z0-9_]+$"
        minItems: 1
        uniqueItems: true
        default: [hamstrings, gastroc, bifemsh]
      sides:
        description: >-
          Legs whose muscle is impaired: both (the paper), r or l (unilateral impairment).
        type: string
        enum: [both, r, l]
        default: both
      contracture:
        description: >-
          Contracture: a muscle parameter scaled by a factor per severity (the paper: optimal
          fiber length x 0.85 / 0.70 / 0.55).
        type: object
        additionalProperties: false
        default: {}
        properties:
          parameter:
            description: Scaled muscle parameter.
            type: string
            enum: [optimal_fiber_length, max_isometric_force]
            default: optimal_fiber_length
          factors:
            description: >-
              Factor per severity, 0 < factor <= 1 (impairments reduce a parameter).
            type: object
            additionalProperties: false
            default: {}
            properties:
              mild:
                description: Factor of a mild contracture (the paper, section III).
                type: number
                exclusiveMinimum: 0
                maximum: 1
                default: 0.85
              moderate:
                description: Factor of a moderate contracture (the paper, section III).
                type: number
                exclusiveMinimum: 0
                maximum: 1
                default: 0.70
              severe:
                description: Factor of a severe contracture (the paper, section III).
                type: number
                exclusiveMinimum: 0
                maximum: 1
                default: 0.55
      weakness:
        description: >-
          Weakness: a muscle parameter scaled by a factor per severity (the paper: max
          isometric force x 0.25 / 0.125 / 0.0625).
        type: object
        additionalProperties: false
        default: {}
        properties:
          parameter:
            description: Scaled muscle parameter.
            type: string
            enum: [optimal_fiber_length, max_isometric_force]
            default: max_isometric_force
          factors:
            description: >-
              Factor per severity, 0 < factor <= 1 (impairments reduce a parameter).
            type: object
            additionalProperties: false
            default: {}
            properties:
              mild:
                description: Factor of a mild weakness (the paper, section III).
                type: number
                exclusiveMinimum: 0
                maximum: 1
                default: 0.25
              moderate:
                description: Factor of a moderate weakness (the paper, section III).
                type: number
                exclusiveMinimum: 0
                maximum: 1
                default: 0.125
              severe:
                description: Factor of a severe weakness (the paper, section III).
                type: number
                exclusiveMinimum: 0
                maximum: 1
                default: 0.0625
      starts:
        description: >-
          Independent optimizations (starts) per impaired scenario, integer >= 1, each its own
          Snakemake job with its own seed (kneeexo.scenarios.scenario_seed(seed, name, k)).
          Impaired scenario: start 1 from its warm start (the parent's prediction: normal, or
          with chain the previous severity) at sigma0; start 2 from the normal gait's
          prediction at sigma0; starts 3, 4, ... alternate between the two at wide_sigma0
          (odd: warm start, even: normal). The scenario's prediction is the start with the
          lowest objective among those that walked the full duration (kneeexo.starts);
          the others are kept and give each Table 2 cell its robustness. The normal gait
          has its own count, normal_starts.
        type: integer
        minimum: 1
        default: 4
      normal_starts:
        description: >-
          Starts of the normal gait, integer >= 1, counted apart from the impaired
          scenarios' starts: every one begins at its shipped parameters at
          optimization.sigma0 (docs/convergence.md), and keeping its count fixed lets a finished study take more
          impaired starts without re-running those it has (the normal gait's prediction,
          every impaired start's origin, stays as it was).
        type: integer
        minimum: 1
        default: 4
      chain:
        description: >-
          Warm-start chain: mild starts from normal, moderate from mild, severe from moderate
          (same muscle and impairment); false starts every impaired scenario from normal.
        type: boolean
        default: false
      sigma0:
        description: >-
          Initial CMA-ES step size of each impaired optimization, in units of each
          parameter's std: small, because the warm start is an optimized, fragile gait
          (docs/convergence.md).
        type: number
        exclusiveMinimum: 0
        default: 0.1
      wide_sigma0:
        description: >-
          Initial step size of an impaired scenario's starts 3, 4, ... in units of each
          parameter's std: wider than sigma0, so that these starts search beyond the
          neighbourhood of their starting point.
        type: number
        exclusiveMinimum: 0
        default: 0.2
      explore_after:
        description: >-
          If no gait of an impaired optimization has walked the full duration after this
          many generations, it restarts once from its warm start with explore_sigma0 (the
          small steps cannot leave a start region where every gait falls); 0 = never.
        type: integer
        minimum: 0
        default: 50
      explore_sigma0:
        description: Step size of that restart, in units of each parameter's std.
        type: number
        exclusiveMinimum: 0
        default: 0.3
      max_generations:
        description: >-
          Generation budget of each impaired optimization, a safety cap: each runs to its
          plateau (how many generations that takes is in docs/convergence.md); a run stopped
          by it records stop_reason "generation budget". 0 = optimization.max_generations.
        type: integer
        minimum: 0
        default: 5000
  sensitivity:
    description: >-
      Grading of the sensitivity matrix (Table 2, kneeexo.analysis.sensitivity): each change
      versus normal gets intensity 0-3 by how many of three increasing thresholds its magnitude
      reaches. Defaults justified in kneeexo/analysis/sensitivity.py (McGinley 2009, Schwartz
      2008 normative SD, Perera 2006).
    type: object
    additionalProperties: false
    default: {}
    properties:
      knee_angle_deg:
        description: Thresholds of the phase-mean knee flexion change [deg], increasing, > 0.
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 3
        maxItems: 3
        default: [2.0, 5.0, 10.0]
      knee_moment_Nm_per_kg:
        description: >-
          Thresholds of the phase-mean knee moment magnitude change [N*m/kg], increasing, > 0.
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 3
        maxItems: 3
        default: [0.04, 0.10, 0.20]
      speed_pct:
        description: >-
          Thresholds of the self-selected speed change [% of normal], increasing, > 0.
        type: array
        items: {type: number, exclusiveMinimum: 0}
        minItems: 3
        maxItems: 3
        default: [4.0, 8.0, 20.0]
      phase_windows:
        description: >-
          Which phase windows grade a phase cell (docs/table2.md): normal = the scenario and
          the normal gait both over the normal gait's window of the phase (the same part of
          the gait cycle; the paper's reading of its Figs. 8 and 9); own = each gait over its
          own window of the phase (a timing shift then counts as a change). Both are in
          table2.csv; this chooses the graded columns delta, intensity and sign.
        type: string
        enum: [normal, own]
        default: normal
      robust_tolerance:
        description: >-
          Starts whose objective is within this fraction of the prediction's (objective <=
          (1 + tolerance) x the prediction's) count as equally good optima for a cell's
          robustness, >= 0 (docs/table2.md).
        type: number
        minimum: 0
        default: 0.05
      robust_share:
        description: >-
          A cell is robust when at least two starts are within robust_tolerance and at least
          this share of them agree with the prediction (robustness >= robust_share), 0..1
          (docs/table2.md).
        type: number
        minimum: 0
        maximum: 1
        default: 0.75
  exo_loop:
    description: >-
      The patient wears the knee exoskeleton inside the walking simulation (kneeexo.sim.device,
      kneeexo.exo_loop): for each impaired scenario and each setting (the impedance sets of
      config/exo.yaml, plus transparent) the reflex controller is re-optimized with the device
      on, warm-started from the scenario's own optimum, with the same objective (eq. 18).
      Target `snakemake exo_loop`; not part of the default target.
    type: object
    additionalProperties: false
    default: {}
    properties:
      scenarios:
        description: >-
          Impaired scenarios to assist (names as `kneeexo scenarios` lists them); empty = every
          impaired scenario of the study.
        type: array
        items: {type: string, pattern: "^[a-z0-9_]+$"}
        uniqueItems: true
        default: []
      law:
        description: >-
          Torque law of the impedance settings: pd (K_d E + B_d Edot), pd_ff (PD+ with the
          device's own feed-forward D qdd_ref + C qd_ref + g, the project's offline law) or
          paper_eq20 (C qd + g + B_d Edot + K_d E, the paper's eq. 20 as read in
          kneeexo/exo/impedance.py). The transparent setting commands no torque.
        type: string
        enum: [pd, pd_ff, paper_eq20]
        default: pd_ff
      transparent:
        description: >-
          Also run the transparent setting (zero commanded torque, the device's mass only).
        type: boolean
        default: true
      joints:
        description: "Joints the device drives, each with the same (B_d, K_d): knee, or hip_knee."
        type: string
        enum: [knee, hip_knee]
        default: knee
      sides:
        description: Legs that wear the device (both, r or l).
        type: string
        enum: [both, r, l]
        default: both
      torque_limit_Nm:
        description: >-
          Peak torque of the actuator per joint [N*m]. Default 14 N*m: the lightweight
          quasi-direct-drive knee exoskeleton of Huang et al. 2022 (IEEE Trans. Robotics
          38(3):1442-1459), 14 N*m assistance torque.
        type: number
        exclusiveMinimum: 0
        maximum: 500
        default: 14.0
      bandwidth_hz:
        description: >-
          Torque bandwidth of the actuator, the cut-off of a first-order low-pass on the
          commanded torque [Hz]. Default 16 Hz: the stiffness-control bandwidth of the same
          device (Huang et al. 2022: 16 Hz at 100 N*m/rad).
        type: number
        exclusiveMinimum: 0
        maximum: 1000
        default: 16.0
      mass:
        description: >-
          The device's mass per worn leg, added rigidly to thigh and shank (point masses at
          the given positions in the segment frames: the femur frame's origin is the hip,
          the tibia's the knee, y up along the segment). Project estimate (the cited paper's
          abstract gives no mass): motor and thigh cuff 1.0 kg near the knee, shank cuff
          0.4 kg.
        type: object
        additionalProperties: false
        default: {}
        properties:
          thigh_kg:
            description: Device mass on the thigh [kg].
            type: number
            minimum: 0
            maximum: 20
            default: 1.0
          thigh_com_m:
            description: Its position in the thigh (femur) frame [m].
            type: array
            items: {type: number}
            minItems: 2
            maxItems: 2
            default: [0.0, -0.30]
          shank_kg:
            description: Device mass on the shank [kg].
            type: number
            minimum: 0
            maximum: 20
            default: 0.4
          shank_com_m:
            description: Its position in the shank (tibia) frame [m].
            type: array
            items: {type: number}
            minItems: 2
            maxItems: 2
            default: [0.0, -0.10]
      sigma0:
        description: Initial CMA-ES step size of each re-optimization, in stds (a warm start).
        type: number
        exclusiveMinimum: 0
        default: 0.1
      max_generations:
        description: Generation budget of each re-optimization (a safety cap besides the plateau).
        type: integer
        minimum: 1
        default: 300
      plateau_generations:
        description: Stop when the best improved by less than plateau_tol in this many generations.
        type: integer
        minimum: 1
        default: 50
      plateau_tol:
        description: Relative improvement below which a re-optimization has reached its plateau.
        type: number
        minimum: 0
        default: 0.001
      grid:
        description: >-
          The outer search over the impedance: every (B_d, K_d) of a grid (log-spaced by
          default) is a setting of its own, each an inner re-optimization; the prescription's
          best setting is chosen among them and the sets, and the knee-RMSE against
          interaction-torque trade-off is plotted per muscle. Off by default (each point is
          one more job per scenario).
        type: object
        additionalProperties: false
        default: {}
        properties:
          enabled:
            description: Add the grid's settings to every assisted scenario.
            type: boolean
            default: false
          B_d_Nm_s_per_rad:
            description: Damping values of the grid [N*m*s/rad], each >= 0.
            type: array
            items: {type: number, minimum: 0}
            minItems: 1
            uniqueItems: true
            default: [1.0, 10.0, 100.0]
          K_d_Nm_per_rad:
            description: Stiffness values of the grid [N*m/rad], each >= 0.
            type: array
            items: {type: number, minimum: 0}
            minItems: 1
            uniqueItems: true
            default: [50.0, 500.0, 5000.0]
