"""Energy of a frictionless, contact-free, unactuated swing (full model, moving knee)."""

from __future__ import annotations

import numpy as np

from kneeexo.control.arrays import constant
from kneeexo.model.skeleton import forward_kinematics, mass_matrix_bias
from kneeexo.sim.run import initial_state, simulate
from tests.conftest import passive_free_model

Q0 = np.array([0.0, 20.0, 0.3, 0.6, -0.9, 0.2, -0.4, -0.3, -0.2])
QD0 = np.array([0.0, 0.0, -1.0, 3.0, -4.0, 2.0, -2.0, 3.0, 1.0])


def _energy(model, q, qd):
    m = model.arrays
    M, _ = mass_matrix_bias(m, q, qd)
    s = forward_kinematics(m, q)
    V = 0.0
    for seg in range(m.seg_parent.shape[0]):
        c, sn = s.seg_cs[seg]
        V += m.seg_mass[seg] * m.gravity * (s.seg_org[seg, 1] + sn * m.seg_com[seg, 0]
                                             + c * m.seg_com[seg, 1])
    return 0.5 * qd @ M @ qd + V


def _max_drift(model, step_hz):
    free = passive_free_model(model)
    c = constant(free.nmus, 0.0)
    s = initial_state(free, c, q=Q0, qd=QD0)
    res = simulate(free, c, duration_s=1.0, step_hz=step_hz, record_hz=100,
                   fall_height_fraction=0.0, state=s)
    assert res.status == 0
    r = res.recording
    E = np.array([_energy(free, r.q[k], r.qd[k]) for k in range(r.time.shape[0])])
    T0 = 0.5 * QD0 @ mass_matrix_bias(free.arrays, Q0, QD0)[0] @ QD0
    return np.abs(E - E[0]).max() / T0


def test_energy_drift_is_small_and_first_order(model):
    d1 = _max_drift(model, 2400)
    d2 = _max_drift(model, 4800)
    # Semi-implicit Euler is symplectic and first order: the energy error stays bounded and
    # halves with h. The swing is vigorous (joint speeds up to 4 rad/s, the light foot spins
    # fastest), so at h = 1/2400 s the bounded error is about 11 % of the initial kinetic
    # energy; a wrong Coriolis or moving-knee term would add a drift that does not halve.
    assert d1 < 0.15
    assert 1.8 < d1 / d2 < 2.2, (d1, d2)
