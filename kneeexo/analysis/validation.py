"""Compare a gait summary with the Schwartz et al. 2008 normative curves.

Measures, per quantity, on the reference's grid (0..100 % every 2 %, 51 points; the summary's
101-point curve is linearly resampled onto it):

* ``r``: Pearson correlation of the simulated mean curve with the reference mean (shape);
  None if either curve is constant.
* ``rmse``: root-mean-square difference, in the quantity's unit (deg or N*m/kg).
* ``rmse_over_sd``: ``rmse / mean(reference SD over the cycle)``. The mean SD is used rather
  than a pointwise ``|error| / sd`` because some SDs nearly vanish (the ankle moment's SD is
  0.01 N*m/kg at heel strike), where a pointwise ratio would let one sample dominate. A value
  of 1 means "typically one between-subject SD away".

Speed groups are matched by Schwartz's dimensionless speed ``v* = v / sqrt(g L)``. The model's
leg length ``L = 0.9 m`` is the hip joint centre to the sole in the upright pose of
config/model/ong2019.yaml: femur 0.396 m (knee location in the femur) + tibia 0.430 m (ankle
location) = 0.826 m hip to ankle, plus 0.072 m ankle to sole (talus -> calcaneus offset
0.042 m down, heel contact sphere centre 0.02 m up in the calcaneus, radius 0.05 m) = 0.898 m.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from kneeexo.data import SPEED_GROUPS, STANDARD_GRAVITY, normative_gait, speed_groups

__all__ = ["MODEL_LEG_LENGTH_M", "QUANTITIES", "compare_with_normative", "speed_group_for"]

MODEL_LEG_LENGTH_M = 0.9  # hip joint centre to sole, see the module docstring
# summary key (== reference column stem) -> unit
QUANTITIES: dict[str, str] = {
    "hip_flexion_deg": "deg",
    "knee_flexion_deg": "deg",
    "ankle_dorsiflexion_deg": "deg",
    "hip_moment_Nm_per_kg": "N*m/kg",
    "knee_moment_Nm_per_kg": "N*m/kg",
    "ankle_moment_Nm_per_kg": "N*m/kg",
}


def speed_group_for(speed_m_per_s: float, leg_length_m: float = MODEL_LEG_LENGTH_M) -> str:
    """The Schwartz 2008 speed group whose mean dimensionless speed is nearest to
    ``speed_m_per_s / sqrt(g * leg_length_m)``."""
    if speed_m_per_s is None or not math.isfinite(speed_m_per_s):
        raise ValueError(f"speed_group_for needs a finite speed; got {speed_m_per_s!r}")
    if leg_length_m <= 0:
        raise ValueError(f"leg_length_m must be positive; got {leg_length_m}")
    v_star = speed_m_per_s / math.sqrt(STANDARD_GRAVITY * leg_length_m)
    table = speed_groups()
    nearest = int(np.argmin(np.abs(table["dimensionless_speed_mean"].to_numpy() - v_star)))
    return str(table["speed_group"].iloc[nearest])


def _pearson(a: np.ndarray, b: np.ndarray) -> float | None:
    # A constant curve (up to rounding) has no defined correlation.
    for c in (a, b):
        if np.ptp(c) <= 1e-12 * max(float(np.abs(c).max()), 1.0):
            return None
    da, db = a - a.mean(), b - b.mean()
    r = float(np.dot(da, db) / math.sqrt(float(np.dot(da, da)) * float(np.dot(db, db))))
    return float(np.clip(r, -1.0, 1.0))


def compare_with_normative(
    summary: Mapping[str, Any],
    speed_group: str | None = "free",
    leg_length_m: float = MODEL_LEG_LENGTH_M,
) -> dict[str, dict[str, Any]]:
    """Per quantity of ``QUANTITIES``: ``{"r", "rmse", "rmse_over_sd", "unit", "speed_group"}``.

    ``summary`` is a ``gait_summary`` dict. ``speed_group=None`` picks the group nearest to the
    summary's speed (``speed_group_for``, with ``leg_length_m``). A summary without steady
    strides (empty curves) gives None for every measure.
    """
    if speed_group is None:
        speed_group = speed_group_for(summary["speed_m_per_s"], leg_length_m)
    if speed_group not in SPEED_GROUPS:
        raise ValueError(f"speed_group must be one of {SPEED_GROUPS}; got {speed_group!r}")
    ref = normative_gait(speed_group)
    ref_pct = ref["gait_cycle_pct"].to_numpy(float)
    pct = np.asarray(summary["gait_cycle_pct"], float)
    out: dict[str, dict[str, Any]] = {}
    for name, unit in QUANTITIES.items():
        entry: dict[str, Any] = {
            "r": None,
            "rmse": None,
            "rmse_over_sd": None,
            "unit": unit,
            "speed_group": speed_group,
        }
        curve = np.asarray(summary.get(name, []), float)
        if len(curve):
            if curve.shape != pct.shape:
                raise ValueError(f"{name}: {len(curve)} values for {len(pct)} gait-cycle points")
            sim = np.interp(ref_pct, pct, curve)
            mean = ref[f"{name}_mean"].to_numpy(float)
            sd = ref[f"{name}_sd"].to_numpy(float)
            rmse = float(np.sqrt(np.mean((sim - mean) ** 2)))
            entry.update(r=_pearson(sim, mean), rmse=rmse, rmse_over_sd=rmse / float(sd.mean()))
        out[name] = entry
    return out
