"""Foot-ground contact: spheres against the ground plane y = 0 (compiled kernel).

Simbody's HuntCrossleyForce (OpenSim 3.3 and 4.x; HuntCrossleyForceImpl::calcForce), with the
effective parameters of the ground-foot pair from kneeexo.model.spec.hunt_crossley_pair
(stiffness s = s1 s2 / (s1 + s2) of the materials' k^(2/3), stiffness-weighted dissipation c,
harmonic-mean friction coefficients):
  Hertz force  f_H = 4/3 s d sqrt(R s d), d the sphere's penetration, R its radius;
  normal force f = f_H (1 + 3/2 c v_n), v_n the approach speed of the sphere's point at the
               contact; nothing acts where f <= 0 (a sphere leaving the ground faster than
               2/(3c) is not pulled back);
  friction     f (min(v/vt, 1) (mu_d + 2 (mu_s - mu_d) / (1 + (v/vt)^2)) + mu_v v) against the
               slip v of that point.
OpenSim 4.6 computes exactly this (tests/test_contact.py compares the two over depths, approach
and separation speeds, slips and spins, for equal and for unequal materials).
The force acts at the point depth_share x d below the ground, straight below the sphere's
centre (Simbody: half-way into the overlap, shifted by the materials' stiffness ratio; half-way
for equal materials).
"""

from __future__ import annotations

import math

from kneeexo.jit import kernel, uidx
from kneeexo.model.skeleton import _add_point_force


@kernel
def _contact_forces(m, seg_cs, seg_org, seg_vel, seg_omega, seg_dr, tau, sph_force, leg_grf):
    """Add contact generalized forces to tau (nq,).

    sph_force (nsph, 3): per sphere (fx, fy, x of the contact point);
    leg_grf (2, 3): per leg total (fx, fy) and centre of pressure x (0 when unloaded).
    """
    kk = 4.0 / 3.0 * m.cnt_stiffness * math.sqrt(m.cnt_stiffness)
    for leg in range(2):
        leg_grf[leg, 0] = 0.0
        leg_grf[leg, 1] = 0.0
        leg_grf[leg, 2] = 0.0
    for k in range(m.sph_seg.shape[0]):
        s = uidx(m.sph_seg[k])
        c, sn = seg_cs[s, 0], seg_cs[s, 1]
        rx = c * m.sph_pos[k, 0] - sn * m.sph_pos[k, 1]
        ry = sn * m.sph_pos[k, 0] + c * m.sph_pos[k, 1]
        cx = seg_org[s, 0] + rx
        cy = seg_org[s, 1] + ry
        r = m.sph_radius[k]
        depth = r - cy
        sph_force[k, 0] = 0.0
        sph_force[k, 1] = 0.0
        sph_force[k, 2] = cx
        if depth <= 0.0:
            continue
        py_c = -m.cnt_depth_share * depth  # the force point (cx, py_c)
        w = seg_omega[s]
        # velocity of the body point at the force point
        px, py = cx - seg_org[s, 0], py_c - seg_org[s, 1]
        vx = seg_vel[s, 0] - w * py
        vy = seg_vel[s, 1] + w * px
        fn = kk * math.sqrt(r * depth) * depth * (1.0 - 1.5 * m.cnt_dissipation * vy)
        if fn <= 0.0:
            continue
        ft = 0.0
        vslip = abs(vx)
        if vslip != 0.0:
            vrel = vslip / m.cnt_vt
            mu = min(vrel, 1.0) * (m.cnt_mu_dynamic + 2.0 * (m.cnt_mu_static - m.cnt_mu_dynamic)
                                   / (1.0 + vrel * vrel)) + m.cnt_mu_viscous * vslip
            ft = -mu * fn * (1.0 if vx > 0.0 else -1.0)
        _add_point_force(m, s, cx, py_c, ft, fn, seg_org, seg_dr, tau)
        sph_force[k, 0] = ft
        sph_force[k, 1] = fn
        leg = uidx(m.sph_leg[k])
        leg_grf[leg, 0] += ft
        leg_grf[leg, 1] += fn
        leg_grf[leg, 2] += fn * cx
    for leg in range(2):
        if leg_grf[leg, 1] > 0.0:
            leg_grf[leg, 2] /= leg_grf[leg, 1]

