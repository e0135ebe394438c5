"""Loader for config/exo.yaml: strict (unknown keys, missing keys and wrong types are errors).

Every error is one line: ``<file>: <key path>: <problem>; accepted: <values>``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from kneeexo.exo.dynamics import ExoParams
from kneeexo.exo.impedance import ImpedanceSet
from kneeexo.exo.schedule import Stage
from kneeexo.exo.tracking import JOINTS, TORQUE_REFERENCES, Disturbance


class ExoConfigError(ValueError):
    """A config/exo.yaml problem (message names the file, the key path and accepted values)."""


@dataclass(frozen=True)
class TrackingSettings:
    cycle_s: float
    n_cycles: int
    step_max_s: float
    body_mass_kg: float
    torque_reference: str
    desired_torque_scale: float
    recovery_fraction: float


@dataclass(frozen=True)
class ExoConfig:
    exo: ExoParams
    impedance_sets: tuple[ImpedanceSet, ...]
    disturbance: Disturbance
    tracking: TrackingSettings
    stages: tuple[Stage, ...]
    source: str  # the file it was read from


class _Reader:
    def __init__(self, path: str) -> None:
        self.path = path

    def fail(self, key: str, problem: str, accepted: str) -> ExoConfigError:
        return ExoConfigError(f"{self.path}: {key}: {problem}; accepted: {accepted}")

    def mapping(self, value: Any, key: str, keys: tuple[str, ...]) -> dict:
        accepted = "a mapping with keys " + ", ".join(keys)
        if not isinstance(value, dict):
            raise self.fail(key or "<top>", f"expected a mapping, got {value!r}", accepted)
        for k in value:
            if k not in keys:
                raise self.fail(f"{key}.{k}".lstrip("."), "unknown key", ", ".join(keys))
        for k in keys:
            if k not in value:
                raise self.fail(f"{key}.{k}".lstrip("."), "missing key", accepted)
        return value

    def number(self, value: Any, key: str, lo: float = -math.inf, hi: float = math.inf,
               lo_open: bool = False) -> float:
        parts = ["a number"]
        if lo > -math.inf:
            parts.append(f"{'>' if lo_open else '>='} {lo:g}")
        if hi < math.inf:
            parts.append(f"<= {hi:g}")
        accepted = " ".join(parts)
        ok_type = isinstance(value, int | float) and not isinstance(value, bool)
        if not ok_type or not math.isfinite(value):
            raise self.fail(key, f"expected a number, got {value!r}", accepted)
        if value < lo or (lo_open and value == lo) or value > hi:
            raise self.fail(key, f"out of range: {value!r}", accepted)
        return float(value)

    def integer(self, value: Any, key: str, lo: int) -> int:
        if not isinstance(value, int) or isinstance(value, bool) or value < lo:
            raise self.fail(key, f"expected an integer >= {lo}, got {value!r}", f"integer >= {lo}")
        return value

    def choice(self, value: Any, key: str, choices: tuple[str, ...]) -> str:
        if value not in choices or not isinstance(value, str):
            raise self.fail(key, f"got {value!r}", " | ".join(choices))
        return value

    def seq(self, value: Any, key: str, length: int | None = None) -> list:
        what = f"a list of {length}" if length else "a non-empty list"
        if not isinstance(value, list) or not value or (length and len(value) != length):
            raise self.fail(key, f"expected {what}, got {value!r}", what)
        return value


def _segment(r: _Reader, v: Any, key: str) -> dict[str, float]:
    m = r.mapping(v, key, ("length_m", "com_m", "mass_kg", "inertia_kgm2"))
    out = {k: r.number(m[k], f"{key}.{k}", lo=0.0, lo_open=True) for k in m}
    if out["com_m"] > out["length_m"]:
        raise r.fail(f"{key}.com_m", "centre of mass beyond the segment", f"<= {key}.length_m")
    return out


def load_exo_config(path: str | Path) -> ExoConfig:
    """Read and validate an exo config file (see config/exo.yaml for every key)."""
    r = _Reader(str(path))
    try:
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise ExoConfigError(f"{path}: cannot read YAML: {' '.join(str(exc).split())}") from None
    top = r.mapping(raw, "", ("exo", "impedance_sets", "disturbance", "tracking", "stages"))

    e = r.mapping(top["exo"], "exo", ("gravity_m_per_s2", "thigh", "shank"))
    th, sh = _segment(r, e["thigh"], "exo.thigh"), _segment(r, e["shank"], "exo.shank")
    exo = ExoParams(
        thigh_length_m=th["length_m"], thigh_com_m=th["com_m"], thigh_mass_kg=th["mass_kg"],
        thigh_inertia_kgm2=th["inertia_kgm2"], shank_length_m=sh["length_m"],
        shank_com_m=sh["com_m"], shank_mass_kg=sh["mass_kg"],
        shank_inertia_kgm2=sh["inertia_kgm2"],
        gravity_m_per_s2=r.number(e["gravity_m_per_s2"], "exo.gravity_m_per_s2", lo=0.0),
    )

    sets = []
    for i, item in enumerate(r.seq(top["impedance_sets"], "impedance_sets")):
        key = f"impedance_sets[{i}]"
        m = r.mapping(item, key, ("B_d", "K_d"))
        sets.append(ImpedanceSet(r.number(m["B_d"], f"{key}.B_d", lo=0.0),
                                 r.number(m["K_d"], f"{key}.K_d", lo=0.0)))

    d = r.mapping(top["disturbance"], "disturbance",
                  ("joint", "window_pct", "amplitude_Nm", "frequency_Hz"))
    win = r.seq(d["window_pct"], "disturbance.window_pct", 2)
    start = r.number(win[0], "disturbance.window_pct[0]", lo=0.0, hi=100.0)
    end = r.number(win[1], "disturbance.window_pct[1]", lo=start, hi=100.0, lo_open=True)
    disturbance = Disturbance(
        amplitude_Nm=r.number(d["amplitude_Nm"], "disturbance.amplitude_Nm"),
        frequency_Hz=r.number(d["frequency_Hz"], "disturbance.frequency_Hz", lo=0.0),
        window_pct=(start, end),
        joint=r.choice(d["joint"], "disturbance.joint", tuple(JOINTS)),
    )

    t = r.mapping(top["tracking"], "tracking", tuple(TrackingSettings.__dataclass_fields__))
    tracking = TrackingSettings(
        cycle_s=r.number(t["cycle_s"], "tracking.cycle_s", lo=0.0, lo_open=True),
        n_cycles=r.integer(t["n_cycles"], "tracking.n_cycles", 1),
        step_max_s=r.number(t["step_max_s"], "tracking.step_max_s", lo=0.0, hi=0.01, lo_open=True),
        body_mass_kg=r.number(t["body_mass_kg"], "tracking.body_mass_kg", lo=0.0, lo_open=True),
        torque_reference=r.choice(t["torque_reference"], "tracking.torque_reference",
                                  TORQUE_REFERENCES),
        desired_torque_scale=r.number(t["desired_torque_scale"], "tracking.desired_torque_scale"),
        recovery_fraction=r.number(t["recovery_fraction"], "tracking.recovery_fraction",
                                   lo=0.0, hi=1.0, lo_open=True),
    )

    stages = []
    for i, item in enumerate(r.seq(top["stages"], "stages")):
        key = f"stages[{i}]"
        m = r.mapping(item, key, ("name", "B_d", "K_d", "blend"))
        if not isinstance(m["name"], str) or not m["name"]:
            raise r.fail(f"{key}.name", f"expected a non-empty string, got {m['name']!r}", "text")
        stages.append(Stage(m["name"], r.number(m["B_d"], f"{key}.B_d", lo=0.0),
                            r.number(m["K_d"], f"{key}.K_d", lo=0.0),
                            r.number(m["blend"], f"{key}.blend", lo=0.0, hi=1.0)))
    return ExoConfig(exo, tuple(sets), disturbance, tracking, tuple(stages), str(path))
