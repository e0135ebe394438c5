"""The reflex controller (kneeexo.control.reflex_kernel) for LANES candidates at once.

The candidates of one optimization share the controller's structure (which law acts on which
muscle in which gait states, from which sensor, with which delay) and differ in its values
(gains, offsets, the constant excitations per state, the gait thresholds). So the structure
stays one set of arrays and the values get a block and a lane axis. The scalar controller adds
the laws listed for a leg's current state; here every lane goes through every feedback law in
law order and adds the ones its leg's state has, which for each muscle is the same terms in
the same order. The gait state machine is one expression of selects per leg.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from kneeexo.control.arrays import REFLEX, ControllerArrays
from kneeexo.jit import LANES, lanes, uidx
from kneeexo.model.skeleton_lanes import T_FOOT, T_LOAD

SHARED = ("law_target", "law_mask", "law_kind", "law_source", "law_delay", "law_positive",
          "law_leg", "state_law_adr", "state_law")


class LaneController(NamedTuple):
    """The shared structure (nlaw,) and the values per block and lane."""

    u_min: float
    u_max: float
    leg_length: float
    law_target: np.ndarray     # (nlaw,)
    law_mask: np.ndarray       # (nlaw,) bit s: active in gait state s
    law_kind: np.ndarray       # (nlaw,)
    law_source: np.ndarray     # (nlaw,)
    law_delay: np.ndarray      # (nlaw,) [steps]
    law_positive: np.ndarray   # (nlaw,)
    law_leg: np.ndarray        # (nlaw,)
    feedback: np.ndarray       # (nfb,) the feedback (non-constant) laws, in law order
    law_gain: np.ndarray       # (nblock, nlaw, LANES)
    law_offset: np.ndarray     # (nblock, nlaw, LANES)
    law_gain2: np.ndarray      # (nblock, nlaw, LANES)
    state_const: np.ndarray    # (nblock, nmus, 5, LANES)
    thresholds: np.ndarray     # (nblock, 4, LANES)


def check_population(ctrls: list[ControllerArrays]) -> None:
    """Refuse controllers that cannot share lanes: all must be reflex controllers of one
    structure (the candidates of one optimization are)."""
    if not ctrls:
        raise ValueError("lane_controller: no controllers")
    c0 = ctrls[0]
    for n, c in enumerate(ctrls):
        if c.kind != REFLEX:
            raise ValueError(f"controller {n}: the population engine runs reflex controllers "
                             f"only (kind {REFLEX}), got kind {c.kind}")
        same = all(np.array_equal(getattr(c, f), getattr(c0, f)) for f in SHARED) and (
            (c.u_min, c.u_max, c.leg_length, c.nbuf) == (c0.u_min, c0.u_max, c0.leg_length,
                                                         c0.nbuf))
        if not same:
            raise ValueError(f"controller {n}: its structure (laws, delays, excitation range, "
                             "leg length) differs from controller 0's; a population shares "
                             "one structure")


def lane_controller(ctrls: list[ControllerArrays], nblock: int) -> LaneController:
    """The controllers of a population in lanes: candidate c is lane c % LANES of block
    c // LANES; the lanes after the last candidate repeat candidate 0 (check_population)."""
    check_population(ctrls)
    c0 = ctrls[0]
    nlaw = c0.law_target.shape[0]
    nmus = c0.state_const.shape[0]

    def per_lane(field: str, shape: tuple[int, ...]) -> np.ndarray:
        out = np.zeros((nblock, *shape, LANES))
        for lane in range(nblock * LANES):
            c = ctrls[lane] if lane < len(ctrls) else c0
            out[lane // LANES, ..., lane % LANES] = getattr(c, field)
        return out

    i64 = lambda a: np.ascontiguousarray(a, np.int64)  # noqa: E731
    return LaneController(
        u_min=float(c0.u_min), u_max=float(c0.u_max), leg_length=float(c0.leg_length),
        law_target=i64(c0.law_target), law_mask=i64(c0.law_mask), law_kind=i64(c0.law_kind),
        law_source=i64(c0.law_source), law_delay=i64(c0.law_delay),
        law_positive=i64(c0.law_positive), law_leg=i64(c0.law_leg),
        feedback=i64(np.flatnonzero(c0.law_kind != 0)),
        law_gain=per_lane("law_gain", (nlaw,)), law_offset=per_lane("law_offset", (nlaw,)),
        law_gain2=per_lane("law_gain2", (nlaw,)),
        state_const=per_lane("state_const", (nmus, 5)),
        thresholds=per_lane("thresholds", (4,)))


@lanes(inline="always")
def _reflex_l(c, b, m, step, sens, leg_state, u):
    """kneeexo.control.reflex_kernel._reflex per lane of block b: excitations u (nmus,
    LANES) from the delayed sensors sens (nbuf, nchan, LANES) and the leg states (2, LANES)."""
    nmus = u.shape[0]
    nbuf = sens.shape[0]
    sc = c.state_const
    for i in range(nmus):
        lg = uidx(m.mus_leg[i])
        for k in range(LANES):
            st = leg_state[lg, k]
            v0, v1, v2 = sc[b, i, 0, k], sc[b, i, 1, k], sc[b, i, 2, k]
            v3, v4 = sc[b, i, 3, k], sc[b, i, 4, k]
            # comparisons by order, not equality: an equality chain becomes a switch, which
            # LLVM cannot vectorize
            v = (v0 if st < 1 else v1) if st < 2 else ((v2 if st < 3 else v3) if st < 4 else v4)
            u[i, k] = v if st >= 0 else 0.0  # no law acts in an unknown state
    tilt_ch = 3 * nmus
    newest = (step - 1) % nbuf
    # the gait states some lane of the block is in, per leg: a law no lane needs is skipped
    in0 = 0
    in1 = 0
    for k in range(LANES):
        s0 = leg_state[0, k]
        s1 = leg_state[1, k]
        in0 |= (1 << max(s0, 0)) if s0 >= 0 else 0
        in1 |= (1 << max(s1, 0)) if s1 >= 0 else 0
    for t in range(c.feedback.shape[0]):
        kl = uidx(c.feedback[t])
        i = uidx(c.law_target[kl])
        lg = uidx(c.law_leg[kl])
        mask = c.law_mask[kl]
        if (mask & (in0 if lg == 0 else in1)) == 0:
            continue
        d = c.law_delay[kl]
        if d < 1:
            d = 1
        if d > step:  # before the first d steps: the initial sensor state (row 0)
            row = 0
        else:
            row = newest - (d - 1)
            if row < 0:
                row += nbuf
        r = uidx(row)
        kind = c.law_kind[kl]
        if kind == 4:
            for k in range(LANES):
                v = (c.law_gain[b, kl, k] * (c.law_offset[b, kl, k] - sens[r, tilt_ch, k])
                     - c.law_gain2[b, kl, k] * sens[r, tilt_ch + 1, k])
                st = leg_state[lg, k]
                on = (st >= 0) & (((mask >> max(st, 0)) & 1) != 0)
                u[i, k] = u[i, k] + (v if on else -0.0)
        else:
            ch = uidx((kind - 1) * nmus + c.law_source[kl])
            positive = c.law_positive[kl] == 1
            for k in range(LANES):
                v = c.law_gain[b, kl, k] * (sens[r, ch, k] - c.law_offset[b, kl, k])
                v = 0.0 if positive & (v < 0.0) else v
                st = leg_state[lg, k]
                on = (st >= 0) & (((mask >> max(st, 0)) & 1) != 0)
                u[i, k] = u[i, k] + (v if on else -0.0)
    for i in range(nmus):
        for k in range(LANES):
            u[i, k] = min(max(u[i, k], c.u_min), c.u_max)


@lanes(inline="always")
def _transition(st, load, load_other, fx, fx_other, stance_thr, swing_thr, landing, late):
    """One leg's next gait state (kneeexo.control.reflex_kernel._gait_state_update) as
    selects."""
    loaded = load > stance_thr
    other_loaded = load_other > stance_thr
    behind = fx < fx_other
    both = other_loaded & behind
    unknown = (2 if both else (1 if fx < late else 0)) if loaded else (4 if fx > landing else 3)
    e0 = 2 if both else (1 if fx < late else st)
    e1 = 2 if both else st
    e2 = 3 if load <= swing_thr else st
    e3 = 0 if (loaded & (not behind)) else (4 if ((not loaded) & (fx > landing)) else st)
    e4 = 0 if loaded else st
    # by order of st, not equality (an equality chain becomes a switch: no vector code)
    known = (e0 if st < 1 else e1) if st < 2 else ((e2 if st < 3 else e3) if st < 4 else
                                                   (e4 if st < 5 else st))
    return unknown if st < 0 else known


@lanes(inline="always")
def _gait_state_l(c, b, w, leg_state):
    """One transition check per leg and lane of block b where w.ok[k] != 0, from the leg
    loads and foot positions in w.t (slots T_LOAD, T_FOOT: body weights and metres)."""
    t = w.t
    LD = T_LOAD * LANES
    FT = T_FOOT * LANES
    for k in range(LANES):
        stance_thr = c.thresholds[b, 0, k]
        swing_thr = c.thresholds[b, 1, k]
        landing = c.thresholds[b, 2, k] * c.leg_length
        late = c.thresholds[b, 3, k] * c.leg_length
        s0 = leg_state[0, k]
        s1 = leg_state[1, k]
        l0, l1 = t[LD + k], t[LD + LANES + k]
        f0, f1 = t[FT + k], t[FT + LANES + k]
        n0 = _transition(s0, l0, l1, f0, f1, stance_thr, swing_thr, landing, late)
        n1 = _transition(s1, l1, l0, f1, f0, stance_thr, swing_thr, landing, late)
        w.it[k] = n0 if w.ok[k] != 0 else s0
        w.it[LANES + k] = n1 if w.ok[k] != 0 else s1
    for k in range(LANES):
        leg_state[0, k] = w.it[k]
    for k in range(LANES):
        leg_state[1, k] = w.it[LANES + k]
