"""Foot-ground contact: a passive drop settles at body weight."""

from __future__ import annotations

import numpy as np
import pytest

from kneeexo.control.arrays import constant
from kneeexo.sim.run import initial_state, simulate

ANKLE = 0.1  # rad of dorsiflexion: leans the rigid body forward over the feet


def _statue(model):
    """Passive model whose joint-limit springs hold a standing pose (hip, knee 0, ankle 0.1)."""
    m = model.arrays
    stiff = model.with_muscle_changes({})
    n = m.lim_dof.shape[0]
    pose = np.array([ANKLE if model.coordinate_names[j].startswith("ankle") else 0.0
                     for j in m.lim_dof])
    stiff.arrays = m._replace(lim_lower=pose, lim_upper=pose.copy(),
                              lim_stiffness=np.full(n, 3000.0), lim_damping=np.full(n, 30.0),
                              lim_transition=np.full(n, 1e-4))
    return stiff


def test_passive_drop_settles_with_grf_equal_to_body_weight(model):
    statue = _statue(model)
    ctrl = constant(model.nmus, 0.0)
    q0 = np.zeros(model.nq)
    q0[1] = 0.98  # feet about 3 cm above the ground
    q0[2] = -ANKLE  # feet level
    q0[[5, 8]] = ANKLE
    s = initial_state(statue, ctrl, q=q0, qd=np.zeros(model.nq), activation=0.01)
    res = simulate(statue, ctrl, duration_s=4.0, record_hz=200, fall_height_fraction=0.0,
                   state=s)
    assert res.status == 0
    r = res.recording
    late = r.time >= 3.0
    fy = r.grf[late, :, 1].sum(axis=1)
    weight = model.total_mass * model.arrays.gravity
    assert fy.mean() == pytest.approx(weight, rel=0.01)
    # settling: the body rocks on its compliant feet (about 1 Hz, damped only by contact
    # dissipation and friction creep); the rocking decays and both feet carry load
    early = (r.time >= 0.5) & (r.time < 1.5)
    assert np.abs(r.qd[late, 1]).max() < 0.5 * np.abs(r.qd[early, 1]).max()
    assert (r.grf[late, 0, 1] > 0.2 * weight).all() and (r.grf[late, 1, 1] > 0.2 * weight).all()
