"""Muscle kernels (kneeexo.model.muscles) for LANES candidates at once: paths, activation,
fibers, joint torques. Same operations per lane as the scalar kernels, the lane as the last
array axis; the per-muscle curves are the scalar engine's own inline functions, called on
one lane's numbers.

Paths as a program. The scalar path kernel walks a muscle's points and skips a conditional
point (a wrapping substitute active over a coordinate range) where the coordinate is outside
its range, so which two points a path piece joins depends on the lane. `path_program` lists,
per muscle and ahead of time, every piece that can occur (fixed-length pieces, pieces whose
length alone varies, pieces with moment-arm terms), each with the set of conditional-point
patterns in which it occurs, in the order the scalar kernel would add it. In the kernel every
lane computes every piece and adds it where its pattern says so; for each lane the sums are
then the scalar kernel's, term by term.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from kneeexo.elementary import exp
from kneeexo.jit import LANES, lanes, uidx
from kneeexo.model.contact_lanes import _limit_torques_l
from kneeexo.model.muscles import (
    _activation_step,
    _fiber_exponents,
    _fiber_newton_exp,
    _fiber_predictor,
    _tendon_force,
)
from kneeexo.model.skeleton_lanes import T_SCRATCH, _spline_pair_l

PIECE_FIXED, PIECE_LENGTH, PIECE_GRADIENT = 0, 1, 2
MAX_CONDITIONAL = 6  # conditional points per muscle (2^6 patterns in one int64 mask)
LEG_DOFS = 3         # hip, knee, ankle: the moment arms a muscle can have


class PathProgram(NamedTuple):
    """Every path piece of every muscle in the scalar kernel's order (see module docstring).

    A muscle's moment arms are on its leg's LEG_DOFS dofs; "slot" kk is leg_dofs[leg, kk].
    Shapes: npiece pieces, ncond conditional points.
    """

    mus_piece_adr: np.ndarray   # (nmus + 1,) first piece of each muscle
    mus_dof_seg: np.ndarray     # (nmus, LEG_DOFS) segment carrying each slot's dof
    piece_a: np.ndarray         # (npiece,) first point (-1 for a fixed-length piece)
    piece_b: np.ndarray         # (npiece,) second point
    piece_kind: np.ndarray      # (npiece,) PIECE_*
    piece_mask: np.ndarray      # (npiece,) bit p set: the piece occurs in pattern p
    piece_first: np.ndarray     # (npiece,) first slot with moment-arm terms
    piece_nb: np.ndarray        # (npiece,) slots first .. nb - 1 have terms of point b
    piece_na: np.ndarray        # (npiece,) and first .. na - 1 of point a
    piece_spl_b: np.ndarray     # (npiece,) slot of point b's spline coordinate, -1: fixed
    piece_spl_a: np.ndarray     # (npiece,) the same for point a
    mus_cond_adr: np.ndarray    # (nmus + 1,) first conditional point of each muscle
    cond_pt: np.ndarray         # (ncond,) conditional points; bit b of a pattern = point b on


def _slots(m, seg: int, leg_dofs: list[int], where: str) -> int:
    """How many leading slots the dofs above segment seg fill (seg_anc is a prefix of the
    leg's dofs, as kneeexo.model.spec builds it)."""
    anc = [int(j) for j in m.seg_anc[seg] if j >= 0]
    if anc != leg_dofs[:len(anc)]:
        raise ValueError(f"{where}: the dofs above segment {seg} ({anc}) are not the first of "
                         f"its muscle's leg dofs {leg_dofs}; the population kernels need that")
    return len(anc)


def path_program(m) -> PathProgram:
    """The path program of model arrays m (the scalar kernel's walk, for every pattern of the
    conditional points)."""
    nmus = m.mus_fmax.shape[0]
    if m.leg_dofs.shape[1] != LEG_DOFS:
        raise ValueError(f"legs of {m.leg_dofs.shape[1]} dofs; the population kernels take "
                         f"{LEG_DOFS} (hip, knee, ankle)")
    piece_adr, cond_adr = [0], [0]
    rows: list[tuple[int, ...]] = []
    conds: list[int] = []
    dof_seg = np.zeros((nmus, LEG_DOFS), np.int64)
    for i in range(nmus):
        leg = [int(j) for j in m.leg_dofs[m.mus_leg[i]]]
        dof_seg[i] = m.dof_seg[leg]
        pts = list(range(int(m.mus_pt_adr[i]), int(m.mus_pt_adr[i + 1])))
        cps = [p for p in pts if m.pt_cond_dof[p] >= 0]
        if len(cps) > MAX_CONDITIONAL:
            raise ValueError(f"muscle {i}: {len(cps)} conditional path points; the population "
                             f"kernels take at most {MAX_CONDITIONAL} per muscle")
        masks: dict[tuple[int, int, int], int] = {}
        for pattern in range(2 ** len(cps)):
            on = {p: bool(pattern >> cps.index(p) & 1) if p in cps else True for p in pts}
            prev = -1
            for p in pts:
                if not on[p]:
                    continue
                key = None
                if m.pt_len_prev[p] >= 0.0:
                    key = (p, -1, PIECE_FIXED)
                elif prev >= 0:
                    moving = m.pt_spline[p, 0] >= 0 or m.pt_spline[prev, 0] >= 0
                    grad = m.pt_seg[p] != m.pt_seg[prev] or moving
                    key = (p, prev, PIECE_GRADIENT if grad else PIECE_LENGTH)
                if key is not None:
                    masks[key] = masks.get(key, 0) | (1 << pattern)
                prev = p
        # one piece per second point in every pattern: ordered by it, each pattern's pieces
        # come in the scalar walk's order
        for b, a, kind in sorted(masks):
            first = nb = na = 0
            spl = [-1, -1]
            if kind == PIECE_GRADIENT:
                where = f"muscle {i}, path points {a}-{b}"
                first = int(m.seg_common[m.pt_seg[b], m.pt_seg[a]])
                nb = _slots(m, int(m.pt_seg[b]), leg, where)
                na = _slots(m, int(m.pt_seg[a]), leg, where)
                for n, pt in enumerate((b, a)):
                    k = m.pt_spline[pt, 0]
                    if k >= 0:
                        if int(m.spl_dof[k]) not in leg:
                            raise ValueError(f"{where}: a moving point driven by dof "
                                             f"{int(m.spl_dof[k])}, not one of its leg's")
                        spl[n] = leg.index(int(m.spl_dof[k]))
            rows.append((a, b, kind, masks[(b, a, kind)], first, nb, na, spl[0], spl[1]))
        conds += cps
        piece_adr.append(len(rows))
        cond_adr.append(len(conds))
    cols = list(zip(*rows, strict=True))
    i64 = lambda v: np.ascontiguousarray(v, np.int64)  # noqa: E731
    return PathProgram(mus_piece_adr=i64(piece_adr), mus_dof_seg=i64(dof_seg),
                       piece_a=i64(cols[0]), piece_b=i64(cols[1]), piece_kind=i64(cols[2]),
                       piece_mask=i64(cols[3]), piece_first=i64(cols[4]),
                       piece_nb=i64(cols[5]), piece_na=i64(cols[6]), piece_spl_b=i64(cols[7]),
                       piece_spl_a=i64(cols[8]), mus_cond_adr=i64(cond_adr),
                       cond_pt=i64(conds if conds else np.zeros(0)))


@lanes(inline="always")
def _exp_rows(x):
    """x = exp(x) in place, x (n, LANES) (kneeexo.elementary.exp: plain arithmetic, so this
    loop is vector code too)."""
    for i in range(x.shape[0]):
        for k in range(LANES):
            x[i, k] = exp(x[i, k])


@lanes(inline="always")
def _exp_passive_rows(x, rate):
    """_exp_rows of the passive curve's exponents x = rate (l~ - 1), skipping the lanes where
    the curve does not use it: it is zero at l~ <= 1, where x <= 0 for rate > 0 (rate above
    1e-250: rate (l~ - 1) cannot round to zero there). The curve's value is the same."""
    for i in range(x.shape[0]):
        r = rate[i]
        used = 0
        for k in range(LANES):
            used |= 1 if x[i, k] > 0.0 or not r > 1e-250 else 0
        if used == 0:  # a slack muscle in every lane (common): no exp at all
            for k in range(LANES):
                x[i, k] = 0.0
            continue
        for k in range(LANES):
            v = x[i, k]
            x[i, k] = exp(v) if v > 0.0 or not r > 1e-250 else 0.0


@lanes(inline="always")
def _path_points_l(m, q, w):
    """Ground positions of all path points, w.pw_x, w.pw_y (npt, LANES) and, for a moving
    point, w.pw_dx, w.pw_dy: the ground-frame derivative of its offset along its spline's
    coordinate."""
    t = w.t
    S = T_SCRATCH
    sb = S * LANES
    for p in range(m.pt_seg.shape[0]):
        s = uidx(m.pt_seg[p])
        sk = m.pt_spline[p, 0]
        if sk >= 0:
            sd = uidx(m.spl_dof[uidx(sk)])
            _spline_pair_l(m, uidx(sk), uidx(m.pt_spline[p, 1]), q, sd, w, S)
            for k in range(LANES):
                lx, dlx = t[sb + k], t[sb + LANES + k]
                ly, dly = t[sb + 2 * LANES + k], t[sb + 3 * LANES + k]
                c, sn = w.seg_c[s, k], w.seg_s[s, k]
                w.pw_x[p, k] = w.seg_ox[s, k] + c * lx - sn * ly
                w.pw_y[p, k] = w.seg_oy[s, k] + sn * lx + c * ly
                w.pw_dx[p, k] = c * dlx - sn * dly
                w.pw_dy[p, k] = sn * dlx + c * dly
        else:
            lx = m.pt_pos[p, 0]
            ly = m.pt_pos[p, 1]
            for k in range(LANES):
                c, sn = w.seg_c[s, k], w.seg_s[s, k]
                w.pw_x[p, k] = w.seg_ox[s, k] + c * lx - sn * ly
                w.pw_y[p, k] = w.seg_oy[s, k] + sn * lx + c * ly


@lanes(inline="always")
def _gradient_term_l(w, o, p, sign, S, U):
    """kneeexo.model.muscles._length_gradient's term of one dof (joint centre: segment o) for
    path point p, added to slot S of w.ta where the piece occurs (its direction and flag in
    slots U, U + 1, U + 2 of w.t: another array, so LLVM sees the two apart). A run-time
    offset is cast with uidx: numba's wrap-around of a negative index would hide from LLVM
    that the load and the store are the same element."""
    t = w.t
    ta = w.ta
    o = uidx(o)
    for k in range(LANES):
        ux, uy = t[U + k], t[U + LANES + k]
        x, y = w.pw_x[p, k], w.pw_y[p, k]
        g = sign * (ux * (w.seg_drx[o, k] - (y - w.seg_oy[o, k]))
                    + uy * (w.seg_dry[o, k] + x - w.seg_ox[o, k]))
        ta[uidx(S + k)] = ta[uidx(S + k)] + (g if t[U + 2 * LANES + k] != 0.0 else -0.0)


@lanes(inline="always")
def _muscle_geometry_l(m, pg, q, qd, w):
    """kneeexo.model.muscles._muscle_geometry per lane: w.lmt, w.vmt (nmus, LANES) and the
    moment arms w.marm (nmus, nq, LANES) on each muscle's leg dofs (others stay zero).

    A muscle's three moment arms and its length add up in w.ta, term by term in the
    scalar kernel's order (point b's, point a's, then the moving points'), each where the
    piece occurs."""
    nmus = w.lmt.shape[0]
    marm = w.marm
    px, py = w.pw_x, w.pw_y
    t = w.t
    ta = w.ta
    A, A1, A2, LN = 0, LANES, 2 * LANES, 3 * LANES   # w.ta: the moment arms, the length
    U = T_SCRATCH * LANES        # w.t: a piece's direction and flag
    _path_points_l(m, q, w)
    for i in range(nmus):
        leg = uidx(m.mus_leg[i])
        j0 = uidx(m.leg_dofs[leg, 0])
        j1 = uidx(m.leg_dofs[leg, 1])
        j2 = uidx(m.leg_dofs[leg, 2])
        for k in range(LANES):
            ta[A + k] = 0.0
            ta[A1 + k] = 0.0
            ta[A2 + k] = 0.0
            ta[LN + k] = 0.0
        for k in range(LANES):
            w.pat[k] = 0
        c0 = pg.mus_cond_adr[i]
        for ci in range(c0, pg.mus_cond_adr[i + 1]):
            p = uidx(pg.cond_pt[ci])
            cd = uidx(m.pt_cond_dof[p])
            lo, hi = m.pt_cond_range[p, 0], m.pt_cond_range[p, 1]
            bit = 1 << (ci - c0)
            for k in range(LANES):
                x = q[cd, k]
                off = (x < lo) | (x > hi)
                w.pat[k] += 0 if off else bit
        for r in range(pg.mus_piece_adr[i], pg.mus_piece_adr[i + 1]):
            mask = pg.piece_mask[r]
            # a piece that occurs in no lane adds -0.0 everywhere: skipped (the lanes of a
            # block usually share their patterns; 18 of the 30 pieces with moment-arm terms
            # occur in a step of the benchmark's walk)
            occurs = 0
            for k in range(LANES):
                occurs |= (mask >> w.pat[k]) & 1
            if occurs == 0:
                continue
            bp = uidx(pg.piece_b[r])
            kind = pg.piece_kind[r]
            if kind == PIECE_FIXED:
                fixed = m.pt_len_prev[bp]
                for k in range(LANES):
                    on = (mask >> w.pat[k]) & 1
                    ta[LN + k] = ta[LN + k] + (fixed if on != 0 else -0.0)
                continue
            ap = uidx(pg.piece_a[r])
            dz = m.pt_pos[bp, 2] - m.pt_pos[ap, 2]
            if kind == PIECE_LENGTH:
                for k in range(LANES):
                    dx, dy = px[bp, k] - px[ap, k], py[bp, k] - py[ap, k]
                    ln = math.sqrt(dx * dx + dy * dy + dz * dz)
                    on = (mask >> w.pat[k]) & 1
                    ta[LN + k] = ta[LN + k] + (ln if on != 0 else -0.0)
                continue
            for k in range(LANES):
                dx, dy = px[bp, k] - px[ap, k], py[bp, k] - py[ap, k]
                ln = math.sqrt(dx * dx + dy * dy + dz * dz)
                on = ((mask >> w.pat[k]) & 1) != 0
                ta[LN + k] = ta[LN + k] + (ln if on else -0.0)
                inv = 1.0 / ln
                t[U + k] = dx * inv
                t[U + LANES + k] = dy * inv
                t[U + 2 * LANES + k] = 1.0 if on else 0.0
            first = pg.piece_first[r]
            for kk in range(first, pg.piece_nb[r]):   # point b's terms, sign -1
                _gradient_term_l(w, pg.mus_dof_seg[i, kk], bp, -1.0, A + kk * LANES, U)
            for kk in range(first, pg.piece_na[r]):   # point a's terms, sign +1
                _gradient_term_l(w, pg.mus_dof_seg[i, kk], ap, 1.0, A + kk * LANES, U)
            sb = pg.piece_spl_b[r]
            if sb >= 0:
                S = A + sb * LANES
                for k in range(LANES):
                    g = t[U + k] * w.pw_dx[bp, k] + t[U + LANES + k] * w.pw_dy[bp, k]
                    ta[uidx(S + k)] = ta[uidx(S + k)] - (g if t[U + 2 * LANES + k] != 0.0
                                                         else 0.0)
            sa = pg.piece_spl_a[r]
            if sa >= 0:
                S = A + sa * LANES
                for k in range(LANES):
                    g = t[U + k] * w.pw_dx[ap, k] + t[U + LANES + k] * w.pw_dy[ap, k]
                    ta[uidx(S + k)] = ta[uidx(S + k)] + (g if t[U + 2 * LANES + k] != 0.0
                                                         else -0.0)
        for k in range(LANES):
            marm[i, j0, k] = ta[A + k]
        for k in range(LANES):
            marm[i, j1, k] = ta[A1 + k]
        for k in range(LANES):
            marm[i, j2, k] = ta[A2 + k]
        for k in range(LANES):
            w.lmt[i, k] = ta[LN + k]
            v = 0.0
            v -= ta[A + k] * qd[j0, k]
            v -= ta[A1 + k] * qd[j1, k]
            v -= ta[A2 + k] * qd[j2, k]
            w.vmt[i, k] = v


@lanes(inline="always")
def _fibers_l(m, act, fiber_len, fiber_vel, sens, row, q, qd, w, h, e_act, e_deact,
              iterations):
    """Step 3 of kneeexo.sim.engine._actuation per lane: activations, fiber Newton
    iterations, fiber velocities, tendon forces w.fm and the step's sensor row."""
    nmus = act.shape[0]
    inv_h = 1.0 / h
    lm_new = w.lm_new
    for i in range(nmus):
        for k in range(LANES):
            a = _activation_step(w.u[i, k], act[i, k], e_act, e_deact)
            act[i, k] = a if a >= m.act_min else m.act_min
        for k in range(LANES):
            lm_new[i, k] = _fiber_predictor(m, i, fiber_len[i, k], fiber_vel[i, k], h)
    for _ in range(iterations):
        # the exponents, the exponentials, then the iteration
        for i in range(nmus):
            for k in range(LANES):
                x_fl, x_pe = _fiber_exponents(m, i, lm_new[i, k])
                w.ex_fl[i, k] = x_fl
                w.ex_pe[i, k] = x_pe
        _exp_rows(w.ex_fl)
        _exp_passive_rows(w.ex_pe, m.mus_pe_rate)
        for i in range(nmus):
            for k in range(LANES):
                lm_new[i, k] = _fiber_newton_exp(m, i, lm_new[i, k], fiber_len[i, k], inv_h,
                                                 w.lmt[i, k], act[i, k], w.ex_fl[i, k],
                                                 w.ex_pe[i, k])
    for i in range(nmus):
        for k in range(LANES):
            lm = lm_new[i, k]
            vm = (lm - fiber_len[i, k]) * inv_h
            w.fm[i, k] = _tendon_force(m, i, lm, w.lmt[i, k])
            fiber_len[i, k] = lm
            fiber_vel[i, k] = vm
        fmax = m.mus_fmax[i]
        for k in range(LANES):
            sens[row, i, k] = w.fm[i, k] / fmax
        for k in range(LANES):
            sens[row, nmus + i, k] = fiber_len[i, k] * m.mus_inv_lopt[i]
        for k in range(LANES):
            sens[row, 2 * nmus + i, k] = fiber_vel[i, k] * m.mus_inv_vscale[i]
    for k in range(LANES):
        sens[row, 3 * nmus, k] = q[2, k]
    for k in range(LANES):
        sens[row, 3 * nmus + 1, k] = qd[2, k]


@lanes(inline="always")
def _joint_torques_l(m, q, qd, w):
    """Step 4 of kneeexo.sim.engine._actuation per lane: joint limits into w.tau_lim, muscle
    moments into w.tau_mus (the scalar kernel's summation order) and their sum into w.tau."""
    nq = q.shape[0]
    nmus = w.fm.shape[0]
    _limit_torques_l(m, q, qd, w.tau_lim)
    for j in range(nq):
        for k in range(LANES):
            w.tau_mus[j, k] = 0.0
    for i in range(nmus):
        for j in range(nq):
            for k in range(LANES):
                w.tau_mus[j, k] += w.marm[i, j, k] * w.fm[i, k]
    for j in range(nq):
        for k in range(LANES):
            w.tau[j, k] = w.tau_mus[j, k] + w.tau_lim[j, k]
