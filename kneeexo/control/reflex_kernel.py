"""Reflex gait-state controller and open-loop excitations inside the compiled loop.

Gait state machine per leg (SCONE GaitStateController semantics; Ong et al. 2019 names):
  LP -> ES  when the leg's load (|contact force| / body weight) exceeds the stance threshold;
  ES -> PS  when the other leg is loaded and this foot is behind it (double support), else
  ES -> MS  when the foot is behind the pelvis by more than the late-stance threshold;
  MS -> PS  when the other leg is loaded and this foot is behind it (its heel strike);
  PS -> S   when the load falls to the swing threshold or below;
  S  -> ES  when loaded and ahead of the other foot, S -> LP when unloaded and the foot is
            ahead of the pelvis by more than the landing threshold.
Foot position = ankle (talus origin) x - pelvis reference x; position thresholds are in leg
lengths. States change once per step, after the step's forces are known. The first check
(unknown state) uses the same flags: a loaded leg behind the loaded other one starts in PS,
else MS if behind the late-stance threshold, else ES; an unloaded one LP or S by the landing
threshold (SCONE GaitStateController::UpdateLegStates).

Reflex laws, on sensor values delayed by the law's delay d (in steps; a value logged at step
n - d is read at step n, and d = 0 reads the previous step):
  constant u = C0;  force u = KF (F/Fmax - F0);  length u = KL (lM/lopt - L0);
  velocity u = KV (vM/(vmax lopt) - V0);  PD on pelvis tilt u = KP (P0 - tilt) - KV tilt';
force, length and velocity terms marked positive are max(0, .). A muscle's excitation is the
sum of the laws active in its leg's state, clipped to [u_min, u_max]; no law acts while a
leg's state is still unknown (-1, before its first transition check). The constant laws come
summed per state (state_const), the feedback laws listed per leg and state (state_law; see
arrays.law_tables).
"""

from __future__ import annotations

from kneeexo.jit import kernel, uidx


@kernel(inline="always")
def _open_loop(c, t, u, cursor):
    """Linear interpolation of the open-loop table at time t; cursor (1,) caches the interval."""
    nt = c.ol_time.shape[0]
    k = cursor[0]
    while k + 1 < nt and c.ol_time[k + 1] <= t:
        k += 1
    cursor[0] = k
    nmus = u.shape[0]
    if k + 1 >= nt or t <= c.ol_time[0]:
        row = 0 if t <= c.ol_time[0] else nt - 1
        for i in range(nmus):
            u[i] = c.ol_u[row, i]
    else:
        w = (t - c.ol_time[k]) / (c.ol_time[k + 1] - c.ol_time[k])
        for i in range(nmus):
            u[i] = (1.0 - w) * c.ol_u[k, i] + w * c.ol_u[k + 1, i]
    for i in range(nmus):
        u[i] = min(max(u[i], c.u_min), c.u_max)


@kernel
def _reflex(c, m, step, sens, leg_state, u):
    """Excitations u (nmus,) from the delayed sensors sens (nbuf, nchan) and the leg states."""
    nmus = u.shape[0]
    for i in range(nmus):
        st = leg_state[uidx(m.mus_leg[i])]
        u[i] = c.state_const[i, uidx(st)] if st >= 0 else 0.0  # no law acts in an unknown state
    tilt_ch = 3 * nmus
    newest = (step - 1) % sens.shape[0]  # the last logged row; rows are written in step order
    for leg in range(2):
        st = leg_state[leg]
        if st < 0:
            continue
        _feedback(c, step, sens, u, nmus, newest, tilt_ch, c.state_law_adr[leg, uidx(st)],
                  c.state_law_adr[leg, uidx(st + 1)])
    for i in range(nmus):
        u[i] = min(max(u[i], c.u_min), c.u_max)


@kernel(inline="always")
def _feedback(c, step, sens, u, nmus, newest, tilt_ch, first, last):
    """Add the feedback laws state_law[first:last] to u."""
    nbuf = sens.shape[0]
    for t in range(first, last):
        k = uidx(c.state_law[uidx(t)])
        i = uidx(c.law_target[k])
        d = c.law_delay[k]
        if d < 1:
            d = 1
        if d > step:  # before the first d steps: the initial sensor state (row 0)
            row = 0
        else:
            row = newest - (d - 1)  # step - d, without a modulo per law
            if row < 0:
                row += nbuf
        kind = c.law_kind[k]
        src = c.law_source[k]
        if kind == 4:
            v = (c.law_gain[k] * (c.law_offset[k] - sens[uidx(row), tilt_ch])
                 - c.law_gain2[k] * sens[uidx(row), tilt_ch + 1])
        else:
            v = c.law_gain[k] * (sens[uidx(row), uidx((kind - 1) * nmus + src)]
                                 - c.law_offset[k])
            if c.law_positive[k] == 1 and v < 0.0:
                v = 0.0
        u[i] += v


@kernel(inline="always")
def _gait_state_update(c, load, foot_x, leg_state):
    """One transition check per leg; load (2,) in body weights, foot_x (2,) in metres."""
    stance_thr = c.thresholds[0]
    swing_thr = c.thresholds[1]
    landing = c.thresholds[2] * c.leg_length
    late = c.thresholds[3] * c.leg_length
    new0 = leg_state[0]
    new1 = leg_state[1]
    for leg in range(2):
        o = 1 - leg
        st = leg_state[leg]
        loaded = load[leg] > stance_thr
        other_loaded = load[o] > stance_thr
        behind = foot_x[leg] < foot_x[o]
        new = st
        if st < 0:  # unknown: derive from the flags
            if loaded:
                if other_loaded and behind:
                    new = 2
                elif foot_x[leg] < late:
                    new = 1
                else:
                    new = 0
            else:
                new = 4 if foot_x[leg] > landing else 3
        elif st == 0:
            if other_loaded and behind:
                new = 2
            elif foot_x[leg] < late:
                new = 1
        elif st == 1:
            if other_loaded and behind:
                new = 2
        elif st == 2:
            if load[leg] <= swing_thr:
                new = 3
        elif st == 3:
            if loaded and not behind:
                new = 0
            elif not loaded and foot_x[leg] > landing:
                new = 4
        elif st == 4 and loaded:
            new = 0
        if leg == 0:
            new0 = new
        else:
            new1 = new
    leg_state[0] = new0
    leg_state[1] = new1
