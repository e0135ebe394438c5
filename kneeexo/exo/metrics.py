"""Metrics of a tracking run: the step after the run (definitions; all over every simulated cycle).

Deviation e = q - q_d (positive: more flexion than desired). Samples k = 0 .. N n - 1 (each
cycle weighted equally); the disturbance window is i0 <= k mod n <= i1 (edge samples included).

* ``knee_rmse_deg``, ``hip_rmse_deg``: RMS of e [deg].
* ``knee_max_dev_during_disturbance_deg``: max |e_knee| inside the window [deg];
  ``knee_max_dev_deg``: max |e_knee| anywhere (the peak often comes just after the window for a
  compliant set).
* ``recovery_time_s``: per cycle, the time from the window's end until |e_knee| falls below
  ``recovery_fraction`` (default 10 %) of that cycle's peak |e_knee| (window start to cycle end)
  and stays below until the cycle ends (linear interpolation between samples); the worst cycle is
  reported. A relative threshold makes this the closed loop's settling time, independent of the
  disturbance amplitude. If a cycle has not settled by its end, the time to the end is reported
  and ``recovered`` is false. 0 when the peak is below 1e-9 deg (no disturbance).
* ``knee_overshoot_ratio``: after the peak, the largest excursion of the opposite sign divided by
  the peak (0 = no overshoot; about exp(-pi zeta / sqrt(1 - zeta^2)) for a damping ratio zeta).
* ``knee_torque_rmse_Nm`` / ``hip_torque_rmse_Nm``: RMS of tau_cmd - tau_desired [N m], where
  tau_desired is the run's ``torque_reference``: "joint_moment" = the desired gait's net joint
  moment (body-mass scaled, x desired_torque_scale, sign flipped to flexion positive), or
  "inverse_dynamics" = D(q_d) qdd_d + C(q_d, qd_d) qd_d + g(q_d) of the exo. Both are also given
  as ``*_vs_joint_moment_Nm`` and ``*_vs_inverse_dynamics_Nm``. The two-link exo has no ground
  contact, so in stance the human moments (which balance ground reaction forces) differ from
  what the free leg needs; the inverse-dynamics variant isolates the controller's feedback effort.
* ``interaction_torque_rms_Nm``: RMS of the disturbance torque over the window samples on the
  disturbed joint(s). ``interaction_work_J``: work of the disturbance on the leg per cycle,
  sum over joints of integral tau_dist qd dt; ``interaction_deviation_work_J``: the part that
  goes into the deviation, integral tau_dist (qd - qd_d) dt per cycle (energy the impedance
  stores and dissipates; 0 for a rigid exo).
* ``knee_feedback_torque_rms_Nm``: RMS of the knee impedance term B_d Edot + K_d E.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from kneeexo.exo.types import Stage, TrackingResult

__all__ = ["set_metrics", "stage_metrics", "tracking_metrics"]

# The default of tracking.recovery_fraction (kneeexo/schemas/exo.schema.yaml).
DEFAULT_RECOVERY_FRACTION = 0.1

_PEAK_FLOOR_DEG = 1e-9  # below this the run is undisturbed (integration error is ~1e-10 deg)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if x.size else 0.0


def _settling(err: np.ndarray, start: int, frac: float, h: float) -> tuple[float, float, bool]:
    """(time from sample ``start`` until |err| stays below frac*peak, overshoot ratio, settled)."""
    peak_idx = int(np.argmax(np.abs(err)))
    peak = abs(err[peak_idx])
    if peak < _PEAK_FLOOR_DEG:
        return 0.0, 0.0, True
    after = err[peak_idx:] * np.sign(err[peak_idx])
    overshoot = max(0.0, -float(after.min())) / peak
    thr = frac * peak
    tail = np.abs(err[start:])
    above = np.nonzero(tail >= thr)[0]
    if above.size == 0:
        return 0.0, overshoot, True
    j = int(above[-1])
    if j == tail.size - 1:
        return j * h, overshoot, False
    frac_step = (tail[j] - thr) / (tail[j] - tail[j + 1])
    return (j + frac_step) * h, overshoot, True


def tracking_metrics(
    r: TrackingResult, recovery_fraction: float = DEFAULT_RECOVERY_FRACTION
) -> dict[str, Any]:
    """JSON-ready metric dict for one run (see the module docstring for the definitions)."""
    n, N, h = r.steps_per_cycle, r.n_cycles, r.step_s
    i0, i1 = r.window_steps
    m = N * n  # drop the final sample so every cycle counts once
    e = np.rad2deg(r.q[:m] - r.q_d[:m])
    k_mod = np.arange(m) % n
    in_window = (k_mod >= i0) & (k_mod <= i1)
    disturbed = i1 > i0

    recovery, overshoot, settled = [], [], []
    for c in range(N if disturbed else 0):
        rows = slice(c * n + i0, (c + 1) * n + 1)  # window start .. end of this cycle
        seg = np.rad2deg(r.q[rows, 1] - r.q_d[rows, 1])
        t_rec, ov, ok = _settling(seg, i1 - i0, recovery_fraction, h)
        recovery.append(t_rec)
        overshoot.append(ov)
        settled.append(ok)

    tau_err = r.tau_cmd[:m] - r.tau_desired[:m]
    tau_err_id = r.tau_cmd[:m] - r.tau_inverse_dynamics[:m]
    dist = r.tau_disturbance[:m]
    on = np.any(dist != 0.0, axis=0)  # disturbed joints
    win_rows = (k_mod >= i0) & (k_mod < i1)
    power = np.sum(dist * r.qd[:m], axis=1)
    power_dev = np.sum(dist * (r.qd[:m] - r.qd_d[:m]), axis=1)
    feedback = r.B_d * (r.qd_d[:m, 1] - r.qd[:m, 1]) + r.K_d * (r.q_d[:m, 1] - r.q[:m, 1])

    out = {
        "B_d": r.B_d,
        "K_d": r.K_d,
        "knee_rmse_deg": _rms(e[:, 1]),
        "hip_rmse_deg": _rms(e[:, 0]),
        "knee_max_dev_during_disturbance_deg": float(np.abs(e[in_window, 1]).max()),
        "recovery_time_s": float(max(recovery, default=0.0)),
        "knee_torque_rmse_Nm": _rms(tau_err[:, 1]),
        "hip_max_dev_during_disturbance_deg": float(np.abs(e[in_window, 0]).max()),
        "knee_max_dev_deg": float(np.abs(e[:, 1]).max()),
        "recovered": bool(all(settled)),
        "knee_overshoot_ratio": float(max(overshoot, default=0.0)),
        "hip_torque_rmse_Nm": _rms(tau_err[:, 0]),
        "knee_torque_rmse_vs_inverse_dynamics_Nm": _rms(tau_err_id[:, 1]),
        "hip_torque_rmse_vs_inverse_dynamics_Nm": _rms(tau_err_id[:, 0]),
        "interaction_torque_rms_Nm": _rms(dist[win_rows][:, on]),
        "interaction_work_J": float(np.sum(power) * h / N),
        "interaction_deviation_work_J": float(np.sum(power_dev) * h / N),
        "knee_feedback_torque_rms_Nm": _rms(feedback),
        "torque_reference": r.torque_reference,
        "recovery_fraction": recovery_fraction,
        "n_cycles": N,
        "steps_per_cycle": n,
        "step_s": h,
        "cycle_s": r.cycle_s,
    }
    if r.tau_joint_moment is not None:
        tau_err_jm = r.tau_cmd[:m] - r.tau_joint_moment[:m]
        out["knee_torque_rmse_vs_joint_moment_Nm"] = _rms(tau_err_jm[:, 1])
        out["hip_torque_rmse_vs_joint_moment_Nm"] = _rms(tau_err_jm[:, 0])
    return out


def set_metrics(
    results: Sequence[TrackingResult], recovery_fraction: float = DEFAULT_RECOVERY_FRACTION
) -> list[dict[str, Any]]:
    """The metrics of every run, in order (one per impedance set of ``track_sets``)."""
    return [tracking_metrics(r, recovery_fraction) for r in results]


def stage_metrics(
    runs: Sequence[tuple[Stage, TrackingResult]],
    recovery_fraction: float = DEFAULT_RECOVERY_FRACTION,
) -> list[dict[str, Any]]:
    """The metrics of every stage run of ``run_schedule``, each led by its ``stage`` name and
    ``blend``."""
    return [{"stage": stage.name, "blend": stage.blend, **tracking_metrics(r, recovery_fraction)}
            for stage, r in runs]
