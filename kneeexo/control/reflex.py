"""Reflex controller structure (data) -> parameter names and kernel arrays.

A structure file (config/controller/*.yaml) declares which law acts on which muscle in which
gait states; `build_reflex` compiles it with a parameter assignment into `ControllerArrays`
for the compiled loop. Both legs share the parameters (symmetric controller).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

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
    constant_cells,
    constant_sums,
    state_law_lists,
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


class ReflexLayout(NamedTuple):
    """What build_reflex takes from the model and the structure alone, for every parameter
    assignment of one (model, structure, step rate): the laws' rows, the parameter names
    their values come from, and the per-leg, per-state law lists (kneeexo.control.arrays)."""

    target: np.ndarray          # (nlaw,) per row: target muscle, state mask, law kind,
    mask: np.ndarray            # source muscle, delay [steps], positive-only flag, leg
    kind: np.ndarray
    source: np.ndarray
    delay: np.ndarray
    positive: np.ndarray
    leg: np.ndarray
    gain_name: list[str]        # (nlaw,) parameter of the gain
    offset_names: list[tuple[str, ...]]  # (nlaw,) the offset's names, first present wins
    gain2_name: list[str | None]         # (nlaw,) the PD law's velocity gain
    const_cells: tuple[np.ndarray, np.ndarray, np.ndarray]  # kneeexo.control.arrays.constant_cells
    state_law_adr: np.ndarray
    state_law: np.ndarray
    nbuf: int
    nmus: int
    leg_length: float
    parameter_names: list[str]


def reflex_layout(model: Model, structure: Structure, step_hz: int) -> ReflexLayout:
    """The parameter-independent part of build_reflex (computed once per optimization: it
    was half of a candidate's set-up time)."""
    rows = []
    names: list[tuple[str, tuple[str, ...], str | None]] = []
    for law in structure.laws:
        kind = LAW_KINDS[law["law"]]
        p = law["prefix"]
        if kind == LAW_PD:
            delay = structure.pd_delay_s
        else:
            delay = structure.delay_by_joint_s[structure.most_proximal_joint[law["source"]]]
        offsets = (f"{p}.L0", f"{p}.P0") if kind in (LAW_LENGTH, LAW_PD) else ()
        name = (f"{p}.{LAW_SYMBOLS[law['law']][0]}", offsets,
                f"{p}.KV" if kind == LAW_PD else None)
        for side in ("r", "l"):
            tgt = model.muscle_names.index(f"{law['target']}_{side}")
            src = model.muscle_names.index(f"{law['source']}_{side}")
            rows.append((tgt, law["bits"], kind, src, int(round(delay * step_hz)),
                         int(law["positive"])))
            names.append(name)
    a = list(zip(*rows, strict=True))
    i64 = lambda k: np.array(a[k], np.int64)  # noqa: E731
    target, mask, kind = i64(0), i64(1), i64(2)
    leg = model.arrays.mus_leg[target]
    nmus = len(model.muscle_names)
    adr, laws = state_law_lists(kind, mask, leg)
    return ReflexLayout(
        target=target, mask=mask, kind=kind, source=i64(3), delay=i64(4), positive=i64(5),
        leg=leg, gain_name=[n[0] for n in names], offset_names=[n[1] for n in names],
        gain2_name=[n[2] for n in names], const_cells=constant_cells(target, mask, kind),
        state_law_adr=adr, state_law=laws,
        nbuf=int(max(a[4])) + 2, nmus=nmus, leg_length=leg_length(model),
        parameter_names=structure.parameter_names())


def _offset(values: dict[str, float], names: tuple[str, ...]) -> float:
    for n in names:
        if n in values:
            return values[n]
    return 0.0


def build_reflex(model: Model, structure: Structure, values: dict[str, float],
                 step_hz: int, layout: ReflexLayout | None = None) -> ControllerArrays:
    """Kernel arrays of the reflex controller for one parameter assignment.

    layout: reflex_layout(model, structure, step_hz), when the caller keeps it (an
    optimization builds one controller per candidate)."""
    lay = reflex_layout(model, structure, step_hz) if layout is None else layout
    missing = [n for n in lay.parameter_names if n not in values]
    if missing:
        raise KeyError(f"controller parameters missing: {', '.join(missing)}")
    gain = np.array([values[n] for n in lay.gain_name], float)
    offset = np.array([_offset(values, n) for n in lay.offset_names], float)
    gain2 = np.array([0.0 if n is None else values[n] for n in lay.gain2_name], float)
    return ControllerArrays(
        kind=REFLEX, u_min=float(structure.excitation_range[0]),
        u_max=float(structure.excitation_range[1]), ol_time=np.zeros(1),
        ol_u=np.zeros((1, lay.nmus)), law_target=lay.target.copy(), law_mask=lay.mask.copy(),
        law_kind=lay.kind.copy(), law_source=lay.source.copy(), law_delay=lay.delay.copy(),
        law_gain=gain, law_offset=offset, law_gain2=gain2, law_positive=lay.positive.copy(),
        law_leg=lay.leg.copy(), state_const=constant_sums(lay.const_cells, gain, lay.nmus),
        state_law_adr=lay.state_law_adr.copy(),
        state_law=lay.state_law.copy(),
        thresholds=np.array([values[t] for t in THRESHOLDS], float),
        leg_length=lay.leg_length,
        init_state=-np.ones(2, np.int64), nbuf=lay.nbuf,
    )
