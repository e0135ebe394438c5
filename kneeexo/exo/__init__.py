"""Two-link knee/hip exoskeleton: dynamics, impedance control, tracking runs, stage schedules.

Typical use (figures live in kneeexo.exo.figures, kept out of here to avoid importing
matplotlib):

    cfg = load_exo_config("config/exo.yaml")
    desired = DesiredGait.from_normative(normative_gait(), cfg.tracking.body_mass_kg,
                                         cfg.tracking.cycle_s)
    rows = track_default_sets(desired, cfg)   # JSON-ready metrics, one dict per impedance set
"""

from kneeexo.exo.config import ExoConfig, ExoConfigError, load_exo_config
from kneeexo.exo.desired import DesiredGait
from kneeexo.exo.dynamics import ExoParams
from kneeexo.exo.impedance import ImpedanceSet, impedance_torque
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
    "ExoParams",
    "ImpedanceSet",
    "Stage",
    "TrackingResult",
    "blend_gaits",
    "impedance_torque",
    "load_exo_config",
    "run_schedule",
    "run_tracking",
    "track_default_sets",
    "track_sets",
]
