"""Hill-type muscle-tendon units: paths, curves, activation and fiber dynamics (kernels).

Model (paper eqs. 1-4): F_MT = F_T = F_M cos(alpha), F_M = Fmax (a f_L f_V + f_PE + beta v~),
elastic tendon, constant-thickness pennation (l_M sin(alpha) = lopt sin(alpha_opt)).

Curves, chosen for a cheap, smooth, invertible-free kernel that keeps the model file's
Thelen 2003 parameters meaningful:
  - active force-length: Thelen 2003 Gaussian f_L = exp(-(l~ - 1)^2 / gamma), gamma = 0.45;
  - passive force-length: Thelen 2003 exponential f_PE = (exp(kPE (l~ - 1)/e0) - 1) /
    (exp(kPE) - 1) for l~ > 1, zero below (kPE, e0 from the model file, defaults 5, 0.6);
  - force-velocity: Hill hyperbola f_V = (1 + v~) / (1 - v~/Af) when shortening (v~ < 0,
    v~ = v / (vmax lopt), zero at v~ <= -1), and Flen - (Flen - 1) / (1 + b v~) when
    lengthening, b chosen so the slope is continuous at v~ = 0 (Af = 0.25, Flen = 1.8);
  - tendon: Geyer & Herr 2010 quadratic f_T = (eps / eps_ref)^2 for eps > 0 with eps_ref the
    model file's FmaxTendonStrain, so F_T = Fmax at that strain as in Thelen's tendon;
  - fiber damping beta = 0.1 (Millard 2012), which keeps the equilibrium solvable at zero
    activation and slack tendon (the classic Hill model is singular there).
Fiber length is the state; each step solves the force equilibrium for the new fiber length
with backward Euler on the fiber velocity (v = (l - l_prev)/h), by Newton iterations started
from the explicit prediction l_prev + h v_prev. This is unconditionally stable for the short,
stiff tendons of GMAX and VAS at h = 1/2400 s, where an explicit fiber ODE is not.
Activation (eq. 4, asymmetric form): da/dt = (u - a)/tau with tau = 10 ms when u > a and
40 ms otherwise, integrated exactly for the step's constant excitation.
"""

from __future__ import annotations

import math

import numpy as np

from kneeexo.elementary import exp
from kneeexo.jit import kernel, uidx
from kneeexo.model.splines import _spline_pair

# --- curves ------------------------------------------------------------------------------------


# Each curve with an exponential comes in two parts, the exponent and the curve given the
# exponential, so that the population kernels (kneeexo.model.muscles_lanes) can call exp in
# a loop of its own and vectorize the rest; the scalar kernels run the same operations.


@kernel(inline="always")
def _active_exponent(lt, inv_width):
    d = lt - 1.0
    return -d * d * inv_width


@kernel(inline="always")
def _active_from_exp(lt, inv_width, f):
    d = lt - 1.0
    return f, -2.0 * d * inv_width * f


@kernel(inline="always")
def active_force_length(lt, inv_width):
    """Thelen Gaussian f_L(l~) = exp(-(l~ - 1)^2 / gamma) and its derivative (1/gamma given)."""
    return _active_from_exp(lt, inv_width, exp(_active_exponent(lt, inv_width)))


@kernel(inline="always")
def _passive_exponent(lt, rate):
    return rate * (lt - 1.0)


@kernel(inline="always")
def _passive_from_exp(lt, rate, inv_den, e):
    # both sides computed, then selected: no branch, so that the muscle loops vectorize
    on = lt > 1.0
    return (e - 1.0) * inv_den if on else 0.0, rate * e * inv_den if on else 0.0


@kernel(inline="always")
def passive_force_length(lt, rate, inv_den):
    """Thelen passive force (exp(rate (l~ - 1)) - 1) * inv_den, zero below optimal length.

    rate = kPE / e0, inv_den = 1 / (exp(kPE) - 1); returns the force and its derivative.
    """
    return _passive_from_exp(lt, rate, inv_den, exp(_passive_exponent(lt, rate)))


@kernel(inline="always")
def force_velocity(vt, inv_af, flen, b):
    """Force-velocity multiplier f_V(v~) and its derivative; v~ < 0 is shortening.

    inv_af = 1 / Af; b = (1 + 1/Af) / (Flen - 1) makes the slope continuous at v~ = 0.
    """
    # both branches computed, then selected (no branch: the muscle loops vectorize)
    inv_s = 1.0 / (1.0 - vt * inv_af)
    inv_l = 1.0 / (1.0 + b * vt)
    short = vt <= 0.0
    f = (1.0 + vt) * inv_s if short else flen - (flen - 1.0) * inv_l
    df = (1.0 + inv_af) * inv_s * inv_s if short else (flen - 1.0) * b * inv_l * inv_l
    stall = vt <= -1.0
    return 0.0 if stall else f, 0.0 if stall else df


@kernel(inline="always")
def tendon_force_length(eps, inv_eps_ref):
    """Quadratic tendon force (normalized by Fmax) of strain eps, and d/d(eps)."""
    r = eps * inv_eps_ref
    on = eps > 0.0
    return r * r if on else 0.0, 2.0 * r * inv_eps_ref if on else 0.0


# --- activation --------------------------------------------------------------------------------


@kernel(inline="always")
def _activation_step(u, a, e_act, e_deact):
    """Exact step of da/dt = (u - a)/tau for constant u; e_* = exp(-h/tau_*)."""
    e = e_act if u > a else e_deact
    return u + (a - u) * e


# --- fiber -------------------------------------------------------------------------------------


@kernel(inline="always")
def _fiber_along_tendon(m, i, lm):
    """lm cos(alpha) = sqrt(lm^2 - w^2), cos(alpha) clamped at the max pennation angle.

    The square-root form (constant thickness w = lm sin(alpha)) needs no division: this is
    on the serial path from the fiber length to the tendon force of every muscle.
    """
    w = m.mus_width[i]
    x2 = lm * lm - w * w
    lmc = math.sqrt(x2) if x2 > 0.0 else 0.0
    lmc_min = m.cos_penn_min * lm
    return lmc if lmc > lmc_min else lmc_min


@kernel(inline="always")
def _fiber_exponents(m, i, lm):
    """The exponents of the active and passive force-length curves at fiber length lm."""
    lt = lm * m.mus_inv_lopt[i]
    return _active_exponent(lt, m.fl_inv_width), _passive_exponent(lt, m.mus_pe_rate[i])


@kernel(inline="always")
def _fiber_residual(m, i, lm, lm_prev, inv_h, lmt, a):
    """Force balance tendon - fiber (along the tendon) [N] and its derivative in lm.

    Written with the model's precomputed reciprocals (mus_inv_*) and one division
    d = 1 / (lm * lm cos(alpha)) for both 1/lm and 1/cos(alpha): divisions dominated the
    cost of this function, which runs for every muscle every step.
    """
    # the force-length curves' exp calls first: they then find few values live in
    # registers (every call clobbers them all)
    x_fl, x_pe = _fiber_exponents(m, i, lm)
    return _fiber_residual_exp(m, i, lm, lm_prev, inv_h, lmt, a, exp(x_fl),
                               exp(x_pe))


@kernel(inline="always")
def _fiber_residual_exp(m, i, lm, lm_prev, inv_h, lmt, a, e_fl, e_pe):
    """_fiber_residual given the exponentials of _fiber_exponents(m, i, lm)."""
    inv_lopt = m.mus_inv_lopt[i]
    lt = lm * inv_lopt
    fl, dfl = _active_from_exp(lt, m.fl_inv_width, e_fl)
    fpe, dfpe = _passive_from_exp(lt, m.mus_pe_rate[i], m.mus_pe_inv_den[i], e_pe)
    w = m.mus_width[i]
    lmc = _fiber_along_tendon(m, i, lm)
    d = 1.0 / (lm * lmc)
    inv_lm = lmc * d
    cos_a = lmc * inv_lm
    inv_cos = lm * lm * d
    dcos = w * w * inv_lm * d  # (w / lm)^2 / lm / cos(alpha)
    inv_lts = m.mus_inv_lts[i]
    eps = (lmt - lmc) * inv_lts - 1.0
    ft, dft = tendon_force_length(eps, m.mus_inv_eps_t[i])
    dv = inv_h * m.mus_inv_vscale[i]  # d v~ / d lm
    vt = (lm - lm_prev) * dv
    fv, dfv = force_velocity(vt, m.fv_inv_af, m.fv_flen, m.fv_b)
    beta = m.fiber_damping
    fm = a * fl * fv + fpe + beta * vt
    dfm = (a * dfl * fv + dfpe) * inv_lopt + (a * fl * dfv + beta) * dv
    fmax = m.mus_fmax[i]
    r = fmax * (ft - fm * cos_a)
    dr = fmax * (-dft * inv_lts * inv_cos - dfm * cos_a - fm * dcos)
    return r, dr, ft * fmax


@kernel(inline="always")
def _tendon_force(m, i, lm, lmt):
    """Tendon force [N] for fiber length lm within path length lmt."""
    eps = (lmt - _fiber_along_tendon(m, i, lm)) * m.mus_inv_lts[i] - 1.0
    return m.mus_fmax[i] * tendon_force_length(eps, m.mus_inv_eps_t[i])[0]


@kernel(inline="always")
def _fiber_predictor(m, i, lm_prev, vm_prev, h):
    """Start of the step's Newton iterations: the fiber length at the previous velocity."""
    return min(max(lm_prev + h * vm_prev, m.mus_lm_min[i]), m.mus_lm_max[i])


@kernel(inline="always")
def _fiber_newton(m, i, lm, lm_prev, inv_h, lmt, a):
    """One Newton iteration on the force balance (kept within the fiber length bounds)."""
    x_fl, x_pe = _fiber_exponents(m, i, lm)
    return _fiber_newton_exp(m, i, lm, lm_prev, inv_h, lmt, a, exp(x_fl), exp(x_pe))


@kernel(inline="always")
def _fiber_newton_exp(m, i, lm, lm_prev, inv_h, lmt, a, e_fl, e_pe):
    """_fiber_newton given the exponentials of _fiber_exponents(m, i, lm)."""
    r, dr, _ = _fiber_residual_exp(m, i, lm, lm_prev, inv_h, lmt, a, e_fl, e_pe)
    lm = lm - r / dr if dr < 0.0 else lm
    return min(max(lm, m.mus_lm_min[i]), m.mus_lm_max[i])


@kernel(inline="always")
def _fiber_step(m, i, lm_prev, vm_prev, h, lmt, a, iterations):
    """New fiber length (Newton on the force balance), fiber velocity and tendon force after
    one step of length h, for one muscle (the engine runs the same operations muscle loop by
    muscle loop)."""
    inv_h = 1.0 / h
    lm = _fiber_predictor(m, i, lm_prev, vm_prev, h)
    for _ in range(iterations):
        lm = _fiber_newton(m, i, lm, lm_prev, inv_h, lmt, a)
    return lm, (lm - lm_prev) * inv_h, _tendon_force(m, i, lm, lmt)


@kernel
def _fiber_equilibrium(m, i, lmt, a):
    """Static (zero fiber velocity) equilibrium fiber length by bisection."""
    lo, hi = m.mus_lm_min[i], m.mus_lm_max[i]
    inv_h = 0.0  # zero velocity: lm_prev = lm
    r_lo = _fiber_residual(m, i, lo, lo, inv_h, lmt, a)[0]
    r_hi = _fiber_residual(m, i, hi, hi, inv_h, lmt, a)[0]
    if r_lo <= 0.0:
        return lo
    if r_hi >= 0.0:
        return hi
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        r = _fiber_residual(m, i, mid, mid, inv_h, lmt, a)[0]
        if r > 0.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@kernel
def _equilibrium_fibers(m, lmt, act, fiber, tendon_force):
    """_fiber_equilibrium of every muscle into fiber (nmus,) and the tendon force [N] there
    into tendon_force: one call from Python instead of two per muscle (each call converts
    the whole model tuple; that was most of a candidate's initial state)."""
    for i in range(lmt.shape[0]):
        lm = _fiber_equilibrium(m, i, lmt[i], act[i])
        fiber[i] = lm
        tendon_force[i] = _fiber_residual(m, i, lm, lm, 0.0, lmt[i], act[i])[2]


# --- paths -------------------------------------------------------------------------------------


@kernel(inline="always")
def _length_gradient(m, i, s, first, px, py, ux, uy, sign, seg_org, seg_dr, marm):
    """marm[i] += sign * u . dp/dq for path point p = (px, py) of segment s.

    dp/dq_j = perp(p - o_j) + dr_j for each rotational dof j above s (o_j its joint centre,
    dr_j the joint's translation derivative), from ancestor number `first` on: the dofs
    above both ends of a path piece move it rigidly and their terms would cancel exactly.
    """
    for kk in range(first, m.seg_anc.shape[1]):
        js = m.seg_anc[s, uidx(kk)]
        if js < 0:
            break
        j = uidx(js)
        o = uidx(m.dof_seg[j])
        marm[i, j] += sign * (ux * (seg_dr[o, 0] - (py - seg_org[o, 1]))
                              + uy * (seg_dr[o, 1] + px - seg_org[o, 0]))


@kernel
def _muscle_geometry(m, q, qd, seg_cs, seg_org, seg_dr, lmt, vmt, marm, pts_w):
    """Path lengths lmt (nmus,), lengthening velocities vmt (nmus,) and moment arms.

    marm (nmus, nq) = -d lmt / d q (OpenSim sign: positive moment arm = positive
    generalized force per unit tension). A muscle spans the pelvis and its own leg only, so
    only its leg's hip, knee and ankle entries are written; the others stay zero. pts_w
    (npt, 3) receives the ground positions of the path points (x, y, active flag) for
    recording.
    """
    nmus = lmt.shape[0]
    nld = m.leg_dofs.shape[1]
    for i in range(nmus):
        leg = uidx(m.mus_leg[i])
        for kk in range(nld):
            marm[i, uidx(m.leg_dofs[leg, kk])] = 0.0
        L = 0.0
        have_prev = False
        ax = ay = az = 0.0
        a_seg = -1
        adx = 0.0
        ady = 0.0
        a_spl_dof = -1
        for p in range(uidx(m.mus_pt_adr[i]), uidx(m.mus_pt_adr[i + 1])):
            cd = m.pt_cond_dof[p]
            if cd >= 0 and (q[uidx(cd)] < m.pt_cond_range[p, 0]
                            or q[uidx(cd)] > m.pt_cond_range[p, 1]):
                pts_w[p, 2] = 0.0
                continue
            si = m.pt_seg[p]
            s = uidx(si)
            lx = m.pt_pos[p, 0]
            ly = m.pt_pos[p, 1]
            dlx = 0.0
            dly = 0.0
            spl_dof = -1
            k = m.pt_spline[p, 0]
            if k >= 0:
                spl_dof = m.spl_dof[uidx(k)]
                lx, dlx, ly, dly = _spline_pair(m, uidx(k), uidx(m.pt_spline[p, 1]),
                                                q[uidx(spl_dof)])
            c, sn = seg_cs[s, 0], seg_cs[s, 1]
            bx = seg_org[s, 0] + c * lx - sn * ly
            by = seg_org[s, 1] + sn * lx + c * ly
            bz = m.pt_pos[p, 2]
            pts_w[p, 0] = bx
            pts_w[p, 1] = by
            pts_w[p, 2] = 1.0
            # ground-frame derivative of the local offset along the spline dof
            bdx = c * dlx - sn * dly
            bdy = sn * dlx + c * dly
            fixed = m.pt_len_prev[p]
            if fixed >= 0.0:
                # two fixed points of one body: constant length, no moment arm
                L += fixed
            elif have_prev:
                dx, dy, dz = bx - ax, by - ay, bz - az
                ln = math.sqrt(dx * dx + dy * dy + dz * dz)
                L += ln
                # + d|b - a|/dq from point b, - from point a; a piece between two fixed
                # points of one body has constant length (its terms cancel exactly)
                if si != a_seg or spl_dof >= 0 or a_spl_dof >= 0:
                    inv = 1.0 / ln
                    ux, uy = dx * inv, dy * inv
                    first = m.seg_common[s, uidx(a_seg)]
                    _length_gradient(m, i, s, first, bx, by, ux, uy, -1.0, seg_org, seg_dr,
                                     marm)
                    _length_gradient(m, i, uidx(a_seg), first, ax, ay, ux, uy, 1.0, seg_org,
                                     seg_dr, marm)
                    if spl_dof >= 0:
                        marm[i, uidx(spl_dof)] -= ux * bdx + uy * bdy
                    if a_spl_dof >= 0:
                        marm[i, uidx(a_spl_dof)] += ux * adx + uy * ady
            ax, ay, az = bx, by, bz
            a_seg = si
            adx, ady = bdx, bdy
            a_spl_dof = spl_dof
            have_prev = True
        lmt[i] = L
        v = 0.0
        for kk in range(nld):
            j = uidx(m.leg_dofs[leg, kk])
            v -= marm[i, j] * qd[j]
        vmt[i] = v


def muscle_geometry(m, q: np.ndarray, qd: np.ndarray | None = None):
    """(lmt, vmt, moment_arms) for one state (allocating wrapper for tests and tools)."""
    from kneeexo.model.skeleton import forward_kinematics

    nq = q.shape[0]
    qd = np.zeros(nq) if qd is None else qd
    s = forward_kinematics(m, q, qd)
    nmus = m.mus_fmax.shape[0]
    lmt, vmt = np.zeros(nmus), np.zeros(nmus)
    marm = np.zeros((nmus, nq))
    _muscle_geometry(m, q, qd, s.seg_cs, s.seg_org, s.seg_dr, lmt, vmt, marm,
                     np.zeros((m.pt_seg.shape[0], 3)))
    return lmt, vmt, marm
