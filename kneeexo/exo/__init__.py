"""Two-link knee/hip exoskeleton: dynamics, impedance control, tracking runs, stage schedules.

Typical use (figures live in kneeexo.exo.figures, kept out of here to avoid importing
matplotlib):

    cfg = load_exo_config("config/exo.yaml")
    desired = DesiredGait.from_normative(normative_gait(), cfg.tracking.body_mass_kg,
                                         cfg.tracking.cycle_s)
    rows = track_default_sets(desired, cfg)   # JSON-ready metrics, one dict per impedance set

A simulated gait instead of the normative one: ``desired_from_simulation("results/scenarios/
normal.h5")`` (kneeexo.exo.gait_input); files: kneeexo.exo.output (tracking HDF5, summary CSV);
one call per pipeline step (``kneeexo exo-track``, rules exo_track / exo_summary):
kneeexo.exo.pipeline.
"""

from kneeexo.exo.config import ExoConfig, ExoConfigError, load_exo_config
from kneeexo.exo.desired import DesiredGait
from kneeexo.exo.dynamics import ExoParams
from kneeexo.exo.gait_input import ExoInputError, desired_from_simulation
from kneeexo.exo.impedance import ImpedanceSet, impedance_torque
from kneeexo.exo.output import read_tracking_metrics, write_summary_csv, write_tracking
from kneeexo.exo.schedule import Stage, blend_gaits, run_schedule
from kneeexo.exo.tracking import (
    Disturbance,
    TrackingResult,
    run_tracking,
    track_default_sets,
    track_sets,
)

__all__ = [
    "DesiredGait",
    "Disturbance",
    "ExoConfig",
    "ExoConfigError",
    "ExoInputError",
    "ExoParams",
    "ImpedanceSet",
    "Stage",
    "TrackingResult",
    "blend_gaits",
    "desired_from_simulation",
    "impedance_torque",
    "load_exo_config",
    "read_tracking_metrics",
    "run_schedule",
    "run_tracking",
    "track_default_sets",
    "track_sets",
    "write_summary_csv",
    "write_tracking",
]
