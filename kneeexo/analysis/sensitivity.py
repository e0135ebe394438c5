"""The sensitivity matrix (the paper's Table 2): how each impairment changes the knee per phase.

Quantities (right leg, steady strides, see ``kneeexo.analysis.gait``)
=====================================================================

``knee_angle``   [deg]      mean knee flexion angle over a phase window (flexion positive).
``knee_moment``  [N*m/kg]   mean MAGNITUDE of the net internal knee moment over a phase window
                            (muscles + ligaments, per kg body mass). The magnitude, because the
                            moment changes sign within a phase (extension in early stance,
                            flexion at the end of swing) and "a larger knee moment" means more
                            load on the knee whichever its direction.
``speed``        [%]        self-selected walking speed (COM over the steady strides), phase
                            ``all``, as a change in percent of the normal speed.

Phase windows are the controller states ES, MS, PS, S, LP of the right leg, in % of the gait
cycle, each scenario with its own windows (``gait_summary``'s ``phase_windows``). A phase mean
is the integral of the piecewise-linear mean curve over the window divided by its width.

Delta and grading
=================

``delta = value(impaired) - value(normal)`` (speed: ``100 * (v_imp - v_normal) / v_normal``).
With several seeds per scenario the values are averaged over the seeds that walked (normal
too), ``spread`` is the standard deviation over those seeds of the impaired value (``ddof=1``;
empty for one seed).

The intensity is the number of thresholds ``|delta|`` reaches (0-3); the sign is ``+`` for an
enhancement (more knee flexion, a larger knee moment, faster walking), ``-`` for an obstruction
and ``0`` below the first threshold. Default thresholds (config ``sensitivity``), chosen as
fractions of the normative inter-subject spread and of clinically meaningful changes:

- knee angle 2 / 5 / 10 deg: 2 deg is the kinematic error gait laboratories consider
  acceptable, 5 deg the limit of "reasonable" error (McGinley et al. 2009, Gait Posture 29:360);
  10 deg is 1.6 SD of the normative knee flexion (mean SD 6.3 deg over the cycle, Schwartz et
  al. 2008, free speed).
- knee moment 0.04 / 0.10 / 0.20 N*m/kg: about 1/3, 0.9 and 1.7 times the normative SD of the
  knee moment (mean 0.115 N*m/kg over the cycle, Schwartz et al. 2008, free speed), the same
  fractions of the normative spread as the angle thresholds.
- speed 4 / 8 / 20 %: 0.05 m/s and 0.10 m/s are the small and substantial meaningful changes
  of gait speed (Perera et al. 2006, J Am Geriatr Soc 54:743), 4 % and 8 % of ~1.2 m/s;
  20 % marks a severe slowing.

A phase that only one of the two gaits enters (the controller may go S -> ES directly,
skipping LP) is compared over that gait's window, i.e. over the same part of the gait cycle in
both, and ``note`` says so (e.g. "LP not entered by the normal gait: both over the scenario's
LP window 74-100 %").

Cells that cannot be graded carry ``intensity`` and ``sign`` empty and say why in ``note``:
``fell`` (no seed of the scenario walked the full duration with steady strides: the cell is
marked, never graded), ``normal fell`` (the reference itself did not walk), ``phase not
entered`` (neither gait entered the state in its steady strides).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from kneeexo.analysis.gait import STATE_NAMES

__all__ = [
    "COLUMNS",
    "DEFAULT_THRESHOLDS",
    "QUANTITIES",
    "UNITS",
    "Cell",
    "grade",
    "phase_mean",
    "scenario_values",
    "sensitivity_rows",
    "validate_thresholds",
]

QUANTITIES = ("knee_angle", "knee_moment", "speed")
UNITS = {"knee_angle": "deg", "knee_moment": "N*m/kg", "speed": "%"}
# config keys of the thresholds (config section `sensitivity`), in physical units
THRESHOLD_KEYS = {"knee_angle": "knee_angle_deg", "knee_moment": "knee_moment_Nm_per_kg",
                  "speed": "speed_pct"}
DEFAULT_THRESHOLDS = {"knee_angle": (2.0, 5.0, 10.0), "knee_moment": (0.04, 0.10, 0.20),
                      "speed": (4.0, 8.0, 20.0)}
COLUMNS = ("scenario", "muscle", "impairment", "severity", "quantity", "phase", "delta", "unit",
           "intensity", "sign", "n_seeds", "spread", "walked", "note")
_CURVES = {"knee_angle": "knee_flexion_deg", "knee_moment": "knee_moment_Nm_per_kg"}


class SensitivityError(ValueError):
    """Invalid grading thresholds; the message names the source and the key."""


def validate_thresholds(section: Mapping[str, Any] | None,
                        source: str = "config") -> dict[str, tuple[float, float, float]]:
    """The thresholds of config section ``sensitivity`` (defaults for missing keys), per
    quantity: three increasing positive numbers."""
    section = dict(section or {})
    unknown = sorted(set(section) - set(THRESHOLD_KEYS.values()))
    if unknown:
        raise SensitivityError(f"{source}: sensitivity.{unknown[0]}: unknown key; accepted: "
                               f"{', '.join(THRESHOLD_KEYS.values())}")
    out = {}
    for quantity, key in THRESHOLD_KEYS.items():
        values = section.get(key, DEFAULT_THRESHOLDS[quantity])
        ok = (isinstance(values, Sequence) and len(values) == 3
              and all(isinstance(v, int | float) and not isinstance(v, bool) for v in values))
        if ok:
            t = tuple(float(v) for v in values)
            ok = t[0] > 0 and t[0] < t[1] < t[2] and all(np.isfinite(t))
        if not ok:
            raise SensitivityError(f"{source}: sensitivity.{key}: {values!r}; accepted: three "
                                   f"increasing positive numbers in {UNITS[quantity]}")
        out[quantity] = t
    return out


def phase_mean(pct: Sequence[float], curve: Sequence[float],
               window: Sequence[float] | None) -> float | None:
    """Mean of the piecewise-linear ``curve`` over ``window = [start, end]`` in % of the
    cycle (clipped to the cycle). None if there is no window, curve or width."""
    if window is None or len(curve) == 0:
        return None
    x = np.asarray(pct, float)
    y = np.asarray(curve, float)
    a, b = max(float(window[0]), x[0]), min(float(window[1]), x[-1])
    if not b > a:
        return None
    inner = (x > a) & (x < b)
    xs = np.concatenate(([a], x[inner], [b]))
    ys = np.interp(xs, x, y)
    return float(np.sum(0.5 * (ys[1:] + ys[:-1]) * np.diff(xs)) / (b - a))


def walked(summary: Mapping[str, Any]) -> bool:
    """A gait counts when it did not fall and has at least one steady stride."""
    return not summary.get("fell", True) and int(summary.get("strides", 0)) > 0


def scenario_values(summary: Mapping[str, Any]) -> dict[str, Any]:
    """Per quantity the values the table compares: ``{"knee_angle": {phase: v | None}, ...,
    "speed": v | None}``."""
    out: dict[str, Any] = {q: {ph: _phase_value(summary, q, ph) for ph in STATE_NAMES}
                           for q in _CURVES}
    out["speed"] = summary.get("speed_m_per_s")
    return out


def _phase_value(summary: Mapping[str, Any], quantity: str, phase: str,
                 window: Sequence[float] | None = None) -> float | None:
    """The phase mean of ``quantity`` (knee angle, or the knee moment's magnitude) over the
    summary's own window of ``phase``, or over ``window`` if given."""
    curve = np.asarray(summary.get(_CURVES[quantity]) or [], float)
    if quantity == "knee_moment":
        curve = np.abs(curve)
    if window is None:
        window = (summary.get("phase_windows") or {}).get(phase)
    return phase_mean(summary["gait_cycle_pct"], curve, window)


def grade(delta: float, thresholds: Sequence[float]) -> tuple[int, str]:
    """Intensity (how many thresholds |delta| reaches, 0-3) and sign (+, - or 0)."""
    intensity = int(sum(abs(delta) >= t for t in thresholds))
    sign = "0" if intensity == 0 else ("+" if delta > 0 else "-")
    return intensity, sign


@dataclass(frozen=True)
class Cell:
    """The scenario facts a row needs (from kneeexo.scenarios.Scenario)."""

    name: str
    muscle: str
    impairment: str
    severity: str


def _shared_window(summaries: Sequence[Mapping[str, Any]], phase: str) -> list[float] | None:
    """The mean window of ``phase`` over the summaries that entered it (None if none did)."""
    windows = [s["phase_windows"][phase] for s in summaries
               if (s.get("phase_windows") or {}).get(phase) is not None]
    return np.mean(windows, axis=0).tolist() if windows else None


def _phase_values(summaries: Sequence[Mapping[str, Any]], quantity: str, phase: str,
                  window: list[float] | None = None) -> list[float | None]:
    """Per summary the phase mean of ``quantity`` over its own window, or over ``window``."""
    return [_phase_value(s, quantity, phase, window) for s in summaries]


def sensitivity_rows(cells: Sequence[Cell], normal: Sequence[Mapping[str, Any]],
                     impaired: Mapping[str, Sequence[Mapping[str, Any]]],
                     thresholds: Mapping[str, Sequence[float]] | None = None
                     ) -> list[dict[str, Any]]:
    """One row per impaired scenario x quantity x phase (``COLUMNS``), from the gait
    summaries of every seed of the normal gait and of each scenario (``impaired[name]``)."""
    thresholds = dict(DEFAULT_THRESHOLDS if thresholds is None else thresholds)
    ref_runs = [s for s in normal if walked(s)]
    rows = []
    for cell in cells:
        runs = [s for s in impaired[cell.name] if walked(s)]
        n_total = len(impaired[cell.name])
        for quantity in QUANTITIES:
            for phase in (("all",) if quantity == "speed" else STATE_NAMES):
                row = {"scenario": cell.name, "muscle": cell.muscle,
                       "impairment": cell.impairment, "severity": cell.severity,
                       "quantity": quantity, "phase": phase, "delta": None,
                       "unit": UNITS[quantity], "intensity": None, "sign": "",
                       "n_seeds": len(runs), "spread": None, "walked": len(runs) > 0,
                       "note": ""}
                if not runs:
                    row["note"] = "fell"
                elif not ref_runs:
                    row["note"] = "normal fell"
                elif quantity == "speed":
                    _grade_row(row, [r.get("speed_m_per_s") for r in runs],
                               [r.get("speed_m_per_s") for r in ref_runs], thresholds[quantity])
                else:
                    _phase_row(row, quantity, phase, runs, ref_runs, thresholds[quantity])
                if row["walked"] and len(runs) < n_total:
                    fell = f"{n_total - len(runs)} of {n_total} seeds fell"
                    row["note"] = f"{row['note']}; {fell}" if row["note"] else fell
                rows.append(row)
    return rows


def _phase_row(row: dict[str, Any], quantity: str, phase: str, runs: list,
               ref_runs: list, thresholds: Sequence[float]) -> None:
    """A phase cell; a phase that only one of the two gaits entered is compared over that
    gait's window (the same part of the cycle in both), and the note says so."""
    own, ref_own = _shared_window(runs, phase), _shared_window(ref_runs, phase)
    if own is None and ref_own is None:
        row["note"] = "phase not entered"
        return
    window = None if (own is not None and ref_own is not None) else (own or ref_own)
    if window is not None:
        row["note"] = (f"{phase} not entered by the "
                       f"{'normal gait' if ref_own is None else 'scenario'}: both over the "
                       f"{'scenario' if ref_own is None else 'normal gait'}'s {phase} window "
                       f"{window[0]:.0f}-{window[1]:.0f} %")
    _grade_row(row, _phase_values(runs, quantity, phase, window),
               _phase_values(ref_runs, quantity, phase, window), thresholds)


def _grade_row(row: dict[str, Any], values: list[float | None], ref_values: list[float | None],
               thresholds: Sequence[float]) -> None:
    if any(v is None for v in values) or any(v is None for v in ref_values):
        # a seed without the phase's window (or speed) counts as missing, not as zero
        values = [v for v in values if v is not None]
        ref_values = [v for v in ref_values if v is not None]
    if not values or not ref_values:
        row["note"] = row["note"] or "no value"
        return
    v = np.asarray(values, float)
    ref = float(np.mean(ref_values))
    if row["quantity"] == "speed":
        if ref <= 0:
            row["note"] = "no speed"
            return
        v = 100.0 * (v - ref) / ref
        ref = 0.0
    row["delta"] = float(np.mean(v) - ref)
    row["spread"] = float(np.std(v, ddof=1)) if len(v) > 1 else None
    row["intensity"], row["sign"] = grade(row["delta"], thresholds)
