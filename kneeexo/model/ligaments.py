"""Passive joint-limit ("ligament") torques, OpenSim CoordinateLimitForce (compiled kernel).

Beyond each limit the stiffness rises from 0 to K over the transition width with Simbody's
quintic step s(t) = t^3 (10 - 15 t + 6 t^2); the torque is -K s (q - q_upper) above the upper
limit and K s (q_lower - q) below the lower one, plus damping -D (s_upper + s_lower) q'.
"""

from __future__ import annotations

from kneeexo.jit import kernel, uidx


@kernel(inline="always")
def _smooth_step(t):
    if t <= 0.0:
        return 0.0
    if t >= 1.0:
        return 1.0
    return t * t * t * (10.0 + t * (6.0 * t - 15.0))


@kernel(inline="always")
def _limit_torques(m, q, qd, tau):
    """Write the limit torque of every coordinate into tau (nq,), zero elsewhere."""
    for j in range(tau.shape[0]):
        tau[j] = 0.0
    for k in range(m.lim_dof.shape[0]):
        j = uidx(m.lim_dof[k])
        x = q[j]
        tr = m.lim_transition[k]
        s_up = _smooth_step((x - m.lim_upper[k]) / tr)
        s_lo = _smooth_step((m.lim_lower[k] - x) / tr)
        K = m.lim_stiffness[k]
        tau[j] += (-K * s_up * (x - m.lim_upper[k]) + K * s_lo * (m.lim_lower[k] - x)
                   - m.lim_damping[k] * (s_up + s_lo) * qd[j])
