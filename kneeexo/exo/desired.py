"""Desired gait for the exoskeleton: hip/knee angles (and optionally joint moments) over a cycle.

Angles follow the gait data: hip and knee flexion positive [deg]. Moments follow the gait data
too: internal (net joint) moments, hip and knee EXTENSION positive, but in N m (already scaled by
body mass). The exo's generalised torques are flexion positive, so ``joint_torque`` returns
-moment (see dynamics.py).

Interpolation: a periodic quintic spline (degree 5, C4) per channel over 0..100 % of the cycle,
through every sample, so q_d, qd_d and qdd_d, and hence the feed-forward torque, are smooth
across repeated cycles. (A cubic spline would leave qdd_d piecewise linear and the commanded
torque visibly kinked at every knot.) Measured mean curves are
not exactly periodic (Schwartz 2008 free speed: hip 35.83 deg at 0 % vs 35.45 deg at 100 %, knee
5.55 vs 5.37 deg), so when both 0 % and 100 % are given the endpoint is set to their mean
(shifts those two samples by at most 0.19 deg); when 100 % is missing the 0 % value closes the
cycle.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import pandas as pd
from scipy.interpolate import BSpline, make_interp_spline

# Total body mass of the paper's musculoskeletal model (Ong et al. 2019 gait9dof18musc, summed
# over its bodies; shared reference scone/FACTS.md), used to turn N m/kg into N m.
DEFAULT_BODY_MASS_KG = 75.1646
# Stride duration for Schwartz 2008 free speed at leg length 0.9 m (Table 1: 0.4 + 0.5 m):
# 2 / (0.5648 * sqrt(9.80665 / 0.9)) = 1.073 s; see kneeexo.data.normative_stride_time_s.
DEFAULT_CYCLE_S = 1.07


def _as_curve(x: object, name: str, n: int | None = None) -> np.ndarray:
    a = np.array(x, dtype=float)  # own copy, read-only: the cached splines stay valid
    if a.ndim != 1 or (n is not None and a.shape[0] != n) or not np.all(np.isfinite(a)):
        raise ValueError(f"DesiredGait.{name} must be a finite 1-D array of length {n}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class DesiredGait:
    """One gait cycle of desired hip/knee motion, repeated periodically by the tracking runs."""

    gait_cycle_pct: np.ndarray  # 0 .. <=100, strictly increasing
    hip_deg: np.ndarray  # hip flexion positive
    knee_deg: np.ndarray  # knee flexion positive
    hip_moment_Nm: np.ndarray | None = None  # noqa: N815 (unit symbol) internal, extension +
    knee_moment_Nm: np.ndarray | None = None  # noqa: N815 internal, extension +
    cycle_s: float = DEFAULT_CYCLE_S

    def __post_init__(self) -> None:
        pct = _as_curve(self.gait_cycle_pct, "gait_cycle_pct")
        if pct.size < 4 or pct[0] != 0.0 or pct[-1] > 100.0 or np.any(np.diff(pct) <= 0.0):
            raise ValueError("DesiredGait.gait_cycle_pct must rise strictly from 0 to <= 100")
        object.__setattr__(self, "gait_cycle_pct", pct)
        for name in ("hip_deg", "knee_deg", "hip_moment_Nm", "knee_moment_Nm"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, _as_curve(value, name, pct.size))
        if (self.hip_moment_Nm is None) != (self.knee_moment_Nm is None):
            raise ValueError("DesiredGait: give both hip and knee moments or neither")
        if not (np.isfinite(self.cycle_s) and self.cycle_s > 0.0):
            raise ValueError(f"DesiredGait.cycle_s must be > 0 s, got {self.cycle_s!r}")

    @classmethod
    def from_normative(
        cls,
        df: pd.DataFrame,
        body_mass_kg: float = DEFAULT_BODY_MASS_KG,
        cycle_s: float = DEFAULT_CYCLE_S,
    ) -> DesiredGait:
        """From a normative frame (kneeexo.data.normative_gait): mean curves, moments x mass."""
        return cls(
            gait_cycle_pct=df["gait_cycle_pct"].to_numpy(float),
            hip_deg=df["hip_flexion_deg_mean"].to_numpy(float),
            knee_deg=df["knee_flexion_deg_mean"].to_numpy(float),
            hip_moment_Nm=df["hip_moment_Nm_per_kg_mean"].to_numpy(float) * body_mass_kg,
            knee_moment_Nm=df["knee_moment_Nm_per_kg_mean"].to_numpy(float) * body_mass_kg,
            cycle_s=cycle_s,
        )

    @classmethod
    def from_summary(
        cls,
        summary: Mapping[str, Any],
        body_mass_kg: float,
        cycle_s: float | None = None,
    ) -> DesiredGait:
        """From a simulated gait's summary (kneeexo.analysis.gait.gait_summary): its mean
        steady-stride curves, moments x ``body_mass_kg`` (both are extension positive per kg,
        as in the normative data), cycle = the mean stride duration unless ``cycle_s`` is given.
        ValueError if the summary has no steady stride (empty curves)."""
        if not summary.get("strides") or not len(summary.get("knee_flexion_deg") or []):
            raise ValueError("gait summary has no steady strides")
        if not (np.isfinite(body_mass_kg) and body_mass_kg > 0.0):
            raise ValueError(f"body_mass_kg must be > 0, got {body_mass_kg!r}")
        if cycle_s is None:
            cycle_s = summary["stride_duration_s"]
        return cls(
            gait_cycle_pct=np.asarray(summary["gait_cycle_pct"], float),
            hip_deg=np.asarray(summary["hip_flexion_deg"], float),
            knee_deg=np.asarray(summary["knee_flexion_deg"], float),
            hip_moment_Nm=np.asarray(summary["hip_moment_Nm_per_kg"], float) * body_mass_kg,
            knee_moment_Nm=np.asarray(summary["knee_moment_Nm_per_kg"], float) * body_mass_kg,
            cycle_s=float(cycle_s),
        )

    @property
    def has_moments(self) -> bool:
        return self.knee_moment_Nm is not None

    @cached_property
    def _splines(self) -> dict[str, BSpline]:
        """Periodic spline of every channel, built once (each periodic fit is a dense solve)."""
        names = ["hip_deg", "knee_deg"] + ["hip_moment_Nm", "knee_moment_Nm"] * self.has_moments
        return {name: self._spline(getattr(self, name)) for name in names}

    def _spline(self, y: np.ndarray) -> BSpline:
        x, y = self.gait_cycle_pct, y.copy()
        if x[-1] == 100.0:
            y[0] = y[-1] = 0.5 * (y[0] + y[-1])
        else:
            x, y = np.append(x, 100.0), np.append(y, y[0])
        return make_interp_spline(x, y, k=5, bc_type="periodic")

    def angles(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q_d [rad], qd_d [rad/s], qdd_d [rad/s^2] at times t [s], each of shape (len(t), 2)."""
        pct = np.mod(np.asarray(t, dtype=float) / self.cycle_s, 1.0) * 100.0
        rate = 100.0 / self.cycle_s  # d(pct)/dt
        out = np.empty((3, pct.size, 2))
        for j, name in enumerate(("hip_deg", "knee_deg")):
            s = self._splines[name]
            out[0, :, j] = s(pct)
            out[1, :, j] = s(pct, 1) * rate
            out[2, :, j] = s(pct, 2) * rate**2
        return np.deg2rad(out[0]), np.deg2rad(out[1]), np.deg2rad(out[2])

    def joint_torque(self, t: np.ndarray) -> np.ndarray:
        """Desired joint torque in the exo's convention (flexion positive) [N m], (len(t), 2)."""
        if not self.has_moments:
            raise ValueError("DesiredGait has no joint moments")
        pct = np.mod(np.asarray(t, dtype=float) / self.cycle_s, 1.0) * 100.0
        names = ("hip_moment_Nm", "knee_moment_Nm")
        return np.stack([-self._splines[m](pct) for m in names], axis=1)

    def resampled(self, pct: np.ndarray) -> DesiredGait:
        """The same periodic gait sampled at other cycle percentages (for blending)."""
        pct = np.asarray(pct, dtype=float)
        s = self._splines
        moments = (None, None)
        if self.has_moments:
            moments = (s["hip_moment_Nm"](pct), s["knee_moment_Nm"](pct))
        return DesiredGait(
            pct, s["hip_deg"](pct), s["knee_deg"](pct), moments[0], moments[1], self.cycle_s
        )
