"""Contact and joint-limit kernels (kneeexo.model.contact, kneeexo.model.ligaments) for LANES
candidates at once: the same operations per lane, the lane as the last axis, branch-free
(layout rules: kneeexo.model.skeleton_lanes).

Where the scalar contact kernel skips a sphere (not touching, or pulled rather than pushed),
every lane computes the sphere's force and adds it only where it acts: `x + f if on else x`,
which leaves x bit for bit as the scalar kernel does; a sphere that acts in no lane adds
nothing at all.
"""

from __future__ import annotations

import math

from kneeexo.jit import LANES, lanes, uidx
from kneeexo.model.skeleton_lanes import T_SCRATCH


@lanes(inline="always")
def _smooth_step_l(t):
    """kneeexo.model.ligaments._smooth_step as one expression (selects, no branch)."""
    p = t * t * t * (10.0 + t * (6.0 * t - 15.0))
    return 0.0 if t <= 0.0 else (1.0 if t >= 1.0 else p)


@lanes(inline="always")
def _limit_torques_l(m, q, qd, tau):
    """kneeexo.model.ligaments._limit_torques per lane: tau (nq, LANES)."""
    for j in range(tau.shape[0]):
        for k in range(LANES):
            tau[j, k] = 0.0
    for kk in range(m.lim_dof.shape[0]):
        j = uidx(m.lim_dof[kk])
        up = m.lim_upper[kk]
        lo = m.lim_lower[kk]
        tr = m.lim_transition[kk]
        K = m.lim_stiffness[kk]
        D = m.lim_damping[kk]
        for k in range(LANES):
            x = q[j, k]
            s_up = _smooth_step_l((x - up) / tr)
            s_lo = _smooth_step_l((lo - x) / tr)
            tau[j, k] += (-K * s_up * (x - up) + K * s_lo * (lo - x)
                          - D * (s_up + s_lo) * qd[j, k])


@lanes(inline="always")
def _contact_forces_l(m, w):
    """kneeexo.model.contact._contact_forces per lane: adds to w.tau; per leg w.grf_fx,
    w.grf_fy (2, LANES) and the centre of pressure x w.grf_cop (0 when unloaded)."""
    kk = 4.0 / 3.0 * m.cnt_stiffness * math.sqrt(m.cnt_stiffness)
    tau = w.tau
    t = w.t
    X = T_SCRATCH * LANES  # 5 slots: force point x, y, friction, normal force, acts
    Y, FT, FN, ON = X + LANES, X + 2 * LANES, X + 3 * LANES, X + 4 * LANES
    for leg in range(2):
        for k in range(LANES):
            w.grf_fx[leg, k] = 0.0
            w.grf_fy[leg, k] = 0.0
            w.grf_cop[leg, k] = 0.0
    for ks in range(m.sph_seg.shape[0]):
        s = uidx(m.sph_seg[ks])
        r = m.sph_radius[ks]
        leg = uidx(m.sph_leg[ks])
        for k in range(LANES):
            c, sn = w.seg_c[s, k], w.seg_s[s, k]
            rx = c * m.sph_pos[ks, 0] - sn * m.sph_pos[ks, 1]
            ry = sn * m.sph_pos[ks, 0] + c * m.sph_pos[ks, 1]
            cx = w.seg_ox[s, k] + rx
            cy = w.seg_oy[s, k] + ry
            depth = r - cy
            py_c = -m.cnt_depth_share * depth
            om = w.seg_om[s, k]
            px, py = cx - w.seg_ox[s, k], py_c - w.seg_oy[s, k]
            vx = w.seg_vx[s, k] - om * py
            vy = w.seg_vy[s, k] + om * px
            # the square root of a negative depth is NaN in lanes that do not touch: never
            # selected
            fn = kk * math.sqrt(r * depth) * depth * (1.0 - 1.5 * m.cnt_dissipation * vy)
            vslip = abs(vx)
            vrel = vslip / m.cnt_vt
            mu = min(vrel, 1.0) * (m.cnt_mu_dynamic + 2.0 * (m.cnt_mu_static - m.cnt_mu_dynamic)
                                   / (1.0 + vrel * vrel)) + m.cnt_mu_viscous * vslip
            ft = -mu * fn * (1.0 if vx > 0.0 else -1.0)
            t[X + k] = cx
            t[Y + k] = py_c
            t[FT + k] = ft if vslip != 0.0 else 0.0
            t[FN + k] = fn
            # the scalar kernel's tests as written (NaN passes them the same way)
            t[ON + k] = 1.0 if not (depth <= 0.0) and not (fn <= 0.0) else 0.0
        acts = 0.0
        for k in range(LANES):
            acts += t[ON + k]
        if acts == 0.0:  # touches in no lane (a foot in swing): every sum below adds -0.0
            continue
        # kneeexo.model.skeleton._add_point_force, one generalized force per loop
        for k in range(LANES):
            tau[0, k] = tau[0, k] + (t[FT + k] if t[ON + k] != 0.0 else -0.0)
        for k in range(LANES):
            tau[1, k] = tau[1, k] + (t[FN + k] if t[ON + k] != 0.0 else -0.0)
        for k in range(LANES):
            x, y, fx, fy = t[X + k], t[Y + k], t[FT + k], t[FN + k]
            g = -(y - w.seg_oy[0, k]) * fx + (x - w.seg_ox[0, k]) * fy
            tau[2, k] = tau[2, k] + (g if t[ON + k] != 0.0 else -0.0)
        for a in range(m.seg_anc.shape[1]):
            js = m.seg_anc[s, a]
            if js < 0:
                break
            j = uidx(js)
            o = uidx(m.dof_seg[j])
            for k in range(LANES):
                x, y, fx, fy = t[X + k], t[Y + k], t[FT + k], t[FN + k]
                g = ((w.seg_drx[o, k] - (y - w.seg_oy[o, k])) * fx
                     + (w.seg_dry[o, k] + x - w.seg_ox[o, k]) * fy)
                tau[j, k] = tau[j, k] + (g if t[ON + k] != 0.0 else -0.0)
        for k in range(LANES):
            on = t[ON + k] != 0.0
            w.grf_fx[leg, k] = w.grf_fx[leg, k] + (t[FT + k] if on else -0.0)
            w.grf_fy[leg, k] = w.grf_fy[leg, k] + (t[FN + k] if on else -0.0)
            w.grf_cop[leg, k] = w.grf_cop[leg, k] + (t[FN + k] * t[X + k] if on else -0.0)
    for leg in range(2):
        for k in range(LANES):
            fy = w.grf_fy[leg, k]
            w.grf_cop[leg, k] = w.grf_cop[leg, k] / (fy if fy > 0.0 else 1.0)
