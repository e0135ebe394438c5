"""Variable impedance over rehabilitation stages.

A stage is (B_d, K_d, blend w). The desired gait mixes the patient's predicted gait with the
normal gait, q_d = (1 - w) q_patient + w q_normal (angles, moments and cycle duration alike),
so training starts from what the impaired model predicts the patient can do (w = 0) and moves
toward normal walking (w = 1). Passive training (the patient is moved) uses a stiff exo; active
training (the patient moves, the exo corrects) uses less stiffness and more damping, so the
patient can deviate and the exo absorbs rather than reflects the interaction. The default
stages in config/exo.yaml reuse the paper's three impedance sets in that order.
"""

from __future__ import annotations

import numpy as np

from kneeexo.exo.desired import DesiredGait
from kneeexo.exo.tracking import track
from kneeexo.exo.types import ExoConfig, Stage, TrackingResult

__all__ = ["Stage", "blend_gaits", "run_schedule"]


def blend_gaits(patient: DesiredGait, normal: DesiredGait, w: float) -> DesiredGait:
    """(1 - w) patient + w normal, on the patient's cycle grid; moments only if both have them."""
    if not 0.0 <= w <= 1.0:
        raise ValueError(f"blend w must be in [0, 1], got {w!r}")
    other = normal.resampled(patient.gait_cycle_pct)

    def mix(a: np.ndarray | None, b: np.ndarray | None) -> np.ndarray | None:
        return None if a is None or b is None else (1.0 - w) * a + w * b

    has_m = patient.has_moments and other.has_moments
    return DesiredGait(
        gait_cycle_pct=patient.gait_cycle_pct,
        hip_deg=mix(patient.hip_deg, other.hip_deg),
        knee_deg=mix(patient.knee_deg, other.knee_deg),
        hip_moment_Nm=mix(patient.hip_moment_Nm, other.hip_moment_Nm) if has_m else None,
        knee_moment_Nm=mix(patient.knee_moment_Nm, other.knee_moment_Nm) if has_m else None,
        cycle_s=(1.0 - w) * patient.cycle_s + w * normal.cycle_s,
    )


def run_schedule(
    patient: DesiredGait, normal: DesiredGait, cfg: ExoConfig
) -> list[tuple[Stage, TrackingResult]]:
    """One tracking run per configured stage, under the configured disturbance: the stage's
    (B_d, K_d) tracking the blend of ``patient`` and ``normal`` by the stage's ``blend``. Their
    metrics: ``kneeexo.exo.metrics.stage_metrics``."""
    return [(stage, track(blend_gaits(patient, normal, stage.blend), (stage.B_d, stage.K_d), cfg))
            for stage in cfg.stages]
