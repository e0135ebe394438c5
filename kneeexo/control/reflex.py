"""Reflex controller structure (data) -> parameter names and kernel arrays.

A structure file (config/controller/*.yaml) declares which law acts on which muscle in which
gait states; `build_reflex` compiles it with a parameter assignment into `ControllerArrays`
for the compiled loop. Both legs share the parameters (symmetric controller).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from kneeexo.control.arrays import (
    LAW_CONSTANT,
    LAW_FORCE,
    LAW_LENGTH,
    LAW_PD,
    LAW_VELOCITY,
    REFLEX,
    STATE_NAMES,
    ControllerArrays,
    law_tables,
)
from kneeexo.model.spec import Model, vector_length

LAW_KINDS = {"constant": LAW_CONSTANT, "force": LAW_FORCE, "length": LAW_LENGTH,
             "velocity": LAW_VELOCITY, "pd": LAW_PD}
LAW_SYMBOLS = {"constant": ("C0",), "force": ("KF",), "length": ("KL", "L0"),
               "velocity": ("KV",), "pd": ("KP", "KV", "P0")}
THRESHOLDS = ("stance_load_threshold", "swing_load_threshold", "landing_threshold",
              "late_stance_threshold")
LAW_KEYS = {"states", "target", "source", "law", "positive"}


class StructureError(ValueError):
    """A controller structure file that cannot be used."""


@dataclass
class Structure:
    name: str
    laws: list[dict[str, Any]]          # expanded: one entry per (target muscle base name)
    delay_by_joint_s: dict[str, float]
    pd_delay_s: float
    most_proximal_joint: dict[str, str]
    excitation_range: tuple[float, float]
    path: str

    def parameter_names(self) -> list[str]:
        """Controller parameter names in a fixed order: thresholds, then the laws' symbols."""
        names = list(THRESHOLDS)
        for law in self.laws:
            for sym in LAW_SYMBOLS[law["law"]]:
                names.append(f"{law['prefix']}.{sym}")
        return names


def _mask(states: list[str]) -> tuple[int, str]:
    bits = 0
    for s in states:
        bits |= 1 << STATE_NAMES.index(s)
    return bits, "S" + "".join("1" if bits >> k & 1 else "0" for k in range(4, -1, -1))


def load_structure(path: str | Path, muscles: list[str]) -> Structure:
    """Read a structure file; `muscles` are the base names (hamstrings, ...) of the model."""
    path = Path(path)
    try:
        src = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise StructureError(f"{path}: controller structure file not found") from None
    laws = []
    for k, law in enumerate(src.get("laws", [])):
        where = f"{path}: laws[{k}]"
        unknown = set(law) - LAW_KEYS
        if unknown:
            raise StructureError(f"{where}: unknown keys {sorted(unknown)}; accepted: "
                                 f"{sorted(LAW_KEYS)}")
        if law.get("law") not in LAW_KINDS:
            raise StructureError(f"{where}.law: {law.get('law')!r}; accepted: "
                                 f"{', '.join(LAW_KINDS)}")
        bad = [s for s in law.get("states", []) if s not in STATE_NAMES]
        if bad or not law.get("states"):
            raise StructureError(f"{where}.states: {bad or 'empty'}; accepted: "
                                 f"{', '.join(STATE_NAMES)}")
        bits, mask = _mask(law["states"])
        targets = muscles if law.get("target") == "all" else [law.get("target")]
        for t in targets + ([law["source"]] if "source" in law else []):
            if t not in muscles:
                raise StructureError(f"{where}: unknown muscle {t!r}; accepted: all, "
                                     f"{', '.join(muscles)}")
        for t in targets:
            src_m = law.get("source", t)
            if law["law"] == "pd":
                prefix = f"{mask}.{t}-pelvis_tilt"
            elif src_m != t:
                prefix = f"{mask}.{t}-{src_m}"
            else:
                prefix = f"{mask}.{t}"
            laws.append(dict(law=law["law"], target=t, source=src_m, bits=bits, prefix=prefix,
                             positive=bool(law.get("positive", False))))
    return Structure(name=str(src.get("name", path.stem)), laws=laws,
                     delay_by_joint_s=dict(src["delay_by_joint_s"]),
                     pd_delay_s=float(src["pd_delay_s"]),
                     most_proximal_joint=dict(src["most_proximal_joint"]),
                     excitation_range=tuple(src.get("excitation_range", (0.0, 1.0))),
                     path=str(path))


def leg_length(model: Model) -> float:
    """SCONE leg length: ankle-to-knee plus knee-to-hip joint distances at q = 0 [m]."""
    from kneeexo.model.skeleton import forward_kinematics

    s = forward_kinematics(model.arrays, np.zeros(model.nq))
    foot, thigh = model.arrays.leg_foot_seg[0], model.arrays.leg_thigh_seg[0]
    shank = model.arrays.seg_parent[foot]
    return (vector_length(s.seg_org[foot] - s.seg_org[shank])
            + vector_length(s.seg_org[shank] - s.seg_org[thigh]))


def build_reflex(model: Model, structure: Structure, values: dict[str, float],
                 step_hz: int) -> ControllerArrays:
    """Kernel arrays of the reflex controller for one parameter assignment."""
    missing = [n for n in structure.parameter_names() if n not in values]
    if missing:
        raise KeyError(f"controller parameters missing: {', '.join(missing)}")
    base = [n[:-2] for n in model.muscle_names]
    rows = []
    for law in structure.laws:
        kind = LAW_KINDS[law["law"]]
        p = law["prefix"]
        if kind == LAW_PD:
            delay = structure.pd_delay_s
        else:
            delay = structure.delay_by_joint_s[structure.most_proximal_joint[law["source"]]]
        gain = values[f"{p}.{LAW_SYMBOLS[law['law']][0]}"]
        offset = values.get(f"{p}.L0", values.get(f"{p}.P0", 0.0)) if kind in (
            LAW_LENGTH, LAW_PD) else 0.0
        gain2 = values[f"{p}.KV"] if kind == LAW_PD else 0.0
        for side in ("r", "l"):
            tgt = model.muscle_names.index(f"{law['target']}_{side}")
            src = model.muscle_names.index(f"{law['source']}_{side}")
            rows.append((tgt, law["bits"], kind, src, int(round(delay * step_hz)), gain, offset,
                         gain2, int(law["positive"])))
    a = list(zip(*rows, strict=True))
    i64 = lambda k: np.array(a[k], np.int64)  # noqa: E731
    f64 = lambda k: np.array(a[k], float)  # noqa: E731
    nbuf = int(max(a[4])) + 2
    law_leg = model.arrays.mus_leg[i64(0)]
    return ControllerArrays(
        kind=REFLEX, u_min=float(structure.excitation_range[0]),
        u_max=float(structure.excitation_range[1]), ol_time=np.zeros(1),
        ol_u=np.zeros((1, len(base))), law_target=i64(0), law_mask=i64(1), law_kind=i64(2),
        law_source=i64(3), law_delay=i64(4), law_gain=f64(5), law_offset=f64(6),
        law_gain2=f64(7), law_positive=i64(8), law_leg=law_leg,
        **law_tables(i64(0), i64(1), i64(2), f64(5), law_leg, len(base)),
        thresholds=np.array([values[t] for t in THRESHOLDS], float),
        leg_length=leg_length(model),
        init_state=-np.ones(2, np.int64), nbuf=nbuf,
    )
