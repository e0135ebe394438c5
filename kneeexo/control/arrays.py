"""Controller data for the compiled loop: one flat structure for every controller kind.

The engine calls the controller every step without returning to Python, so a controller is
data: `kind` selects the law (0 open loop, 1 reflex gait-state controller) and the arrays hold
its tables. Sensors are delayed through a ring buffer of channels (see `channel_*`).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

OPEN_LOOP = 0
REFLEX = 1

# reflex law kinds
LAW_CONSTANT, LAW_FORCE, LAW_LENGTH, LAW_VELOCITY, LAW_PD = 0, 1, 2, 3, 4
# gait states (SCONE names in parentheses)
ES, MS, PS, SW, LP = 0, 1, 2, 3, 4  # EarlyStance, LateStance, Liftoff, Swing, Landing
STATE_NAMES = ("ES", "MS", "PS", "S", "LP")


class ControllerArrays(NamedTuple):
    """Shapes: nt open-loop samples, nmus muscles, nlaw reflex laws."""

    kind: int
    u_min: float                 # excitation clip range
    u_max: float
    ol_time: np.ndarray          # (nt,) open-loop sample times [s], increasing
    ol_u: np.ndarray             # (nt, nmus) excitations, linear in between, held after
    law_target: np.ndarray       # (nlaw,) muscle the law excites
    law_mask: np.ndarray         # (nlaw,) bit s set: active while the target's leg is in state s
    law_kind: np.ndarray         # (nlaw,) LAW_*
    law_source: np.ndarray       # (nlaw,) source muscle (force, length, velocity laws)
    law_delay: np.ndarray        # (nlaw,) neural delay [steps]
    law_gain: np.ndarray         # (nlaw,) C0, KF, KL, KV or KP
    law_offset: np.ndarray       # (nlaw,) F0, L0, V0 or P0 [rad]
    law_gain2: np.ndarray        # (nlaw,) KV of a PD law [s/rad]
    law_positive: np.ndarray     # (nlaw,) 1: the term is max(0, .) (no negative feedback)
    law_leg: np.ndarray          # (nlaw,) leg of the target muscle
    state_const: np.ndarray      # (nmus, 5) sum of the constant laws per muscle and state
    state_law_adr: np.ndarray    # (2, 6) per leg, state_law range of each gait state
    state_law: np.ndarray        # (n,) feedback laws acting per leg and state, in law order
    thresholds: np.ndarray       # (4,) stance load, swing load [BW]; landing, late stance [leg]
    leg_length: float            # [m]
    init_state: np.ndarray       # (2,) initial gait state per leg, -1: derive from sensors
    nbuf: int                    # ring-buffer length [steps] (>= max delay + 1)


def channel_force(i: int, nmus: int) -> int:
    return i


def channel_length(i: int, nmus: int) -> int:
    return nmus + i


def channel_velocity(i: int, nmus: int) -> int:
    return 2 * nmus + i


def n_channels(nmus: int) -> int:
    """F/Fmax, lM/lopt and vM/(vmax lopt) per muscle, then pelvis tilt and its rate."""
    return 3 * nmus + 2


def _empty_laws() -> dict[str, np.ndarray]:
    i = np.zeros(0, np.int64)
    f = np.zeros(0)
    return dict(law_target=i, law_mask=i, law_kind=i, law_source=i, law_delay=i, law_gain=f,
                law_offset=f, law_gain2=f, law_positive=i, law_leg=i,
                state_const=np.zeros((0, 5)), state_law_adr=np.zeros((2, 6), np.int64),
                state_law=i)


def constant_cells(target: np.ndarray, mask: np.ndarray,
                   kind: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The additions of the constant laws' sums: (law, muscle, state) of each, law by law and
    state by state, the order in which state_const adds them up."""
    cells = [(k, int(target[k]), st) for k in np.flatnonzero(kind == LAW_CONSTANT)
             for st in range(len(STATE_NAMES)) if (int(mask[k]) >> st) & 1]
    if not cells:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64)
    law, mus, st = (np.array(c, np.int64) for c in zip(*cells, strict=True))
    return law, mus, st


def constant_sums(cells: tuple[np.ndarray, np.ndarray, np.ndarray], gain: np.ndarray,
                  nmus: int) -> np.ndarray:
    """state_const (nmus, states): the constant laws' gains summed per muscle and state, in
    the order of cells (np.add.at adds repeated cells one after the other)."""
    law, mus, st = cells
    const = np.zeros((nmus, len(STATE_NAMES)))
    np.add.at(const, (mus, st), gain[law])
    return const


def state_law_lists(kind: np.ndarray, mask: np.ndarray,
                    leg: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """state_law_adr (2, states + 1) and state_law: the feedback laws of each leg and state,
    in law order."""
    nst = len(STATE_NAMES)
    adr = np.zeros((2, nst + 1), np.int64)
    laws: list[int] = []
    for side in range(2):
        for st in range(nst):
            adr[side, st] = len(laws)
            laws += [int(k) for k in np.flatnonzero((kind != LAW_CONSTANT) & (leg == side))
                     if (int(mask[k]) >> st) & 1]
        adr[side, nst] = len(laws)
    return adr, np.array(laws, np.int64)


def law_tables(target: np.ndarray, mask: np.ndarray, kind: np.ndarray, gain: np.ndarray,
               leg: np.ndarray, nmus: int) -> dict[str, np.ndarray]:
    """The laws per leg and gait state, so that the compiled controller visits only the ones
    acting: state_const sums the constant laws per muscle and state once; state_law lists the
    feedback laws of each leg and state, in law order (each muscle's terms are added in the
    same order as a loop over all laws)."""
    adr, laws = state_law_lists(kind, mask, leg)
    return dict(state_const=constant_sums(constant_cells(target, mask, kind), gain, nmus),
                state_law_adr=adr, state_law=laws)


def open_loop(time_s: np.ndarray, excitation: np.ndarray, u_min: float = 0.0,
              u_max: float = 1.0) -> ControllerArrays:
    """Open-loop excitations: samples (nt,) and (nt, nmus), linear in between."""
    time_s = np.ascontiguousarray(time_s, float).reshape(-1)
    excitation = np.ascontiguousarray(np.atleast_2d(excitation), float)
    if excitation.shape[0] != time_s.shape[0]:
        raise ValueError("open_loop: excitation needs one row per sample time")
    if np.any(np.diff(time_s) <= 0):
        raise ValueError("open_loop: sample times must increase")
    return ControllerArrays(
        kind=OPEN_LOOP, u_min=float(u_min), u_max=float(u_max), ol_time=time_s,
        ol_u=excitation, **_empty_laws(), thresholds=np.zeros(4), leg_length=1.0,
        init_state=-np.ones(2, np.int64), nbuf=1,
    )


def constant(nmus: int, value: float) -> ControllerArrays:
    """The same constant excitation on every muscle."""
    return open_loop(np.array([0.0]), np.full((1, nmus), float(value)))


def select_laws(c: ControllerArrays, keep: list[int] | np.ndarray) -> ControllerArrays:
    """The controller with only the laws `keep` (their derived tables rebuilt)."""
    keep = np.asarray(keep, np.int64)
    laws = {f: getattr(c, f)[keep] for f in c._fields if f.startswith("law_")}
    nmus = c.state_const.shape[0]
    return c._replace(**laws, **law_tables(laws["law_target"], laws["law_mask"],
                                           laws["law_kind"], laws["law_gain"],
                                           laws["law_leg"], nmus))
