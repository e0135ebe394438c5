"""Two-link knee/hip exoskeleton: dynamics, impedance control, tracking runs, stage schedules.

Typical use (figures live in kneeexo.exo.figures, kept out of here to avoid importing
matplotlib):

    cfg = load_exo_config("config/exo.yaml")
    desired = DesiredGait.from_normative(normative_gait(), cfg.tracking.body_mass_kg,
                                         cfg.tracking.cycle_s)
    results = track_sets(desired, cfg)        # one pure tracking run per impedance set
    rows = set_metrics(results, cfg.tracking.recovery_fraction)   # JSON-ready, one per set

A simulated gait instead of the normative one: ``desired_from_simulation("results/scenarios/
normal.h5")`` (kneeexo.exo.gait_input); files: kneeexo.exo.output (tracking HDF5, summary CSV);
one call per pipeline step (``kneeexo exo-track``, rules exo_track, exo_stages, exo_summary,
exo_stages_summary): kneeexo.exo.pipeline.

Module layers (each imports only those before it; tests/test_exo_imports.py): ``types`` (the
value types) -> ``config``, ``dynamics``, ``desired``, ``metrics`` -> ``impedance``,
``tracking`` (compiled, numba) -> ``schedule``, ``output``, ``figures``, ``gait_input`` ->
``pipeline``. The names below are loaded on first use, so that ``import kneeexo.exo.config``
(validating config/exo.yaml) does not compile the tracking kernel.
"""

from __future__ import annotations

import importlib
from typing import Any

# name -> the module that defines it
_EXPORTS = {
    "DesiredGait": "desired",
    "Disturbance": "types",
    "ExoConfig": "types",
    "ExoConfigError": "config",
    "ExoInputError": "gait_input",
    "ExoParams": "types",
    "ImpedanceSet": "types",
    "Stage": "types",
    "TrackingResult": "types",
    "blend_gaits": "schedule",
    "desired_from_simulation": "gait_input",
    "impedance_torque": "impedance",
    "load_exo_config": "config",
    "read_tracking_metrics": "output",
    "run_schedule": "schedule",
    "run_tracking": "tracking",
    "set_metrics": "metrics",
    "stage_metrics": "metrics",
    "track_default_sets": "pipeline",
    "track_sets": "tracking",
    "tracking_metrics": "metrics",
    "write_summary_csv": "output",
    "write_tracking": "output",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])
