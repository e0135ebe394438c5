"""The compiled simulation loop: N seconds of the walker in one call, no Python per step.

Per step n (t = n h), in this order:
  1. kinematics, muscle paths (lengths, moment arms) at (q_n, q'_n);
  2. controller -> excitations u_n (delayed sensors from steps <= n - 1);
  3. activation a_n (exact first-order step), fiber equilibrium -> fiber length, velocity and
     tendon force; the step's sensor values are logged;
  4. joint torques: muscles (moment arm x tendon force) + joint limits + the worn device's
     torque (kneeexo.sim.device; an unassisted walker carries `no_device`, which adds 0.0);
     contact forces;
  5. q''_n from M q'' = tau - b (tree L^T L factorization); semi-implicit Euler:
     q'_{n+1} = q'_n + h q''_n, q_{n+1} = q_n + h q'_{n+1};
  6. gait states and the device's foot switches from the step's ground reaction forces.
Samples are recorded every `rec_every` steps before the update (the state at t_n with the
forces that act on it). A run stops early when the centre of mass drops below `fall_height`
(status FELL) or a state becomes non-finite, |q'| > 1000 or M is not positive definite
(status DIVERGED); nothing non-finite is ever recorded.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from kneeexo.control.reflex_kernel import _gait_state_update, _open_loop, _reflex
from kneeexo.elementary import exp
from kneeexo.jit import kernel, uidx
from kneeexo.model.contact import _contact_forces
from kneeexo.model.ligaments import _limit_torques
from kneeexo.model.muscles import (
    _activation_step,
    _fiber_newton,
    _fiber_predictor,
    _muscle_geometry,
    _tendon_force,
)
from kneeexo.model.skeleton import _com, _kinematics, _mass_matrix_bias, _tree_solve
from kneeexo.sim.device import _device_energy, _device_torque, _strike_update
from kneeexo.sim.measures import _accumulate

COMPLETED, FELL, DIVERGED = 0, 1, 2
STATUS_NAMES = {COMPLETED: "completed", FELL: "fell", DIVERGED: "diverged"}
MAX_SPEED = 1000.0  # rad/s or m/s: beyond this the state is treated as diverged


class State(NamedTuple):
    """The integration state (mj_getState-like); arrays are updated in place by the loop."""

    q: np.ndarray            # (nq,)
    qd: np.ndarray           # (nq,)
    act: np.ndarray          # (nmus,) activation
    fiber_len: np.ndarray    # (nmus,) [m]
    fiber_vel: np.ndarray    # (nmus,) [m/s]
    leg_state: np.ndarray    # (2,) gait state per leg (-1 unknown)
    sens: np.ndarray         # (nbuf, nchan) sensor ring buffer
    cursor: np.ndarray       # (1,) open-loop table cursor

    def copy(self) -> State:
        return State(*(a.copy() for a in self))


class Recording(NamedTuple):
    """Recorded samples; nrec rows. Units SI; moments are generalized forces (OpenSim sign)."""

    time: np.ndarray         # (nrec,)
    q: np.ndarray            # (nrec, nq)
    qd: np.ndarray           # (nrec, nq)
    qdd: np.ndarray          # (nrec, nq)
    excitation: np.ndarray   # (nrec, nmus)
    activation: np.ndarray   # (nrec, nmus)
    fiber_length: np.ndarray  # (nrec, nmus)
    fiber_velocity: np.ndarray  # (nrec, nmus)
    tendon_force: np.ndarray  # (nrec, nmus)
    mtu_length: np.ndarray   # (nrec, nmus)
    tau_muscle: np.ndarray   # (nrec, nq)
    tau_ligament: np.ndarray  # (nrec, nq)
    grf: np.ndarray          # (nrec, 2, 3) per leg fx, fy, centre of pressure x
    leg_state: np.ndarray    # (nrec, 2)
    foot_x: np.ndarray       # (nrec, 2) ankle x - pelvis COM x per leg (the controller's)
    com: np.ndarray          # (nrec, 4) x, y, vx, vy
    head_acc: np.ndarray     # (nrec, 2) head marker acceleration
    tau_device: np.ndarray   # (nrec, nq) generalized forces of the worn device
    device_phase: np.ndarray  # (nrec, 2) the device's gait phase per leg (-1 unknown)
    device_reference: np.ndarray  # (nrec, 2, 2) its reference angle per leg (hip, knee)


class Work(NamedTuple):
    """Scratch arrays of one simulation (allocated once, reused every step)."""

    seg_ang: np.ndarray
    seg_cs: np.ndarray
    seg_org: np.ndarray
    seg_vel: np.ndarray
    seg_omega: np.ndarray
    seg_abias: np.ndarray
    seg_dr: np.ndarray
    M: np.ndarray
    b: np.ndarray
    sub: np.ndarray
    twist: np.ndarray
    L: np.ndarray
    tau: np.ndarray
    tau_mus: np.ndarray
    tau_lim: np.ndarray
    qdd: np.ndarray
    lmt: np.ndarray
    vmt: np.ndarray
    marm: np.ndarray
    pts_w: np.ndarray
    u: np.ndarray
    fm: np.ndarray
    lm_new: np.ndarray
    sph_force: np.ndarray
    leg_grf: np.ndarray
    com: np.ndarray
    load: np.ndarray
    foot_x: np.ndarray
    head: np.ndarray
    rate: np.ndarray
    tau_dev: np.ndarray
    dev_terms: np.ndarray


def make_work(m, nq: int) -> Work:
    nseg = m.seg_parent.shape[0]
    nmus = m.mus_fmax.shape[0]
    return Work(
        seg_ang=np.zeros(nseg), seg_cs=np.zeros((nseg, 2)), seg_org=np.zeros((nseg, 2)),
        seg_vel=np.zeros((nseg, 2)), seg_omega=np.zeros(nseg), seg_abias=np.zeros((nseg, 2)),
        seg_dr=np.zeros((nseg, 2)), M=np.zeros((nq, nq)), b=np.zeros(nq),
        sub=np.zeros((nseg, 7)), twist=np.zeros((nq, 3)), L=np.zeros((nq, nq)),
        tau=np.zeros(nq), tau_mus=np.zeros(nq), tau_lim=np.zeros(nq), qdd=np.zeros(nq),
        lmt=np.zeros(nmus), vmt=np.zeros(nmus), marm=np.zeros((nmus, nq)),
        pts_w=np.zeros((m.pt_seg.shape[0], 3)),
        u=np.zeros(nmus), fm=np.zeros(nmus), lm_new=np.zeros(nmus),
        sph_force=np.zeros((m.sph_seg.shape[0], 3)), leg_grf=np.zeros((2, 3)),
        com=np.zeros(4), load=np.zeros(2), foot_x=np.zeros(2), head=np.zeros(2),
        rate=np.zeros(1), tau_dev=np.zeros(nq), dev_terms=np.zeros(7),
    )


def make_recording(nrec: int, nq: int, nmus: int) -> Recording:
    z = np.zeros
    return Recording(
        time=z(nrec), q=z((nrec, nq)), qd=z((nrec, nq)), qdd=z((nrec, nq)),
        excitation=z((nrec, nmus)), activation=z((nrec, nmus)), fiber_length=z((nrec, nmus)),
        fiber_velocity=z((nrec, nmus)), tendon_force=z((nrec, nmus)),
        mtu_length=z((nrec, nmus)), tau_muscle=z((nrec, nq)), tau_ligament=z((nrec, nq)),
        grf=z((nrec, 2, 3)), leg_state=z((nrec, 2), np.int64), foot_x=z((nrec, 2)),
        com=z((nrec, 4)),
        head_acc=z((nrec, 2)), tau_device=z((nrec, nq)), device_phase=z((nrec, 2)),
        device_reference=z((nrec, 2, 2)),
    )


@kernel(inline="always")
def _head_acc(m, w, qdd, out):
    """Head marker acceleration J q'' + J' q' (the marker is fixed in the pelvis segment)."""
    c, sn = w.seg_cs[0, 0], w.seg_cs[0, 1]
    rx = c * m.head_pos[0] - sn * m.head_pos[1]
    ry = sn * m.head_pos[0] + c * m.head_pos[1]
    om = w.seg_omega[0]
    out[0] = qdd[0] - qdd[2] * ry - om * om * rx
    out[1] = qdd[1] + qdd[2] * rx - om * om * ry


@kernel(inline="always")
def _actuation(m, c, s, w, n, h, e_act, e_deact, iterations):
    """Steps 1-4 without contact: kinematics, controller, muscles, joint torques into w.tau.

    Shared by the engine and by the MuJoCo reference loop of the benchmark.
    """
    nq = s.q.shape[0]
    nmus = s.act.shape[0]
    _kinematics(m, s.q, s.qd, w.seg_ang, w.seg_cs, w.seg_org, w.seg_vel, w.seg_omega,
                w.seg_abias, w.seg_dr)
    _muscle_geometry(m, s.q, s.qd, w.seg_cs, w.seg_org, w.seg_dr, w.lmt, w.vmt, w.marm,
                     w.pts_w)
    if c.kind == 0:
        _open_loop(c, n * h, w.u, s.cursor)
    else:
        _reflex(c, m, n, s.sens, s.leg_state, w.u)
    row = uidx(n % s.sens.shape[0])
    # muscle by muscle, in branch-free loops over all muscles (they vectorize): activation
    # and the fiber-length predictor, each Newton iteration, then velocities and forces;
    # the same operations as _fiber_step
    for i in range(nmus):
        a = _activation_step(w.u[i], s.act[i], e_act, e_deact)
        s.act[i] = a if a >= m.act_min else m.act_min
        w.lm_new[i] = _fiber_predictor(m, i, s.fiber_len[i], s.fiber_vel[i], h)
    inv_h = 1.0 / h
    for _ in range(iterations):
        for i in range(nmus):
            w.lm_new[i] = _fiber_newton(m, i, w.lm_new[i], s.fiber_len[i], inv_h, w.lmt[i],
                                        s.act[i])
    for i in range(nmus):
        lm = w.lm_new[i]
        vm = (lm - s.fiber_len[i]) * inv_h
        ft = _tendon_force(m, i, lm, w.lmt[i])
        s.fiber_len[i] = lm
        s.fiber_vel[i] = vm
        w.fm[i] = ft
        s.sens[row, i] = ft / m.mus_fmax[i]
        s.sens[row, nmus + i] = lm * m.mus_inv_lopt[i]
        s.sens[row, 2 * nmus + i] = vm * m.mus_inv_vscale[i]
    s.sens[row, 3 * nmus] = s.q[2]
    s.sens[row, 3 * nmus + 1] = s.qd[2]
    _limit_torques(m, s.q, s.qd, w.tau_lim)
    # row by row (contiguous, vectorizes); the same summation order per coordinate
    for j in range(nq):
        w.tau_mus[j] = 0.0
    for i in range(nmus):
        f = w.fm[i]
        for j in range(nq):
            w.tau_mus[j] += w.marm[i, j] * f
    for j in range(nq):
        w.tau[j] = w.tau_mus[j] + w.tau_lim[j]


@kernel(inline="always")
def _step(m, c, s, w, n, h, e_act, e_deact, iterations, body_weight, dv, ds):
    """One step of the loop (see module docstring). Returns False if the state diverged."""
    nq = s.q.shape[0]
    _actuation(m, c, s, w, n, h, e_act, e_deact, iterations)
    _device_torque(dv, ds, s.q, s.qd, n * h, w.tau_dev, w.dev_terms)
    for leg in range(2):
        for j in range(2):
            k = uidx(dv.dof[leg, j])
            w.tau[k] += w.tau_dev[k]
    _contact_forces(m, w.seg_cs, w.seg_org, w.seg_vel, w.seg_omega, w.seg_dr, w.tau,
                    w.sph_force, w.leg_grf)
    _mass_matrix_bias(m, w.seg_cs, w.seg_org, w.seg_omega, w.seg_abias, w.seg_dr, w.M, w.b,
                      w.sub, w.twist)
    for j in range(nq):
        w.tau[j] -= w.b[j]
    if not _tree_solve(w.M, m.dof_anc, m.dof_nanc, w.tau, w.L, w.qdd):
        return False
    # foot positions (ankle x - pelvis COM x; recorded for every controller) and, for the
    # state machine, SCONE's leg load: the magnitude of the leg's contact force / body weight
    ca, sa = w.seg_cs[0, 0], w.seg_cs[0, 1]
    px = w.seg_org[0, 0] + ca * m.pelvis_ref[0] - sa * m.pelvis_ref[1]
    for leg in range(2):
        w.foot_x[leg] = w.seg_org[uidx(m.leg_foot_seg[leg]), 0] - px
    if c.kind == 1:
        for leg in range(2):
            w.load[leg] = math.sqrt(w.leg_grf[leg, 0] ** 2 + w.leg_grf[leg, 1] ** 2) / body_weight
        _gait_state_update(c, w.load, w.foot_x, s.leg_state)
    _strike_update(dv, ds, w.leg_grf, body_weight, n * h)
    ok = True
    for j in range(nq):
        if not (math.isfinite(w.qdd[j])):
            ok = False
    return ok


@kernel
def _record(m, s, w, r, k, t, ds):
    nq = s.q.shape[0]
    nmus = s.act.shape[0]
    r.time[k] = t
    for j in range(nq):
        r.q[k, j] = s.q[j]
        r.qd[k, j] = s.qd[j]
        r.qdd[k, j] = w.qdd[j]
        r.tau_muscle[k, j] = w.tau_mus[j]
        r.tau_ligament[k, j] = w.tau_lim[j]
    for i in range(nmus):
        r.excitation[k, i] = w.u[i]
        r.activation[k, i] = s.act[i]
        r.fiber_length[k, i] = s.fiber_len[i]
        r.fiber_velocity[k, i] = s.fiber_vel[i]
        r.tendon_force[k, i] = w.fm[i]
        r.mtu_length[k, i] = w.lmt[i]
    for leg in range(2):
        r.leg_state[k, leg] = s.leg_state[leg]
        r.foot_x[k, leg] = w.foot_x[leg]
        for a in range(3):
            r.grf[k, leg, a] = w.leg_grf[leg, a]
    _com(m, w.seg_cs, w.seg_org, w.seg_vel, w.seg_omega, w.com)
    for a in range(4):
        r.com[k, a] = w.com[a]
    r.head_acc[k, 0] = w.head[0]
    r.head_acc[k, 1] = w.head[1]
    for j in range(nq):
        r.tau_device[k, j] = w.tau_dev[j]
    for leg in range(2):
        r.device_phase[k, leg] = ds.phase[leg]
        for a in range(2):
            r.device_reference[k, leg, a] = ds.q_ref[leg, a]


@kernel
def _simulate(m, c, me, s, w, r, acc, first, nsteps, h, rec_every, fall_height, iterations,
              dv, ds):
    """Run steps first .. nsteps - 1 from state s (updated in place), recording into r and
    adding the objective measures (kneeexo.sim.measures) into acc; the device dv (state ds,
    energy sums in ds.acc) acts on the joints. A walk goes on from where a call with
    nsteps = first left it (the population engine steps its rest walk on, up to the step
    where it moves into a lane).

    Returns (status, steps done, samples recorded).
    """
    nq = s.q.shape[0]
    e_act = exp(-h / m.tau_act)
    e_deact = exp(-h / m.tau_deact)
    mass = 0.0
    for k in range(m.seg_mass.shape[0]):
        mass += m.seg_mass[k]
    body_weight = mass * m.gravity
    nrec = 0
    status = 0
    n = first
    while n < nsteps:
        ok = _step(m, c, s, w, n, h, e_act, e_deact, iterations, body_weight, dv, ds)
        if not ok:
            status = 2
            break
        _head_acc(m, w, w.qdd, w.head)
        _com(m, w.seg_cs, w.seg_org, w.seg_vel, w.seg_omega, w.com)
        _accumulate(m, me, n, h, w.u, s.act, s.fiber_len, s.fiber_vel, w.fm, w.head, w.tau_lim,
                    w.com, acc, w.rate)
        _device_energy(dv, ds, s.qd, w.tau_dev, h)
        if rec_every > 0 and n % rec_every == 0 and nrec < r.time.shape[0]:
            _record(m, s, w, r, nrec, n * h, ds)
            nrec += 1
        if w.com[1] < fall_height:
            status = 1
            break
        for j in range(nq):
            s.qd[j] += h * w.qdd[j]
            s.q[j] += h * s.qd[j]
        diverged = False
        for j in range(nq):
            if not (math.isfinite(s.q[j]) and abs(s.qd[j]) < 1000.0):
                diverged = True
        if diverged:
            status = 2
            n += 1
            break
        n += 1
    return status, n, nrec
