"""Planar multibody dynamics of the segment tree (compiled kernels).

Equations of motion M(q) q'' + b(q, q') = tau, with b = C(q, q') q' + G(q) (Coriolis,
centrifugal and gravity), built from segment centre-of-mass Jacobians:
M = sum_s m_s Jv_s^T Jv_s + I_s Jw_s^T Jw_s and b = sum_s Jv_s^T m_s (a_bias_s + g e_y), where
a_bias is the velocity-product acceleration of the centre of mass. In the plane the Jacobian
column of a rotational coordinate j at point p is perp(p - o_j) = (-(p_y - o_jy), p_x - o_jx)
with o_j the joint centre, and of the pelvis translations the unit vectors.

Kernels take the constant model `m` (ModelArrays) and caller-owned scratch arrays, allocate
nothing, and write only into their output arguments.
"""

from __future__ import annotations

import math

import numpy as np

from kneeexo.jit import kernel
from kneeexo.model.splines import _spline


@kernel
def _kinematics(m, q, qd, seg_ang, seg_cs, seg_org, seg_vel, seg_omega, seg_abias, seg_dr):
    """Segment poses and velocities in the ground frame.

    seg_ang (nseg,) absolute angle; seg_cs (nseg, 2) its cos, sin; seg_org (nseg, 2) origin
    (joint centre); seg_vel (nseg, 2) origin velocity; seg_omega (nseg,) angular velocity;
    seg_abias (nseg, 2) velocity-product acceleration of the origin; seg_dr (nseg, 2) ground-
    frame derivative of the joint centre along the segment's own dof (translating knee), which
    adds to that dof's Jacobian column for every point below the joint.
    """
    nseg = m.seg_parent.shape[0]
    for s in range(nseg):
        p = m.seg_parent[s]
        if p < 0:
            seg_ang[s] = q[2]
            seg_org[s, 0] = q[0]
            seg_org[s, 1] = q[1]
            seg_vel[s, 0] = qd[0]
            seg_vel[s, 1] = qd[1]
            seg_omega[s] = qd[2]
            seg_abias[s, 0] = 0.0
            seg_abias[s, 1] = 0.0
            seg_dr[s, 0] = 0.0
            seg_dr[s, 1] = 0.0
        else:
            c, sn = seg_cs[p, 0], seg_cs[p, 1]
            d = m.seg_dof[s]
            jx, jy = m.seg_joint[s, 0], m.seg_joint[s, 1]
            djx = djy = ddjx = ddjy = 0.0
            if m.seg_jspl[s, 0] >= 0:
                jx, djx, ddjx = _spline(m, m.seg_jspl[s, 0], q[d])
                jy, djy, ddjy = _spline(m, m.seg_jspl[s, 1], q[d])
            rx = c * jx - sn * jy
            ry = sn * jx + c * jy
            drx = c * djx - sn * djy
            dry = sn * djx + c * djy
            ux = qd[d]
            w = seg_omega[p]
            seg_dr[s, 0] = drx
            seg_dr[s, 1] = dry
            seg_org[s, 0] = seg_org[p, 0] + rx
            seg_org[s, 1] = seg_org[p, 1] + ry
            seg_vel[s, 0] = seg_vel[p, 0] - w * ry + drx * ux
            seg_vel[s, 1] = seg_vel[p, 1] + w * rx + dry * ux
            seg_abias[s, 0] = (seg_abias[p, 0] - w * w * rx - 2.0 * w * ux * dry
                               + (c * ddjx - sn * ddjy) * ux * ux)
            seg_abias[s, 1] = (seg_abias[p, 1] - w * w * ry + 2.0 * w * ux * drx
                               + (sn * ddjx + c * ddjy) * ux * ux)
            d = m.seg_dof[s]
            seg_ang[s] = seg_ang[p] + q[d]
            seg_omega[s] = w + qd[d]
        seg_cs[s, 0] = math.cos(seg_ang[s])
        seg_cs[s, 1] = math.sin(seg_ang[s])


@kernel
def _point_world(m, s, px, py, seg_cs, seg_org, out):
    """Ground position of the point (px, py) of segment s, written into out (2,)."""
    c, sn = seg_cs[s, 0], seg_cs[s, 1]
    out[0] = seg_org[s, 0] + c * px - sn * py
    out[1] = seg_org[s, 1] + sn * px + c * py


@kernel
def _add_point_force(m, s, x, y, fx, fy, seg_org, seg_dr, tau):
    """tau += J^T f for a ground-frame force (fx, fy) at ground point (x, y) of segment s."""
    tau[0] += fx
    tau[1] += fy
    root = 0
    tau[2] += -(y - seg_org[root, 1]) * fx + (x - seg_org[root, 0]) * fy
    for k in range(m.seg_anc.shape[1]):
        j = m.seg_anc[s, k]
        if j < 0:
            break
        o = m.dof_seg[j]
        tau[j] += ((seg_dr[o, 0] - (y - seg_org[o, 1])) * fx
                   + (seg_dr[o, 1] + x - seg_org[o, 0]) * fy)


@kernel
def _mass_matrix_bias(m, seg_cs, seg_org, seg_omega, seg_abias, seg_dr, M, b, jv, cols):
    """Mass matrix M (nq, nq) and bias forces b (nq,) = C(q, q') q' + G(q).

    jv (2, nq_max_chain) and cols (nq_max_chain,) are scratch.
    """
    nq = M.shape[0]
    for i in range(nq):
        b[i] = 0.0
        for j in range(nq):
            M[i, j] = 0.0
    nseg = m.seg_parent.shape[0]
    g = m.gravity
    for s in range(nseg):
        ms = m.seg_mass[s]
        c, sn = seg_cs[s, 0], seg_cs[s, 1]
        rx = c * m.seg_com[s, 0] - sn * m.seg_com[s, 1]
        ry = sn * m.seg_com[s, 0] + c * m.seg_com[s, 1]
        px = seg_org[s, 0] + rx
        py = seg_org[s, 1] + ry
        w = seg_omega[s]
        ax = seg_abias[s, 0] - w * w * rx
        ay = seg_abias[s, 1] - w * w * ry + g
        # columns of the COM Jacobian: tx, ty, tilt, then the leg dofs above s
        n = 3
        cols[0] = 0
        jv[0, 0] = 1.0
        jv[1, 0] = 0.0
        cols[1] = 1
        jv[0, 1] = 0.0
        jv[1, 1] = 1.0
        cols[2] = 2
        jv[0, 2] = -(py - seg_org[0, 1])
        jv[1, 2] = px - seg_org[0, 0]
        for k in range(m.seg_anc.shape[1]):
            j = m.seg_anc[s, k]
            if j < 0:
                break
            o = m.dof_seg[j]
            cols[n] = j
            jv[0, n] = seg_dr[o, 0] - (py - seg_org[o, 1])
            jv[1, n] = seg_dr[o, 1] + px - seg_org[o, 0]
            n += 1
        inertia = m.seg_inertia[s]
        # columns are in increasing dof order: fill the lower triangle, mirror below
        for a in range(n):
            ia = cols[a]
            b[ia] += ms * (jv[0, a] * ax + jv[1, a] * ay)
            wa = 1.0 if a >= 2 else 0.0
            for bb in range(a + 1):
                ib = cols[bb]
                wb = 1.0 if bb >= 2 else 0.0
                M[ia, ib] += ms * (jv[0, a] * jv[0, bb] + jv[1, a] * jv[1, bb]) + inertia * wa * wb
    for i in range(nq):
        for j in range(i + 1, nq):
            M[i, j] = M[j, i]


@kernel
def _cholesky_solve(M, rhs, L, out):
    """Solve M out = rhs for symmetric positive definite M; L (nq, nq) is scratch.

    Returns False if M is not positive definite (non-finite or singular state).
    """
    n = M.shape[0]
    for j in range(n):
        s = M[j, j]
        for k in range(j):
            s -= L[j, k] * L[j, k]
        if not s > 0.0:
            return False
        d = math.sqrt(s)
        L[j, j] = d
        for i in range(j + 1, n):
            t = M[i, j]
            for k in range(j):
                t -= L[i, k] * L[j, k]
            L[i, j] = t / d
    for i in range(n):
        t = rhs[i]
        for k in range(i):
            t -= L[i, k] * out[k]
        out[i] = t / L[i, i]
    for i in range(n - 1, -1, -1):
        t = out[i]
        for k in range(i + 1, n):
            t -= L[k, i] * out[k]
        out[i] = t / L[i, i]
    return True


@kernel(inline="always")
def _com(m, seg_cs, seg_org, seg_vel, seg_omega, out):
    """Whole-body centre of mass position and velocity: out = (x, y, vx, vy)."""
    mt = 0.0
    x = y = vx = vy = 0.0
    for s in range(m.seg_parent.shape[0]):
        ms = m.seg_mass[s]
        c, sn = seg_cs[s, 0], seg_cs[s, 1]
        rx = c * m.seg_com[s, 0] - sn * m.seg_com[s, 1]
        ry = sn * m.seg_com[s, 0] + c * m.seg_com[s, 1]
        w = seg_omega[s]
        x += ms * (seg_org[s, 0] + rx)
        y += ms * (seg_org[s, 1] + ry)
        vx += ms * (seg_vel[s, 0] - w * ry)
        vy += ms * (seg_vel[s, 1] + w * rx)
        mt += ms
    out[0] = x / mt
    out[1] = y / mt
    out[2] = vx / mt
    out[3] = vy / mt


class Scratch:
    """Caller-owned work arrays for the skeleton kernels (allocated once per simulation)."""

    def __init__(self, nq: int, nseg: int) -> None:
        self.seg_ang = np.zeros(nseg)
        self.seg_cs = np.zeros((nseg, 2))
        self.seg_org = np.zeros((nseg, 2))
        self.seg_vel = np.zeros((nseg, 2))
        self.seg_omega = np.zeros(nseg)
        self.seg_abias = np.zeros((nseg, 2))
        self.seg_dr = np.zeros((nseg, 2))
        self.M = np.zeros((nq, nq))
        self.b = np.zeros(nq)
        self.jv = np.zeros((2, nq))
        self.cols = np.zeros(nq, np.int64)
        self.L = np.zeros((nq, nq))


def mass_matrix_bias(m, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M(q) and b(q, q') = C q' + G for one state (allocating wrapper for tests and tools)."""
    nq = q.shape[0]
    s = Scratch(nq, m.seg_parent.shape[0])
    _kinematics(m, q, qd, s.seg_ang, s.seg_cs, s.seg_org, s.seg_vel, s.seg_omega, s.seg_abias,
                s.seg_dr)
    _mass_matrix_bias(m, s.seg_cs, s.seg_org, s.seg_omega, s.seg_abias, s.seg_dr, s.M, s.b,
                      s.jv, s.cols)
    return s.M.copy(), s.b.copy()


def point_jacobian(m, q: np.ndarray, seg: int, local: np.ndarray) -> np.ndarray:
    """(2, nq) Jacobian of a point fixed in segment `seg` (allocating wrapper)."""
    nq = q.shape[0]
    s = Scratch(nq, m.seg_parent.shape[0])
    _kinematics(m, q, np.zeros(nq), s.seg_ang, s.seg_cs, s.seg_org, s.seg_vel, s.seg_omega,
                s.seg_abias, s.seg_dr)
    p = np.zeros(2)
    _point_world(m, seg, local[0], local[1], s.seg_cs, s.seg_org, p)
    J = np.zeros((2, nq))
    for axis in range(2):
        tau = np.zeros(nq)
        f = np.zeros(2)
        f[axis] = 1.0
        _add_point_force(m, seg, p[0], p[1], f[0], f[1], s.seg_org, s.seg_dr, tau)
        J[axis] = tau
    return J


def forward_kinematics(m, q: np.ndarray, qd: np.ndarray | None = None) -> Scratch:
    """Segment poses for one state (allocating wrapper)."""
    nq = q.shape[0]
    s = Scratch(nq, m.seg_parent.shape[0])
    qd = np.zeros(nq) if qd is None else qd
    _kinematics(m, q, qd, s.seg_ang, s.seg_cs, s.seg_org, s.seg_vel, s.seg_omega, s.seg_abias,
                s.seg_dr)
    return s
