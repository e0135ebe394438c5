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
    state_const: np.ndarray      # (nmus, 5) sum of the constant laws per muscle and state
    fb_law: np.ndarray           # (nfb,) the feedback (non-constant) laws, in law order
    thresholds: np.ndarray       # (4,) stance load, swing load [BW]; landing, late stance [leg]
    leg_length: float            # [m]
    pelvis_ref: np.ndarray       # (2,) reference point of the pelvis for foot positions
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
                law_offset=f, law_gain2=f, law_positive=i, state_const=np.zeros((0, 5)),
                fb_law=i)


def law_tables(target: np.ndarray, mask: np.ndarray, kind: np.ndarray, gain: np.ndarray,
               nmus: int) -> dict[str, np.ndarray]:
    """state_const and fb_law: the constant laws summed per muscle and gait state once, so
    the compiled controller adds one table entry per muscle and loops over feedback only."""
    const = np.zeros((nmus, len(STATE_NAMES)))
    for k in np.flatnonzero(kind == LAW_CONSTANT):
        for st in range(len(STATE_NAMES)):
            if (int(mask[k]) >> st) & 1:
                const[target[k], st] += gain[k]
    return dict(state_const=const, fb_law=np.flatnonzero(kind != LAW_CONSTANT).astype(np.int64))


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
        pelvis_ref=np.zeros(2), init_state=-np.ones(2, np.int64), nbuf=1,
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
                                           laws["law_kind"], laws["law_gain"], nmus))
