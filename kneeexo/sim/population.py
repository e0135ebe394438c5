"""The population engine: many candidates' walks stepped together in one compiled loop.

The candidates of a CMA-ES generation (or a worker's share of it) are laid out in blocks of
LANES lanes (kneeexo.jit.LANES: two vectors of doubles, 8 with AVX2, 16 with AVX-512): every
state array is (nblock, ..., LANES), the lane the last and contiguous axis, so the
per-candidate arithmetic of each kernel (kneeexo.model.*_lanes, kneeexo.control.reflex_lanes,
kneeexo.sim.measures_lanes) is vector instructions over the lanes. Each step runs the
scalar engine's step (kneeexo.sim.engine, the same order: kinematics, paths, controller,
muscles, torques, contact, dynamics, gait states, measures, integration) on every live block.

Lanes that finish (fell, diverged, or a failed step) are written out and the last live lane
moves into their place, so the live lanes stay packed at the front and the loop steps
ceil(live / LANES) blocks; idle lanes of the last block repeat a live lane (benign numbers).
A block step costs about as much as LANES / 2 scalar steps, so a rest of one walk after the
full blocks (a generation of 17 is 2 x 8 + 1, or 16 + 1) walks in the scalar engine
instead, and moves back into a lane when one is free: it is stepped (in the scalar engine's
own loop) only up to the step where it moves, or to the end. The loop ends when no walk is
live or the duration is reached.

Same equations and the same operations per lane as the scalar engine, with no fused
multiply-add, no fast-math and the same exp, sin and cos (kneeexo.elementary, no libm): each
candidate's measures, status, steps and final state are bit for bit those of
kneeexo.sim.run.simulate (tests/test_population.py), whether it moved between the lanes and
the scalar engine or not.
Not recorded: the population engine serves the optimizer, which records nothing
(record_hz 0); simulate one candidate with kneeexo.sim.run to record it.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from kneeexo.control.arrays import ControllerArrays
from kneeexo.control.reflex_lanes import (
    _gait_state_l,
    _reflex_l,
    check_population,
    lane_controller,
)
from kneeexo.elementary import exp
from kneeexo.jit import LANES, lanes, uidx
from kneeexo.model.contact_lanes import _contact_forces_l
from kneeexo.model.muscles_lanes import (
    _fibers_l,
    _joint_torques_l,
    _muscle_geometry_l,
    path_program,
)
from kneeexo.model.skeleton_lanes import (
    N_SCRATCH,
    N_SLOTS,
    T_COM,
    T_FOOT,
    T_LOAD,
    _com_l,
    _head_acc_l,
    _kinematics_l,
    _mass_matrix_bias_l,
    _tree_solve_l,
)
from kneeexo.model.spec import Model
from kneeexo.sim.device import DeviceState, device_state, no_device
from kneeexo.sim.engine import (
    COMPLETED,
    DIVERGED,
    FELL,
    MAX_SPEED,
    State,
    Work,
    _simulate,
    make_recording,
    make_work,
)
from kneeexo.sim.measures import N_ACC, MeasureArrays, make_measures
from kneeexo.sim.measures_lanes import _accumulate_l
from kneeexo.sim.run import DEFAULT_STEP_HZ, SimResult, _com_of

RUNNING = -1
END_FAILED, END_FELL, END_DIVERGED = 0, 1, 2  # how a lane's walk ended (fin codes)


class LaneState(NamedTuple):
    """The integration state of every lane (kneeexo.sim.engine.State with a block and a
    lane axis) and what each lane carries from step to step."""

    q: np.ndarray            # (nblock, nq, LANES)
    qd: np.ndarray           # (nblock, nq, LANES)
    act: np.ndarray          # (nblock, nmus, LANES)
    fiber_len: np.ndarray    # (nblock, nmus, LANES)
    fiber_vel: np.ndarray    # (nblock, nmus, LANES)
    leg_state: np.ndarray    # (nblock, 2, LANES)
    sens: np.ndarray         # (nblock, nbuf, nchan, LANES)
    rate: np.ndarray         # (nblock, LANES) last energy rate
    acc: np.ndarray          # (nblock, N_ACC, LANES) objective measures
    com: np.ndarray          # (nblock, 4, LANES) centre of mass at the last successful step
    fall_height: np.ndarray  # (nblock, LANES)
    cand: np.ndarray         # (nblock, LANES) the candidate in the lane
    fin: np.ndarray          # (nblock, LANES) RUNNING or END_* after a step


class LaneWork(NamedTuple):
    """Scratch arrays of one block (kneeexo.sim.engine.Work with a lane axis, vector
    quantities split by component; layout rules: kneeexo.model.skeleton_lanes)."""

    t: np.ndarray            # (N_SLOTS * LANES,) flat scratch, slot r at r * LANES
    ta: np.ndarray           # (4 * LANES,) a muscle's moment arms and length
    it: np.ndarray           # (2 * LANES,) integer scratch
    ji: np.ndarray           # (LANES,) spline intervals
    pat: np.ndarray          # (LANES,) conditional-point pattern
    ok: np.ndarray           # (LANES,) the step succeeded
    seg_ang: np.ndarray      # (nseg, LANES) absolute angle
    seg_c: np.ndarray        # its cosine, sine
    seg_s: np.ndarray
    seg_ox: np.ndarray       # origin
    seg_oy: np.ndarray
    seg_vx: np.ndarray       # origin velocity
    seg_vy: np.ndarray
    seg_om: np.ndarray       # angular velocity
    seg_ax: np.ndarray       # velocity-product acceleration of the origin
    seg_ay: np.ndarray
    seg_drx: np.ndarray      # joint-centre derivative along the segment's dof
    seg_dry: np.ndarray
    sub_m: np.ndarray        # (nseg, LANES) subtree mass, first moments, inertia, wrench
    sub_hx: np.ndarray
    sub_hy: np.ndarray
    sub_i: np.ndarray
    sub_fx: np.ndarray
    sub_fy: np.ndarray
    sub_mo: np.ndarray
    tw0: np.ndarray          # (nq, LANES) dof twists
    tw1: np.ndarray
    tw2: np.ndarray
    M: np.ndarray            # (nq, nq, LANES)
    Lf: np.ndarray           # (nq, nq, LANES) its factor
    bias: np.ndarray         # (nq, LANES)
    tau: np.ndarray
    tau_mus: np.ndarray
    tau_lim: np.ndarray
    qdd: np.ndarray
    lmt: np.ndarray          # (nmus, LANES)
    vmt: np.ndarray
    u: np.ndarray
    fm: np.ndarray
    lm_new: np.ndarray
    ex_fl: np.ndarray        # (nmus, LANES) exponents, then exponentials, of the curves
    ex_pe: np.ndarray
    marm: np.ndarray         # (nmus, nq, LANES)
    pw_x: np.ndarray         # (npt, LANES) path points
    pw_y: np.ndarray
    pw_dx: np.ndarray
    pw_dy: np.ndarray
    grf_fx: np.ndarray       # (2, LANES) per leg
    grf_fy: np.ndarray
    grf_cop: np.ndarray


class PopulationOutput(NamedTuple):
    """Per candidate (candidate-major): how its walk ended and its final state."""

    status: np.ndarray       # (ncand,)
    steps: np.ndarray        # (ncand,)
    acc: np.ndarray          # (ncand, N_ACC)
    com: np.ndarray          # (ncand, 4)
    q: np.ndarray            # (ncand, nq)
    qd: np.ndarray
    act: np.ndarray          # (ncand, nmus)
    fiber_len: np.ndarray
    fiber_vel: np.ndarray
    leg_state: np.ndarray    # (ncand, 2)
    sens: np.ndarray         # (ncand, nbuf, nchan)


class ScalarWalk(NamedTuple):
    """One walk stepped by the scalar engine inside the population loop (kneeexo.sim.engine
    arrays; what a lane carries from step to step is moved in and out of it)."""

    ctrl: ControllerArrays   # the population's structure; per-candidate laws moved in
    state: State
    work: Work               # its com and rate carry over from step to step, as in a lane
    device_state: DeviceState
    acc: np.ndarray          # (N_ACC,) objective measures
    fall_height: np.ndarray  # (1,)
    cand: np.ndarray         # (1,) the candidate, -1: the walk is free
    step: np.ndarray         # (1,) the steps it has done


def make_scalar_walk(model: Model, controller: ControllerArrays, state: State) -> ScalarWalk:
    """A free scalar walk for a population of controller's structure and state's sizes."""
    ctrl = ControllerArrays(*(a.copy() if isinstance(a, np.ndarray) else a for a in controller))
    return ScalarWalk(ctrl=ctrl, state=state.copy(), work=make_work(model.arrays, model.nq),
                      device_state=device_state(), acc=np.zeros(N_ACC),
                      fall_height=np.zeros(1), cand=np.full(1, -1, np.int64),
                      step=np.zeros(1, np.int64))


def make_lane_work(m, nq: int) -> LaneWork:
    nseg = m.seg_parent.shape[0]
    nmus = m.mus_fmax.shape[0]
    npt = m.pt_seg.shape[0]
    if int(np.max(m.dof_nanc)) > N_SCRATCH - 2:
        raise ValueError(f"a dof with {int(np.max(m.dof_nanc))} ancestors: the population "
                         f"kernels take at most {N_SCRATCH - 2}")
    z = lambda *shape: np.zeros((*shape, LANES))  # noqa: E731
    zi = lambda n=1: np.zeros(n * LANES, np.int64)  # noqa: E731
    return LaneWork(
        t=np.zeros(N_SLOTS * LANES), ta=np.zeros(4 * LANES), it=zi(2), ji=zi(), pat=zi(), ok=zi(),
        seg_ang=z(nseg), seg_c=z(nseg), seg_s=z(nseg), seg_ox=z(nseg), seg_oy=z(nseg),
        seg_vx=z(nseg), seg_vy=z(nseg), seg_om=z(nseg), seg_ax=z(nseg), seg_ay=z(nseg),
        seg_drx=z(nseg), seg_dry=z(nseg), sub_m=z(nseg), sub_hx=z(nseg), sub_hy=z(nseg),
        sub_i=z(nseg), sub_fx=z(nseg), sub_fy=z(nseg), sub_mo=z(nseg), tw0=z(nq), tw1=z(nq),
        tw2=z(nq), M=z(nq, nq), Lf=z(nq, nq), bias=z(nq), tau=z(nq), tau_mus=z(nq),
        tau_lim=z(nq), qdd=z(nq), lmt=z(nmus), vmt=z(nmus), u=z(nmus), fm=z(nmus),
        lm_new=z(nmus), ex_fl=z(nmus), ex_pe=z(nmus), marm=z(nmus, nq), pw_x=z(npt),
        pw_y=z(npt), pw_dx=z(npt), pw_dy=z(npt), grf_fx=z(2), grf_fy=z(2), grf_cop=z(2))


def lane_state(states: list[State], fall_heights: np.ndarray, nblock: int) -> LaneState:
    """The states in lanes (candidate c in lane c % LANES of block c // LANES; the lanes after
    the last candidate repeat candidate 0)."""
    s0 = states[0]

    def per_lane(field: str, dtype=float) -> np.ndarray:
        a0 = np.asarray(getattr(s0, field))
        out = np.zeros((nblock, *a0.shape, LANES), dtype)
        for lane in range(nblock * LANES):
            s = states[lane] if lane < len(states) else s0
            out[lane // LANES, ..., lane % LANES] = getattr(s, field)
        return out

    shapes = {f: np.shape(getattr(s0, f)) for f in ("q", "qd", "act", "sens", "leg_state")}
    for n, s in enumerate(states):
        for f, shape in shapes.items():
            if np.shape(getattr(s, f)) != shape:
                raise ValueError(f"state {n}: {f} has shape {np.shape(getattr(s, f))}, "
                                 f"state 0's {shape}; a population shares its sizes")
    lanes_all = np.arange(nblock * LANES)
    cand = np.where(lanes_all < len(states), lanes_all, 0).reshape(nblock, LANES)
    fall = np.asarray(fall_heights, float)[cand]
    return LaneState(
        q=per_lane("q"), qd=per_lane("qd"), act=per_lane("act"),
        fiber_len=per_lane("fiber_len"), fiber_vel=per_lane("fiber_vel"),
        leg_state=per_lane("leg_state", np.int64), sens=per_lane("sens"),
        rate=np.zeros((nblock, LANES)), acc=np.zeros((nblock, N_ACC, LANES)),
        com=np.zeros((nblock, 4, LANES)), fall_height=np.ascontiguousarray(fall),
        cand=np.ascontiguousarray(cand, np.int64),
        fin=np.full((nblock, LANES), RUNNING, np.int64))


@lanes(inline="always")
def _step_block(m, pg, c, me, s, w, b, n, h, e_act, e_deact, iterations, body_weight):
    """One step of kneeexo.sim.engine._simulate for the lanes of block b; s.fin[b] says how
    each lane's walk ended in it (RUNNING if it did not)."""
    nq = w.qdd.shape[0]
    q = s.q[b]
    qd = s.qd[b]
    sens = s.sens[b]
    t = w.t
    _kinematics_l(m, q, qd, w)
    _muscle_geometry_l(m, pg, q, qd, w)
    _reflex_l(c, b, m, n, sens, s.leg_state[b], w.u)
    row = uidx(n % sens.shape[0])
    _fibers_l(m, s.act[b], s.fiber_len[b], s.fiber_vel[b], sens, row, q, qd, w, h, e_act,
              e_deact, iterations)
    _joint_torques_l(m, q, qd, w)
    _contact_forces_l(m, w)
    _mass_matrix_bias_l(m, w)
    for j in range(nq):
        for k in range(LANES):
            w.tau[j, k] -= w.bias[j, k]
    _tree_solve_l(m, w)
    # foot positions and leg loads; the gait states change where the solve succeeded
    FT = T_FOOT * LANES
    LD = T_LOAD * LANES
    f0 = uidx(m.leg_foot_seg[0])
    f1 = uidx(m.leg_foot_seg[1])
    for k in range(LANES):
        ca, sa = w.seg_c[0, k], w.seg_s[0, k]
        px = w.seg_ox[0, k] + ca * m.pelvis_ref[0] - sa * m.pelvis_ref[1]
        t[FT + k] = w.seg_ox[f0, k] - px
        t[FT + LANES + k] = w.seg_ox[f1, k] - px
        t[LD + k] = math.sqrt(w.grf_fx[0, k] ** 2 + w.grf_fy[0, k] ** 2) / body_weight
        t[LD + LANES + k] = math.sqrt(w.grf_fx[1, k] ** 2 + w.grf_fy[1, k] ** 2) / body_weight
    _gait_state_l(c, b, w, s.leg_state[b])
    for j in range(nq):
        for k in range(LANES):
            w.ok[k] = w.ok[k] if math.isfinite(w.qdd[j, k]) else 0
    _head_acc_l(m, w)
    _com_l(m, w)
    _accumulate_l(m, me, n, h, s.act[b], s.fiber_len[b], s.fiber_vel[b], w, s.acc[b],
                  s.rate[b])
    C = T_COM * LANES
    com = s.com[b]
    for a in range(4):
        for k in range(LANES):
            com[a, k] = t[C + a * LANES + k] if w.ok[k] != 0 else com[a, k]
    fin = s.fin[b]
    for k in range(LANES):
        ok = w.ok[k] != 0
        fell = ok & (t[C + LANES + k] < s.fall_height[b, k])
        f = RUNNING if ok else END_FAILED
        fin[k] = END_FELL if fell else f
        w.it[k] = 1 if ok & (not fell) else 0  # the lane moves on
    for j in range(nq):
        for k in range(LANES):
            qd[j, k] = qd[j, k] + (h * w.qdd[j, k] if w.it[k] != 0 else -0.0)
        for k in range(LANES):
            q[j, k] = q[j, k] + (h * qd[j, k] if w.it[k] != 0 else -0.0)
    for j in range(nq):
        for k in range(LANES):
            good = math.isfinite(q[j, k]) & (abs(qd[j, k]) < MAX_SPEED)
            fin[k] = END_DIVERGED if (w.it[k] != 0) & (not good) else fin[k]


@lanes
def _copy_lane(s, c, b1, k1, b2, k2):
    """Everything lane (b1, k1) carries from step to step, into lane (b2, k2)."""
    for j in range(s.q.shape[1]):
        s.q[b2, j, k2] = s.q[b1, j, k1]
        s.qd[b2, j, k2] = s.qd[b1, j, k1]
    for i in range(s.act.shape[1]):
        s.act[b2, i, k2] = s.act[b1, i, k1]
        s.fiber_len[b2, i, k2] = s.fiber_len[b1, i, k1]
        s.fiber_vel[b2, i, k2] = s.fiber_vel[b1, i, k1]
    for leg in range(2):
        s.leg_state[b2, leg, k2] = s.leg_state[b1, leg, k1]
    for r in range(s.sens.shape[1]):
        for ch in range(s.sens.shape[2]):
            s.sens[b2, r, ch, k2] = s.sens[b1, r, ch, k1]
    s.rate[b2, k2] = s.rate[b1, k1]
    for a in range(s.acc.shape[1]):
        s.acc[b2, a, k2] = s.acc[b1, a, k1]
    for a in range(4):
        s.com[b2, a, k2] = s.com[b1, a, k1]
    s.fall_height[b2, k2] = s.fall_height[b1, k1]
    s.cand[b2, k2] = s.cand[b1, k1]
    s.fin[b2, k2] = s.fin[b1, k1]
    for t in range(c.law_gain.shape[1]):
        c.law_gain[b2, t, k2] = c.law_gain[b1, t, k1]
        c.law_offset[b2, t, k2] = c.law_offset[b1, t, k1]
        c.law_gain2[b2, t, k2] = c.law_gain2[b1, t, k1]
    for i in range(c.state_const.shape[1]):
        for st in range(c.state_const.shape[2]):
            c.state_const[b2, i, st, k2] = c.state_const[b1, i, st, k1]
    for t in range(c.thresholds.shape[1]):
        c.thresholds[b2, t, k2] = c.thresholds[b1, t, k1]


@lanes(inline="always")
def _move_rows(a, b, k, x, into_lane):
    """Rows of lane (b, k) of a (nblock, n, LANES) and x (n,): x into the lane or back."""
    for i in range(x.shape[0]):
        if into_lane:
            a[b, i, k] = x[i]
        else:
            x[i] = a[b, i, k]


@lanes(inline="always")
def _move_table(a, b, k, x, into_lane):
    """_move_rows of a (nblock, n, m, LANES) and x (n, m)."""
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            if into_lane:
                a[b, i, j, k] = x[i, j]
            else:
                x[i, j] = a[b, i, j, k]


@lanes
def _move_walk(s, c, b, k, sw, into_lane):
    """Everything a walk carries from step to step, from the scalar walk sw into lane (b, k)
    (into_lane) or from the lane into sw; the walk left is free."""
    st = sw.state
    _move_rows(s.q, b, k, st.q, into_lane)
    _move_rows(s.qd, b, k, st.qd, into_lane)
    _move_rows(s.act, b, k, st.act, into_lane)
    _move_rows(s.fiber_len, b, k, st.fiber_len, into_lane)
    _move_rows(s.fiber_vel, b, k, st.fiber_vel, into_lane)
    _move_rows(s.leg_state, b, k, st.leg_state, into_lane)
    _move_table(s.sens, b, k, st.sens, into_lane)
    _move_rows(s.acc, b, k, sw.acc, into_lane)
    _move_rows(s.com, b, k, sw.work.com, into_lane)
    _move_rows(c.law_gain, b, k, sw.ctrl.law_gain, into_lane)
    _move_rows(c.law_offset, b, k, sw.ctrl.law_offset, into_lane)
    _move_rows(c.law_gain2, b, k, sw.ctrl.law_gain2, into_lane)
    _move_table(c.state_const, b, k, sw.ctrl.state_const, into_lane)
    _move_rows(c.thresholds, b, k, sw.ctrl.thresholds, into_lane)
    if into_lane:
        s.rate[b, k] = sw.work.rate[0]
        s.fall_height[b, k] = sw.fall_height[0]
        s.cand[b, k] = sw.cand[0]
        s.fin[b, k] = RUNNING
        sw.cand[0] = -1
    else:
        sw.work.rate[0] = s.rate[b, k]
        sw.fall_height[0] = s.fall_height[b, k]
        sw.cand[0] = s.cand[b, k]


@lanes
def _balance(s, c, sw, live, n, max_scalar, counts):
    """Move a walk between the lanes (live, packed at the front, n steps done) and the
    scalar walk sw so that every block stepped is full unless the rest after the full blocks
    is more than max_scalar (0 or 1) walks: a rest of one walk walks in the scalar engine.
    The scalar walk has to be at step n to move into a lane: if it is not, nothing moves and
    the result says so (the caller steps it on, _catch_up). The idle lanes of the last block
    repeat lane 0 (benign numbers). Counts the walks moved into lanes and out of them in
    counts[2] and counts[3]. Returns (live, whether the scalar walk must catch up first)."""
    busy = sw.cand[0] >= 0
    rest = (live + (1 if busy else 0)) % LANES
    if busy and rest != 1:  # the scalar walk into the lane after the last live one
        if sw.step[0] != n:
            return live, True
        _move_walk(s, c, live // LANES, live % LANES, sw, True)
        counts[2] += 1
        live += 1
    elif not busy and rest == 1 and max_scalar > 0:  # the last live lane into it
        live -= 1
        _move_walk(s, c, live // LANES, live % LANES, sw, False)
        sw.step[0] = n
        counts[3] += 1
    for lane in range(live, ((live + LANES - 1) // LANES) * LANES):
        _copy_lane(s, c, 0, 0, lane // LANES, lane % LANES)
    return live, False


@lanes
def _write_out(s, out, b, k, status, steps):
    """The result of the candidate in lane (b, k)."""
    ci = uidx(s.cand[b, k])
    out.status[ci] = status
    out.steps[ci] = steps
    for a in range(s.acc.shape[1]):
        out.acc[ci, a] = s.acc[b, a, k]
    for a in range(4):
        out.com[ci, a] = s.com[b, a, k]
    for j in range(s.q.shape[1]):
        out.q[ci, j] = s.q[b, j, k]
        out.qd[ci, j] = s.qd[b, j, k]
    for i in range(s.act.shape[1]):
        out.act[ci, i] = s.act[b, i, k]
        out.fiber_len[ci, i] = s.fiber_len[b, i, k]
        out.fiber_vel[ci, i] = s.fiber_vel[b, i, k]
    for leg in range(2):
        out.leg_state[ci, leg] = s.leg_state[b, leg, k]
    for r in range(s.sens.shape[1]):
        for ch in range(s.sens.shape[2]):
            out.sens[ci, r, ch] = s.sens[b, r, ch, k]


@lanes
def _simulate_population(m, pg, c, me, s, w, out, nsteps, h, iterations, sw, max_scalar,
                         counts, at):
    """Run the walks in the lanes of s from step at[0] with at[1] live lanes (packed at the
    front) for up to nsteps steps; results into out. A rest of one walk after the last full
    block (max_scalar 1; 0: none) walks in the scalar walk sw instead (_balance). Returns
    True when it stopped for the scalar walk to catch up to step at[0] before it moves into
    a lane (at holds where to go on from; the caller steps sw and calls again), False when
    the lanes are done. counts (4,): the lane steps taken (block steps x LANES, the work
    done), the scalar steps, the walks moved into lanes and out of them."""
    e_act = exp(-h / m.tau_act)
    e_deact = exp(-h / m.tau_deact)
    mass = 0.0
    for k in range(m.seg_mass.shape[0]):
        mass += m.seg_mass[k]
    body_weight = mass * m.gravity
    n = at[0]
    live, wait = _balance(s, c, sw, at[1], n, max_scalar, counts)
    while not wait and n < nsteps and live > 0:
        nb = (live + LANES - 1) // LANES
        for b in range(nb):
            _step_block(m, pg, c, me, s, w, b, n, h, e_act, e_deact, iterations, body_weight)
        counts[0] += nb * LANES
        ended = 0
        for lane in range(live):
            b, k = lane // LANES, lane % LANES
            f = s.fin[b, k]
            if f != RUNNING:
                ended += 1
                _write_out(s, out, b, k, FELL if f == END_FELL else DIVERGED,
                           n + 1 if f == END_DIVERGED else n)
        n += 1
        if ended:
            # pack the lanes still walking to the front, in order; then rebalance
            kept = 0
            for lane in range(live):
                b, k = lane // LANES, lane % LANES
                if s.fin[b, k] == RUNNING:
                    if kept != lane:
                        _copy_lane(s, c, b, k, kept // LANES, kept % LANES)
                    kept += 1
            live, wait = _balance(s, c, sw, kept, n, max_scalar, counts)
    at[0] = n
    at[1] = live
    if wait:
        return True
    for lane in range(live):
        _write_out(s, out, lane // LANES, lane % LANES, COMPLETED, n)
    return False


def _catch_up(model: Model, me: MeasureArrays, sw: ScalarWalk, out: PopulationOutput, n: int,
              h: float, iterations: int, counts: np.ndarray, nsteps: int) -> None:
    """Step the scalar walk sw on to step n in the scalar engine (kneeexo.sim.engine._simulate,
    from Python: a call from the compiled loop would compile the scalar engine into it
    again); a walk that ends on the way, or reaches n = nsteps (the duration), is written out
    and sw freed. Its steps are counted in counts[1]."""
    first = int(sw.step[0])
    status, steps, _ = _simulate(model.arrays, sw.ctrl, me, sw.state, sw.work,
                                 make_recording(0, model.nq, model.nmus), sw.acc, first, n, h,
                                 0, float(sw.fall_height[0]), iterations, no_device(model),
                                 sw.device_state)
    counts[1] += int(steps) - first
    sw.step[0] = n
    if status != COMPLETED or n == nsteps:
        i = int(sw.cand[0])
        st = sw.state
        out.status[i], out.steps[i] = status, steps
        out.acc[i], out.com[i] = sw.acc, sw.work.com
        out.q[i], out.qd[i], out.act[i] = st.q, st.qd, st.act
        out.fiber_len[i], out.fiber_vel[i] = st.fiber_len, st.fiber_vel
        out.leg_state[i], out.sens[i] = st.leg_state, st.sens
        sw.cand[0] = -1


def simulate_population(model: Model, controllers: list[ControllerArrays],
                        states: list[State], duration_s: float = 10.0,
                        step_hz: int = DEFAULT_STEP_HZ, fall_height_fraction: float = 0.85,
                        fiber_iterations: int = 1, measures: MeasureArrays | None = None,
                        scalar_rest: bool = True,
                        counts: dict[str, int] | None = None) -> list[SimResult]:
    """kneeexo.sim.run.simulate (record_hz 0) of every (controller, state) pair, stepped
    together; the states passed in are not modified. Results in input order, each with an
    empty recording.

    scalar_rest: a rest of one live candidate after the last full block walks in the scalar
    engine, and moves back into a lane when one is free (a block step costs about as much
    as LANES / 2 scalar steps); False: every candidate in lanes. The numbers are the same
    either way.
    counts: if given, filled with the work done: lane_steps (block steps x LANES),
    scalar_steps, and the walks moved into lanes (moved_in) and out of them (moved_out)."""
    if len(controllers) != len(states) or not states:
        raise ValueError(f"simulate_population: {len(controllers)} controllers and "
                         f"{len(states)} states; give one controller per state, at least one")
    check_population(controllers)
    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise ValueError(f"duration_s must be positive, got {duration_s!r}")
    if step_hz < 1:
        raise ValueError(f"step_hz must be >= 1, got {step_hz!r}")
    m = model.arrays
    h = 1.0 / step_hz
    nsteps = int(round(duration_s * step_hz))
    ncand = len(states)
    nblock = (ncand + LANES - 1) // LANES
    com0 = [_com_of(model, s) for s in states]
    falls = np.array([fall_height_fraction * c[1] if fall_height_fraction > 0 else -math.inf
                      for c in com0])
    s = lane_state(states, falls, nblock)
    c = lane_controller(controllers, nblock)
    me = make_measures(model, step_hz=step_hz) if measures is None else measures
    nbuf, nchan = states[0].sens.shape
    out = PopulationOutput(
        status=np.zeros(ncand, np.int64), steps=np.zeros(ncand, np.int64),
        acc=np.zeros((ncand, N_ACC)), com=np.zeros((ncand, 4)), q=np.zeros((ncand, model.nq)),
        qd=np.zeros((ncand, model.nq)), act=np.zeros((ncand, model.nmus)),
        fiber_len=np.zeros((ncand, model.nmus)), fiber_vel=np.zeros((ncand, model.nmus)),
        leg_state=np.zeros((ncand, 2), np.int64), sens=np.zeros((ncand, nbuf, nchan)))
    work = np.zeros(4, np.int64)
    sw = make_scalar_walk(model, controllers[0], states[0])
    at = np.array([0, ncand], np.int64)
    args = (m, path_program(m), c, me, s, make_lane_work(m, model.nq), out, nsteps, h,
            fiber_iterations, sw, 1 if scalar_rest else 0, work, at)
    while _simulate_population(*args):
        _catch_up(model, me, sw, out, int(at[0]), h, fiber_iterations, work, nsteps)
    if sw.cand[0] >= 0:
        _catch_up(model, me, sw, out, nsteps, h, fiber_iterations, work, nsteps)
    if counts is not None:
        counts.update(zip(("lane_steps", "scalar_steps", "moved_in", "moved_out"),
                          map(int, work), strict=True))
    empty = make_recording(0, model.nq, model.nmus)
    results = []
    for i, st in enumerate(states):
        final = State(q=out.q[i].copy(), qd=out.qd[i].copy(), act=out.act[i].copy(),
                      fiber_len=out.fiber_len[i].copy(), fiber_vel=out.fiber_vel[i].copy(),
                      leg_state=out.leg_state[i].copy(), sens=out.sens[i].copy(),
                      cursor=np.asarray(st.cursor).copy())
        results.append(SimResult(recording=empty, measures=out.acc[i].copy(), com_start=com0[i],
                                 com_end=out.com[i].copy(), status=int(out.status[i]),
                                 steps=int(out.steps[i]), step_hz=step_hz,
                                 duration_s=duration_s, final_state=final))
    return results
