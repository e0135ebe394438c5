"""The objective measures (kneeexo.sim.measures) for LANES candidates at once: the same
operations per lane, added only in the lanes whose step succeeded (`w.ok`), as the scalar
loop adds nothing in a step that diverged (layout rules: kneeexo.model.skeleton_lanes)."""

from __future__ import annotations

from kneeexo.jit import LANES, lanes
from kneeexo.model.muscles import _passive_exponent, _passive_from_exp
from kneeexo.model.muscles_lanes import _exp_passive_rows
from kneeexo.model.skeleton_lanes import T_COM, T_E, T_HEAD
from kneeexo.sim.measures import (
    ACC_ENERGY,
    ACC_HEAD_X,
    ACC_HEAD_Y,
    ACC_LIMIT,
    ACC_T_START,
    ACC_TIME,
    ACC_X_START,
    _recruitment,
)


@lanes(inline="always")
def _energy_rate_l(m, me, act, lm, vm, w):
    """kneeexo.sim.measures._energy_rate per lane (excitations w.u, forces w.fm) into slot
    T_E [W]."""
    t = w.t
    E = T_E * LANES
    nmus = act.shape[0]
    for i in range(nmus):
        for k in range(LANES):
            w.ex_pe[i, k] = _passive_exponent(lm[i, k] / m.mus_lopt[i], m.mus_pe_rate[i])
    _exp_passive_rows(w.ex_pe, m.mus_pe_rate)
    for k in range(LANES):
        t[E + k] = me.basal_w
    for i in range(nmus):
        mass = me.mus_mass[i]
        lam = me.mus_slow[i]
        for k in range(LANES):
            su, cu = _recruitment(w.u[i, k])
            sa, ca = _recruitment(act[i, k])
            fa = 40.0 * lam * su + 133.0 * (1.0 - lam) * cu
            fmn = 74.0 * lam * sa + 111.0 * (1.0 - lam) * ca
            lt = lm[i, k] / m.mus_lopt[i]
            g = 0.5 if lt < 0.5 else lt if lt < 1.0 else 3.0 - 2.0 * lt if lt < 1.5 else 0.0
            e = t[E + k]
            e += mass * (fa + g * fmn)
            f = w.fm[i, k]
            short = max(0.0, -vm[i, k])
            active = max(0.0, f - m.mus_fmax[i] * _passive_from_exp(
                lt, m.mus_pe_rate[i], m.mus_pe_inv_den[i], w.ex_pe[i, k])[0])
            e += 0.25 * f * short
            e += active * short
            t[E + k] = e


@lanes(inline="always")
def _accumulate_l(m, me, n, h, act, lm, vm, w, acc, rate):
    """kneeexo.sim.measures._accumulate per lane where w.ok[k] != 0: acc (N_ACC, LANES),
    rate (LANES,) the last energy rate; the step's values from w (u, fm, tau_lim) and its
    slots (head acceleration, centre of mass)."""
    ok = w.ok
    t = w.t
    E = T_E * LANES
    if n == 0:
        for k in range(LANES):
            acc[ACC_T_START, k] = -1.0 if ok[k] != 0 else acc[ACC_T_START, k]
    if n == me.speed_start_step:
        for k in range(LANES):
            acc[ACC_X_START, k] = t[T_COM * LANES + k] if ok[k] != 0 else acc[ACC_X_START, k]
        for k in range(LANES):
            acc[ACC_T_START, k] = n * h if ok[k] != 0 else acc[ACC_T_START, k]
    if n % me.every == 0:
        _energy_rate_l(m, me, act, lm, vm, w)
        for k in range(LANES):
            rate[k] = t[E + k] if ok[k] != 0 else rate[k]
    for k in range(LANES):
        acc[ACC_ENERGY, k] = acc[ACC_ENERGY, k] + (rate[k] * h if ok[k] != 0 else -0.0)
    for k in range(LANES):
        ex = abs(t[T_HEAD * LANES + k]) - me.head_limit[0]
        on = (ok[k] != 0) & (ex > 0.0)
        acc[ACC_HEAD_X, k] = acc[ACC_HEAD_X, k] + (ex * ex * h if on else -0.0)
    for k in range(LANES):
        ey = abs(t[(T_HEAD + 1) * LANES + k]) - me.head_limit[1]
        on = (ok[k] != 0) & (ey > 0.0)
        acc[ACC_HEAD_Y, k] = acc[ACC_HEAD_Y, k] + (ey * ey * h if on else -0.0)
    for k in range(LANES):
        t[E + k] = 0.0
    for j in range(w.tau_lim.shape[0]):
        for k in range(LANES):
            t[E + k] += w.tau_lim[j, k] * w.tau_lim[j, k]
    for k in range(LANES):
        acc[ACC_LIMIT, k] = acc[ACC_LIMIT, k] + (t[E + k] * h if ok[k] != 0 else -0.0)
    for k in range(LANES):
        acc[ACC_TIME, k] = acc[ACC_TIME, k] + (h if ok[k] != 0 else -0.0)
