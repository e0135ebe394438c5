"""Multibody terms against MuJoCo (pin knee) and against finite differences (moving knee)."""

from __future__ import annotations

import mujoco  # a declared test dependency: a broken install fails, it is not skipped
import numpy as np

from kneeexo.control.arrays import constant
from kneeexo.model.mjcf import model_to_mjcf
from kneeexo.model.skeleton import (
    forward_kinematics,
    mass_matrix_bias,
    point_jacobian,
)
from kneeexo.sim.run import initial_state, simulate
from tests.conftest import passive_free_model


def _mj(model, **kw):
    mj = mujoco.MjModel.from_xml_string(model_to_mjcf(model, **kw))
    return mj, mujoco.MjData(mj)


def _random_states(n, seed=3):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = rng.uniform(-1.2, 1.2, 9)
        q[:2] = rng.uniform(-1.0, 1.0, 2)
        yield q, rng.uniform(-4.0, 4.0, 9)


def _world_point(model, q, seg, local):
    s = forward_kinematics(model.arrays, q)
    c, sn = s.seg_cs[seg]
    return s.seg_org[seg] + np.array([c * local[0] - sn * local[1], sn * local[0] + c * local[1]])


def test_mass_matrix_bias_and_foot_jacobians_equal_mujoco(model):
    # MuJoCo has no coupled joint translation, so compare the pin-knee variant.
    pin = model.with_fixed_joint_centres()
    mj, d = _mj(pin, contact=False)
    m = pin.arrays
    for q, qd in _random_states(20):
        d.qpos[:] = q
        d.qvel[:] = qd
        mujoco.mj_forward(mj, d)
        M_ref = np.zeros((9, 9))
        mujoco.mj_fullM(mj, d, M_ref)
        M, b = mass_matrix_bias(m, q, qd)
        # relative to the largest entry: 1e-9 is far above round-off (1e-16) and far below any
        # modelling difference (a 1 g mass error would show as 1e-5)
        assert np.abs(M - M_ref).max() <= 1e-9 * np.abs(M_ref).max()
        assert np.abs(b - d.qfrc_bias).max() <= 1e-9 * np.abs(d.qfrc_bias).max()
        for k in range(m.sph_seg.shape[0]):
            seg = int(m.sph_seg[k])
            p = _world_point(pin, q, seg, m.sph_pos[k])
            jp, jr = np.zeros((3, 9)), np.zeros((3, 9))
            mujoco.mj_jac(mj, d, jp, jr, np.array([p[0], p[1], 0.0]), seg + 1)
            J = point_jacobian(m, q, seg, m.sph_pos[k])
            assert np.abs(J - jp[:2]).max() <= 1e-9 * np.abs(jp[:2]).max()


def test_passive_trajectory_equals_mujoco(model):
    """Unactuated flight (high above the ground) with the same semi-implicit Euler step."""
    pin = passive_free_model(model.with_fixed_joint_centres())
    h = 1.0 / 2400
    mj, d = _mj(pin, timestep=h, contact=False)
    q0 = np.array([0.0, 10.0, 0.2, 0.5, -0.8, 0.1, -0.3, -0.2, -0.1])
    qd0 = np.array([1.0, 0.5, -0.5, 2.0, -3.0, 1.0, -1.0, 2.0, 0.5])
    c = constant(pin.nmus, 0.0)
    s = initial_state(pin, c, q=q0, qd=qd0)
    res = simulate(pin, c, duration_s=0.3, step_hz=2400, record_hz=2400,
                   fall_height_fraction=0.0, state=s)
    d.qpos[:] = q0
    d.qvel[:] = qd0
    worst = 0.0
    for k in range(res.recording.time.shape[0]):
        worst = max(worst, np.abs(res.recording.q[k] - d.qpos).max())
        mujoco.mj_step(mj, d)
    # 720 steps of a chaotic multi-pendulum from identical states: round-off grows, 1e-8 rad
    # bounds it with margin while any dynamics error (1e-6 in M) would exceed it
    assert worst < 1e-8


def test_moving_knee_jacobian_and_bias_match_finite_differences(model):
    m = model.arrays
    rng = np.random.default_rng(5)
    eps = 1e-6
    for _ in range(10):
        q = rng.uniform(-1.0, 1.0, 9)
        qd = rng.uniform(-3.0, 3.0, 9)
        for k in range(m.sph_seg.shape[0]):
            seg = int(m.sph_seg[k])
            J = point_jacobian(m, q, seg, m.sph_pos[k])
            Jfd = np.zeros((2, 9))
            for j in range(9):
                dq = np.zeros(9)
                dq[j] = eps
                Jfd[:, j] = (_world_point(model, q + dq, seg, m.sph_pos[k])
                             - _world_point(model, q - dq, seg, m.sph_pos[k])) / (2 * eps)
            assert np.abs(J - Jfd).max() < 1e-8
        # bias = Coriolis + gravity: compare with the Lagrangian d/dt(dT/dqd) - dT/dq + dV/dq
        # evaluated by finite differences along q(t) = q + qd t at qdd = 0
        M, b = mass_matrix_bias(m, q, qd)
        assert np.allclose(M, M.T, atol=1e-14)
        assert np.linalg.eigvalsh(M).min() > 0
        dt = 1e-5
        Mp, _ = mass_matrix_bias(m, q + qd * dt, qd)
        Mm, _ = mass_matrix_bias(m, q - qd * dt, qd)
        Mdot_qd = (Mp - Mm) @ qd / (2 * dt)
        dTdq = np.zeros(9)
        dVdq = np.zeros(9)
        for j in range(9):
            dq = np.zeros(9)
            dq[j] = eps
            Mj_p, _ = mass_matrix_bias(m, q + dq, qd)
            Mj_m, _ = mass_matrix_bias(m, q - dq, qd)
            dTdq[j] = 0.5 * qd @ (Mj_p - Mj_m) @ qd / (2 * eps)
            dVdq[j] = (_potential(model, q + dq) - _potential(model, q - dq)) / (2 * eps)
        b_lagrange = Mdot_qd - dTdq + dVdq
        assert np.abs(b - b_lagrange).max() < 1e-5 * (1 + np.abs(b).max())


def _potential(model, q):
    m = model.arrays
    s = forward_kinematics(m, q)
    V = 0.0
    for seg in range(m.seg_parent.shape[0]):
        c, sn = s.seg_cs[seg]
        y = s.seg_org[seg, 1] + sn * m.seg_com[seg, 0] + c * m.seg_com[seg, 1]
        V += m.seg_mass[seg] * m.gravity * y
    return V
