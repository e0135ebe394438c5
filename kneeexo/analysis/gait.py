"""Gait events, strides and the per-leg gait summary of a simulation result.

Conventions (all chosen here; the tests pin them down)
======================================================

Heel strike
    An upward crossing of the leg's vertical ground reaction force through a threshold,
    by default ``0.1 x body weight`` (SCONE's GaitMeasure counts a step when the leg load
    reaches ``load_threshold = 0.1`` BW). The crossing time is interpolated linearly between
    the two samples that bracket it. A crossing less than ``min_interval_s = 0.1`` s after the
    previously accepted strike of the same leg is ignored (SCONE's ``min_step_duration``),
    which removes contact chatter (a heel bouncing on the ground).

Strides
    Consecutive heel strikes of one leg. The initial transient is skipped by time, not by step
    count: strides that start before ``skip_s = 2.0`` s are dropped (SCONE drops the first
    ``initiation_steps = 2`` steps; at ~1.1 s per stride, 2 s covers those steps and the first
    stride from the initial pose). Of the rest, a stride whose duration differs from their
    median by more than ``max_deviation = 25 %`` is dropped as not steady (a stumble, a fall
    starting). Strides with a non-finite sample in any analysed signal are dropped too, so the
    summary is NaN-free.

Gait cycle
    0 % = heel strike, 100 % = the next heel strike of the same leg, 101 points (every 1 %),
    by linear interpolation of the recorded samples (``normalize_stride``).

Angles and moments (Schwartz 2008 / Gillette conventions, see kneeexo/data/gait/PROVENANCE.md)
    ``hip_flexion_deg = degrees(hip_flexion)``, ``knee_flexion_deg = -degrees(knee_angle)``
    (OpenSim's knee_angle is positive in extension), ``ankle_dorsiflexion_deg =
    degrees(ankle_angle)``.
    The file's ``moments/net`` is the generalized force of muscles + ligaments on each
    coordinate (contact and gravity excluded), i.e. the internal joint moment, positive in the
    coordinate's positive direction. The reference reports internal moments with hip and knee
    EXTENSION and ankle PLANTARFLEXION positive, per kg body mass, hence
    ``hip_moment = -net(hip_flexion) / m`` (hip_flexion + is flexion),
    ``knee_moment = +net(knee_angle) / m`` (knee_angle + is extension) and
    ``ankle_moment = -net(ankle_angle) / m`` (ankle_angle + is dorsiflexion).

Phase windows
    For every stride, the entry time of each controller state (ES, MS, PS, S, LP) of the leg,
    in % of the stride: the first sample in the state after a change of state, searched in the
    window ``[t0 - lead, t1 - lead)`` with ``lead = 5 %`` of the stride. The lead lets the
    state machine enter ES a sample or two before the detected heel strike and still have that
    entry count for the stride it starts (an entry may then be slightly negative, e.g. -0.9 %);
    the previous stride's late LP entry, long before ``t0 - lead``, does not. A state not entered
    in a stride (the controller may go S -> ES or ES -> PS directly) has no entry there. A
    state's window ends at the next later entry of any state in that stride, or at 100 %.
    ``phase_windows`` averages starts and ends over the strides in which the state occurred.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from kneeexo.data import STANDARD_GRAVITY
from kneeexo.io import ResultFileError, open_result, read_attrs, read_group_frame

__all__ = [
    "DEFAULT_MAX_DEVIATION",
    "DEFAULT_MIN_INTERVAL_S",
    "DEFAULT_SKIP_S",
    "DEFAULT_THRESHOLD_FRACTION",
    "GAIT_CYCLE_POINTS",
    "PHASE_LEAD_FRACTION",
    "STATE_NAMES",
    "SUMMARY_CURVES",
    "gait_events",
    "gait_summary",
    "heel_strikes",
    "load_simulation",
    "normalize_stride",
    "phase_entries",
    "phase_windows",
    "steady_strides",
    "strides",
    "toe_offs",
]

# Same codes as kneeexo.control.arrays.STATE_NAMES (analysis imports only io and data; a test
# checks the two stay equal).
STATE_NAMES = ("ES", "MS", "PS", "S", "LP")
DEFAULT_THRESHOLD_FRACTION = 0.1  # of body weight; SCONE GaitMeasure load_threshold
DEFAULT_MIN_INTERVAL_S = 0.1  # SCONE GaitMeasure min_step_duration
# A strike needs a swing before it: the foot unloaded (below the threshold) for at least this
# long. Shorter unloadings are contact bounces, e.g. the heel-toe rocking of a weak calf
# (about 0.15 s in the GAS-weakness gaits), which would otherwise split every stride in two.
DEFAULT_MIN_UNLOADED_S = 0.2
DEFAULT_SKIP_S = 2.0  # strides starting earlier are the initial transient
DEFAULT_MAX_DEVIATION = 0.25  # relative to the median stride duration
PHASE_LEAD_FRACTION = 0.05  # of the stride; see "Phase windows" above
GAIT_CYCLE_POINTS = 101

# summary curve -> (frame group, column prefix, coordinate, factor applied to the signal).
# Angles are in rad (factor converts to deg); moments are divided by body mass afterwards.
_DEG = 180.0 / np.pi
SUMMARY_CURVES: dict[str, tuple[str, str, str, float]] = {
    "hip_flexion_deg": ("coordinates", "q", "hip_flexion", _DEG),
    "knee_flexion_deg": ("coordinates", "q", "knee_angle", -_DEG),
    "ankle_dorsiflexion_deg": ("coordinates", "q", "ankle_angle", _DEG),
    "hip_moment_Nm_per_kg": ("moments", "net", "hip_flexion", -1.0),
    "knee_moment_Nm_per_kg": ("moments", "net", "knee_angle", 1.0),
    "ankle_moment_Nm_per_kg": ("moments", "net", "ankle_angle", -1.0),
}
_SIM_GROUPS = ("coordinates", "moments", "grf", "gait", "com")


# --------------------------------------------------------------------------------------------
# events and strides


def heel_strikes(
    time: np.ndarray,
    fy: np.ndarray,
    threshold_N: float | None = None,
    *,
    body_weight_N: float | None = None,
    threshold_fraction: float = DEFAULT_THRESHOLD_FRACTION,
    min_interval_s: float = DEFAULT_MIN_INTERVAL_S,
    min_unloaded_s: float = DEFAULT_MIN_UNLOADED_S,
) -> np.ndarray:
    """Heel-strike times [s]: upward crossings of ``fy`` [N] through the threshold.

    The threshold is ``threshold_N`` if given, else ``threshold_fraction * body_weight_N``.
    A crossing is ``fy[i-1] < threshold <= fy[i]``, timed by linear interpolation between the
    two samples; crossings closer than ``min_interval_s`` to the last accepted strike, or
    after the foot was unloaded for less than ``min_unloaded_s`` (a bounce, not a swing), are
    ignored. A foot already loaded at the first sample is not a strike; the first unloading
    of a run counts from the first sample.
    """
    t = np.asarray(time, float)
    f = np.asarray(fy, float)
    if t.ndim != 1 or t.shape != f.shape:
        raise ValueError(f"time and fy must be 1-D of equal length; got {t.shape}, {f.shape}")
    if threshold_N is None:
        if body_weight_N is None:
            raise ValueError("heel_strikes needs threshold_N or body_weight_N")
        threshold_N = threshold_fraction * float(body_weight_N)
    thr = float(threshold_N)
    if len(t) < 2:
        return np.empty(0)
    below, above = f[:-1], f[1:]
    # NaN compares False both ways, so a non-finite sample never produces a crossing.
    idx = np.flatnonzero((below < thr) & (above >= thr)) + 1
    frac = (thr - f[idx - 1]) / (f[idx] - f[idx - 1])
    crossings = t[idx - 1] + frac * (t[idx] - t[idx - 1])
    # time the foot went unloaded before each upward crossing (last downward crossing)
    down = np.flatnonzero((below >= thr) & (above < thr)) + 1
    accepted: list[float] = []
    for i, tc in zip(idx, crossings, strict=True):
        before = down[down < i]
        unloaded_since = t[before[-1]] if before.size else t[0]
        if tc - unloaded_since < min_unloaded_s:
            continue
        if not accepted or tc - accepted[-1] >= min_interval_s:
            accepted.append(float(tc))
    return np.asarray(accepted, float)


def toe_offs(time: np.ndarray, fy: np.ndarray, heel_strike_times: np.ndarray,
             threshold_N: float) -> np.ndarray:
    """Toe-off times [s]: the first downward crossing of ``fy`` through the threshold after
    each heel strike (linearly interpolated); a strike whose foot stays loaded to the end of
    the recording has none."""
    t = np.asarray(time, float)
    f = np.asarray(fy, float)
    idx = np.flatnonzero((f[:-1] >= threshold_N) & (f[1:] < threshold_N)) + 1
    frac = (f[idx - 1] - threshold_N) / (f[idx - 1] - f[idx])
    downs = t[idx - 1] + frac * (t[idx] - t[idx - 1])
    out = []
    for hs in np.asarray(heel_strike_times, float):
        later = downs[downs > hs]
        if later.size and (not out or later[0] > out[-1]):
            out.append(float(later[0]))
    return np.asarray(out, float)


def gait_events(frames: Mapping[str, pd.DataFrame], total_mass_kg: float,
                threshold_fraction: float = DEFAULT_THRESHOLD_FRACTION) -> dict[str, np.ndarray]:
    """Heel strikes and toe-offs [s] of both legs, keyed ``heel_strike_r``, ``toe_off_r``, ...
    (the conventions of ``heel_strikes``; frames as ``read_simulation`` gives them)."""
    body_weight = total_mass_kg * STANDARD_GRAVITY
    out = {}
    for leg in ("r", "l"):
        t, fy = _column(frames, "grf", f"fy.{leg}")
        hs = heel_strikes(t, fy, body_weight_N=body_weight, threshold_fraction=threshold_fraction)
        out[f"heel_strike_{leg}"] = hs
        out[f"toe_off_{leg}"] = toe_offs(t, fy, hs, threshold_fraction * body_weight)
    return out


def strides(
    strike_times: np.ndarray,
    skip_s: float = DEFAULT_SKIP_S,
    max_deviation: float = DEFAULT_MAX_DEVIATION,
) -> np.ndarray:
    """Steady strides as an ``(n, 2)`` array of ``[start, end]`` times [s].

    Consecutive strikes of one leg form the candidate strides; those starting before ``skip_s``
    are dropped, then those whose duration differs from the median of the remaining ones by
    more than ``max_deviation`` (a fraction of the median).
    """
    hs = np.sort(np.asarray(strike_times, float))
    pairs = np.column_stack([hs[:-1], hs[1:]]) if len(hs) > 1 else np.empty((0, 2))
    pairs = pairs[pairs[:, 0] >= skip_s]
    if len(pairs) == 0:
        return pairs
    duration = pairs[:, 1] - pairs[:, 0]
    median = float(np.median(duration))
    return pairs[np.abs(duration - median) <= max_deviation * median]


def normalize_stride(
    t: np.ndarray, y: np.ndarray, t0: float, t1: float, n: int = GAIT_CYCLE_POINTS
) -> np.ndarray:
    """``y(t)`` at ``n`` equally spaced points from ``t0`` (0 %) to ``t1`` (100 %), linearly
    interpolated. ``[t0, t1]`` must lie within the samples' time span."""
    t = np.asarray(t, float)
    y = np.asarray(y, float)
    if t.ndim != 1 or t.shape != y.shape:
        raise ValueError(f"t and y must be 1-D of equal length; got {t.shape}, {y.shape}")
    if not t[0] <= t0 < t1 <= t[-1]:
        raise ValueError(f"stride [{t0}, {t1}] is not inside the samples [{t[0]}, {t[-1]}]")
    return np.interp(np.linspace(t0, t1, n), t, y)


# --------------------------------------------------------------------------------------------
# controller phases


def phase_entries(
    time: np.ndarray,
    leg_state: np.ndarray,
    stride_bounds: np.ndarray,
    lead_fraction: float = PHASE_LEAD_FRACTION,
) -> np.ndarray:
    """``(n_strides, 5)`` entry time of ES, MS, PS, S, LP in % of each stride (NaN: not entered).

    An entry is the first sample of a run of a state (state differs from the previous sample);
    per stride ``[t0, t1]`` the first entry in ``[t0 - lead, t1 - lead)``, ``lead =
    lead_fraction * (t1 - t0)``, counts (see the module docstring). Unknown states (-1) are
    never entries.
    """
    t = np.asarray(time, float)
    s = np.asarray(leg_state)
    bounds = np.asarray(stride_bounds, float).reshape(-1, 2)
    change = np.flatnonzero(s[1:] != s[:-1]) + 1
    t_change, s_change = t[change], s[change]
    out = np.full((len(bounds), len(STATE_NAMES)), np.nan)
    for k, (t0, t1) in enumerate(bounds):
        lead = lead_fraction * (t1 - t0)
        inside = (t_change >= t0 - lead) & (t_change < t1 - lead)
        for code in range(len(STATE_NAMES)):
            hits = t_change[inside & (s_change == code)]
            if len(hits):
                out[k, code] = 100.0 * (hits[0] - t0) / (t1 - t0)
    return out


def phase_windows(entries: np.ndarray) -> dict[str, list[float] | None]:
    """Mean ``[start_pct, end_pct]`` per state over strides (None: the state never occurred).

    Per stride a state's window runs from its entry to the next later entry of any state in
    that stride, or to 100 % if none follows.
    """
    e = np.asarray(entries, float).reshape(-1, len(STATE_NAMES))
    windows: dict[str, list[float] | None] = {}
    for code, name in enumerate(STATE_NAMES):
        starts, ends = [], []
        for row in e:
            start = row[code]
            if np.isnan(start):
                continue
            later = row[~np.isnan(row) & (row > start)]
            starts.append(start)
            ends.append(float(later.min()) if len(later) else 100.0)
        windows[name] = [float(np.mean(starts)), float(np.mean(ends))] if starts else None
    return windows


# --------------------------------------------------------------------------------------------
# summary


def load_simulation(
    path: str | os.PathLike[str],
) -> tuple[dict[str, pd.DataFrame], dict[str, Any]]:
    """The frames (as ``kneeexo.sim.output.read_simulation`` gives them, for the groups the
    analysis uses) and the root attributes of a simulation result file.

    Reads through ``kneeexo.io`` only, so the analysis does not import the simulator.
    Raises ``ResultFileError`` for a result that is not a simulation.
    """
    with open_result(path) as fh:
        attrs = read_attrs(fh)
        if attrs.get("kind") != "simulation":
            raise ResultFileError(f"{path}: a {attrs.get('kind')!r} result, expected a simulation")
        missing = [g for g in _SIM_GROUPS if g not in fh]
        if missing:
            raise ResultFileError(f"{path}: simulation result without groups {missing}")
        frames = {group: read_group_frame(fh, group) for group in _SIM_GROUPS}
    # Every column the analysis reads, checked here so that a file with a group but without
    # one of its datasets is a one-line ResultFileError naming the file (it used to be a
    # KeyError traceback from _column in `kneeexo gait-summary` and `kneeexo exo-track`).
    absent = [f"{group}/{column}" for group, columns in _required_columns().items()
              for column in columns if column not in frames[group].columns]
    if absent:
        raise ResultFileError(f"{path}: simulation result without {', '.join(absent)}")
    return frames, attrs


def _required_columns() -> dict[str, list[str]]:
    """The frame columns (group -> names) that the gait analysis reads, for both legs."""
    need: dict[str, list[str]] = {"com": ["position.x"], "grf": [], "gait": []}
    for leg in ("r", "l"):
        need["grf"].append(f"fy.{leg}")
        need["gait"].append(f"leg_state.{leg}")
        for group, prefix, coordinate, _ in SUMMARY_CURVES.values():
            need.setdefault(group, []).append(f"{prefix}.{coordinate}_{leg}")
    return need


def _column(
    frames: Mapping[str, pd.DataFrame], group: str, column: str
) -> tuple[np.ndarray, np.ndarray]:
    frame = frames[group]
    if column not in frame.columns:
        raise KeyError(f"group {group!r} has no column {column!r}; columns: {list(frame.columns)}")
    return frame.index.to_numpy(dtype=float), frame[column].to_numpy()


def _fell(attrs: Mapping[str, Any]) -> bool:
    if "status_name" in attrs:
        return str(attrs["status_name"]) != "completed"
    if "status" in attrs:
        return int(attrs["status"]) != 0  # kneeexo.sim.engine.COMPLETED
    raise ValueError("simulation attrs need 'status_name' or 'status'")


def _com_speed(t: np.ndarray, x: np.ndarray, t0: float, t1: float) -> float | None:
    if t1 <= t0:
        return None
    speed = float((np.interp(t1, t, x) - np.interp(t0, t, x)) / (t1 - t0))
    return speed if np.isfinite(speed) else None


def _steady(frames: Mapping[str, pd.DataFrame], mass: float, leg: str, skip_s: float,
            max_deviation: float, threshold_fraction: float, min_interval_s: float
            ) -> tuple[np.ndarray, dict[str, tuple[np.ndarray, np.ndarray]]]:
    """Steady stride bounds and the summary signals (time, values) of one leg."""
    t_grf, fy = _column(frames, "grf", f"fy.{leg}")
    hs = heel_strikes(t_grf, fy, body_weight_N=mass * STANDARD_GRAVITY,
                      threshold_fraction=threshold_fraction, min_interval_s=min_interval_s)
    bounds = strides(hs, skip_s=skip_s, max_deviation=max_deviation)
    signals = {}
    for name, (group, prefix, coordinate, factor) in SUMMARY_CURVES.items():
        t, y = _column(frames, group, f"{prefix}.{coordinate}_{leg}")
        y = factor * y.astype(float)
        signals[name] = (t, y / mass if group == "moments" else y)
    kept = [(t0, t1) for t0, t1 in bounds
            if all(np.all(np.isfinite(normalize_stride(t, y, t0, t1)))
                   for t, y in signals.values())]
    return np.asarray(kept, float).reshape(-1, 2), signals


def steady_strides(
    frames: Mapping[str, pd.DataFrame],
    total_mass_kg: float,
    leg: str = "r",
    *,
    skip_s: float = DEFAULT_SKIP_S,
    max_deviation: float = DEFAULT_MAX_DEVIATION,
    threshold_fraction: float = DEFAULT_THRESHOLD_FRACTION,
    min_interval_s: float = DEFAULT_MIN_INTERVAL_S,
) -> np.ndarray:
    """``(n, 2)`` start/end times [s] of the steady strides ``gait_summary`` averages over:
    heel strikes, ``strides``, then strides with a non-finite sample in any summary curve
    dropped (same settings and defaults as ``gait_summary``)."""
    return _steady(frames, float(total_mass_kg), leg, skip_s, max_deviation,
                   threshold_fraction, min_interval_s)[0]


def gait_summary(
    source: str | os.PathLike[str] | Mapping[str, pd.DataFrame],
    leg: str = "r",
    *,
    attrs: Mapping[str, Any] | None = None,
    skip_s: float = DEFAULT_SKIP_S,
    max_deviation: float = DEFAULT_MAX_DEVIATION,
    threshold_fraction: float = DEFAULT_THRESHOLD_FRACTION,
    min_interval_s: float = DEFAULT_MIN_INTERVAL_S,
) -> dict[str, Any]:
    """Speed, strides, mean joint curves and controller phase windows of one leg, JSON-ready.

    ``source`` is a simulation HDF5 file, or frames as returned by
    ``kneeexo.sim.output.read_simulation`` (groups coordinates, moments, grf, gait, com) with
    the file's root ``attrs`` (needed: ``total_mass_kg`` and ``status_name`` or ``status``;
    ``simulated_s`` defaults to the recorded time span).

    Keys: ``speed_m_per_s`` (COM x displacement / time from the first steady stride's start to
    the last one's end, or over the whole recording if there is no steady stride; None if
    undefined), ``walked_s``, ``fell``, ``strides`` (number of steady strides),
    ``gait_cycle_pct`` (101 values 0..100), the curves of ``SUMMARY_CURVES`` (mean over the
    steady strides, 101 values each), ``phase_windows`` (state -> [start_pct, end_pct] or
    None), ``stride_duration_s`` (mean) and ``cadence_steps_per_min`` (2 steps per stride).
    With no steady stride the curves are empty lists, ``strides`` is 0, the phase windows and
    the stride duration and cadence are None. No value is NaN (see the module docstring).
    """
    if isinstance(source, str | os.PathLike):
        frames, file_attrs = load_simulation(source)
        attrs = file_attrs if attrs is None else {**file_attrs, **attrs}
    else:
        frames = source
        if attrs is None:
            raise ValueError("gait_summary of in-memory frames needs the file's attrs")
    if "total_mass_kg" not in attrs:
        raise ValueError("simulation attrs need 'total_mass_kg'")
    mass = float(attrs["total_mass_kg"])
    fell = _fell(attrs)

    bounds, signals = _steady(frames, mass, leg, skip_s, max_deviation, threshold_fraction,
                              min_interval_s)
    curves: dict[str, list[np.ndarray]] = {name: [] for name in SUMMARY_CURVES}
    for t0, t1 in bounds:
        for name, (t, y) in signals.items():
            curves[name].append(normalize_stride(t, y, t0, t1))
    t_grf = frames["grf"].index.to_numpy(dtype=float)

    t_com, com_x = _column(frames, "com", "position.x")
    if len(bounds):
        speed = _com_speed(t_com, com_x, bounds[0, 0], bounds[-1, 1])
    else:
        speed = _com_speed(t_com, com_x, t_com[0], t_com[-1]) if len(t_com) > 1 else None

    t_state, state = _column(frames, "gait", f"leg_state.{leg}")
    windows = phase_windows(phase_entries(t_state, state, bounds))

    walked = attrs.get("simulated_s")
    walked_s = float(walked) if walked is not None else float(t_grf[-1] - t_grf[0])
    steady = len(bounds) > 0
    duration = float(np.mean(bounds[:, 1] - bounds[:, 0])) if steady else None
    summary: dict[str, Any] = {
        "speed_m_per_s": speed,
        "walked_s": walked_s,
        "fell": fell,
        "strides": int(len(bounds)),
        "gait_cycle_pct": np.linspace(0.0, 100.0, GAIT_CYCLE_POINTS).tolist(),
    }
    for name, rows in curves.items():
        summary[name] = np.mean(rows, axis=0).tolist() if steady else []
    summary["phase_windows"] = windows
    summary["stride_duration_s"] = duration
    summary["cadence_steps_per_min"] = 120.0 / duration if duration else None
    return summary
