"""The exoskeleton worn inside the walking simulation (kneeexo.sim.device).

Torque laws against closed forms and against the offline impedance law (kneeexo.exo), the
causal gait phase (no look-ahead), the device's energy bookkeeping, its mass model, and that
a device that does nothing reproduces the unassisted walker bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from kneeexo.exo.impedance import impedance_torque
from kneeexo.exo.types import ExoParams
from kneeexo.optim.objective import evaluate_population, run_gait
from kneeexo.sim.device import (
    PAPER_EQ20,
    PD,
    PD_FF,
    TRANSPARENT,
    WornDevice,
    _device_torque,
    _strike_update,
    device_state,
    make_device,
    reference_table,
    with_device_mass,
)

ROOT = Path(__file__).resolve().parents[1]
PARAMS = ROOT / "config" / "params" / "normal_self.par"
STEP_HZ = 2400


def _reference(npts: int = 101) -> np.ndarray:
    """A smooth periodic hip and knee reference (rad) over phase 0..1."""
    p = np.linspace(0.0, 1.0, npts)
    hip = 0.3 * np.cos(2 * np.pi * p)
    knee = -0.6 + 0.5 * np.cos(2 * np.pi * p + 0.4)
    return np.stack([reference_table(hip), reference_table(knee)])


FF = np.array([0.396, 0.30, 1.0, 0.0, 0.0, 0.10, 0.4, 0.0, 9.80665])


def _device(model, kind, K=(0.0, 300.0), B=(0.0, 7.0), limit=(1e6, 1e6), bandwidth=1e9,
            on=((False, True), (False, True)), ff=FF, ref=None):
    return make_device(model, kind, K, B, limit, bandwidth, STEP_HZ,
                       _reference() if ref is None else ref, 1.1, np.array(on), ff=ff)


def _one_step(model, dv, q, qd, t, last=(0.0, 0.0), stride=(1.0, 1.0)):
    """The command of one step: the low-pass starts at 0, so after the step it holds
    alpha x command (the torque acting in this step is the previous output, 0)."""
    ds = device_state()
    ds.last_strike[:] = last
    ds.stride[:] = stride
    tau = np.zeros(model.nq)
    _device_torque(dv, ds, q, qd, t, tau, np.zeros(7))
    assert np.all(tau == 0.0)
    return ds.torque / dv.alpha, ds


def _state(model, seed=3):
    rng = np.random.default_rng(seed)
    q = model.initial_positions + rng.normal(0.0, 0.2, model.nq)
    qd = rng.normal(0.0, 2.0, model.nq)
    return q, qd


def _interp(table, x):
    p = np.linspace(0.0, 1.0, table.shape[-1])
    return [np.interp(x, p, table[j]) for j in range(3)]


def test_pd_law_is_the_closed_form_impedance(model):
    q, qd = _state(model)
    dv = _device(model, PD, K=(40.0, 300.0), B=(2.0, 7.0), on=((True, True), (True, True)))
    t, stride = 0.37, 1.1
    cmd, ds = _one_step(model, dv, q, qd, t, stride=(stride, stride))
    x = t / stride
    ref = _reference()
    for leg in range(2):
        for j, K, B in ((0, 40.0, 2.0), (1, 300.0, 7.0)):
            qr, dqr, _ = _interp(ref[j], x)
            k = dv.dof[leg, j]
            expected = K * (qr - q[k]) + B * (dqr / stride - qd[k])
            assert cmd[leg, j] == pytest.approx(expected, rel=1e-12, abs=1e-9)
        assert ds.phase[leg] == pytest.approx(x, rel=1e-15)


def test_model_based_laws_are_the_offline_laws(model):
    """PD+ (pd_ff) is kneeexo.exo.impedance's law with feed-forward, and eq. 20 its form
    C qd + g + B Edot + K E, both on the two-link model of the device's own segments."""
    q, qd = _state(model, seed=5)
    exo = ExoParams(thigh_length_m=FF[0], thigh_com_m=FF[1], thigh_mass_kg=FF[2],
                    thigh_inertia_kgm2=0.0, shank_length_m=0.43, shank_com_m=FF[5],
                    shank_mass_kg=FF[6], shank_inertia_kgm2=0.0, gravity_m_per_s2=FF[8])
    on = ((True, True), (True, True))
    t, stride = 0.52, 1.1
    x = t / stride
    ref = _reference()
    tilt = model.coordinate_names.index("pelvis_tilt")
    for kind in (PD_FF, PAPER_EQ20):
        dv = _device(model, kind, K=(40.0, 300.0), B=(2.0, 7.0), on=on)
        cmd, _ = _one_step(model, dv, q, qd, t, stride=(stride, stride))
        for leg in range(2):
            hip, knee = dv.dof[leg]
            h = [_interp(ref[0], x)[i] for i in range(3)]
            k = [_interp(ref[1], x)[i] for i in range(3)]
            # two-link coordinates: absolute thigh angle, knee flexion
            q2l = np.array([q[tilt] + q[hip], -q[knee]])
            qd2l = np.array([qd[tilt] + qd[hip], -qd[knee]])
            q_d = np.array([q[tilt] + h[0], -k[0]])
            qd_d = np.array([qd[tilt] + h[1] / stride, -k[1] / stride])
            qdd_d = np.array([h[2] / stride**2, -k[2] / stride**2])
            if kind == PD_FF:
                tau = impedance_torque(exo, q2l, qd2l, q_d, qd_d, qdd_d, [2.0, 7.0],
                                       [40.0, 300.0], feedforward=True)
            else:
                from kneeexo.exo.dynamics import coriolis_matrix, gravity_vector

                tau = (coriolis_matrix(exo, q2l, qd2l) @ qd2l + gravity_vector(exo, q2l)
                       + np.array([2.0, 7.0]) * (qd_d - qd2l)
                       + np.array([40.0, 300.0]) * (q_d - q2l))
            # hip flexion torque on hip_flexion, knee flexion torque = -force on knee_angle
            assert cmd[leg, 0] == pytest.approx(tau[0], rel=1e-10, abs=1e-9)
            assert cmd[leg, 1] == pytest.approx(-tau[1], rel=1e-10, abs=1e-9)


def test_transparent_commands_nothing_and_limit_and_bandwidth_act(model):
    q, qd = _state(model)
    cmd, _ = _one_step(model, _device(model, TRANSPARENT, ff=FF), q, qd, 0.3)
    assert np.all(cmd == 0.0)
    # saturation: a huge error gives exactly the limit, on the driven joints only
    dv = _device(model, PD, K=(1e5, 1e5), limit=(9.0, 14.0))
    cmd, _ = _one_step(model, dv, q, q * 0 + 1e3, 0.3)
    assert np.allclose(np.abs(cmd[:, 1]), 14.0) and np.all(cmd[:, 0] == 0.0)
    # first-order step response: y_n = L (1 - (1 - alpha)^n), alpha = 1 - exp(-2 pi f h)
    dv = _device(model, PD, K=(0.0, 1e6), B=(0.0, 0.0), limit=(1.0, 14.0), bandwidth=16.0)
    assert dv.alpha == pytest.approx(1 - math.exp(-2 * math.pi * 16.0 / STEP_HZ), rel=1e-15)
    ds = device_state()
    ds.last_strike[:] = 0.0
    tau = np.zeros(model.nq)
    qq = q.copy()
    qq[dv.dof[0, 1]] = -10.0  # far below the reference: +14 N m commanded
    ys = []
    for n in range(200):
        _device_torque(dv, ds, qq, qd, 0.1 + n / STEP_HZ, tau, np.zeros(7))
        ys.append(tau[dv.dof[0, 1]])
    n = np.arange(200)
    assert np.allclose(ys, 14.0 * (1 - (1 - dv.alpha) ** n), rtol=1e-12, atol=1e-12)
    # -3 dB point: after one time constant 1 / (2 pi f) the output is 1 - 1/e of the step
    k = int(round(STEP_HZ / (2 * math.pi * 16.0)))
    assert ys[k] / 14.0 == pytest.approx(1 - math.exp(-k / (STEP_HZ / (2 * math.pi * 16.0))),
                                         rel=1e-9)


def test_phase_has_no_look_ahead(model):
    """Foot-switch inputs identical up to step k and different after: the phase and the
    torque of every step up to k are identical (the device cannot see the future)."""
    rng = np.random.default_rng(11)
    n, k = 8000, 5000
    t = np.arange(n) / STEP_HZ
    bw = 700.0
    # a gait-like vertical load: on for 60 % of each 1.1 s stride, then off
    load_a = np.where((t % 1.1) < 0.66, 1.0, 0.0) * bw
    load_b = load_a.copy()
    load_b[k + 1:] = np.where(((t[k + 1:] + 0.3) % 0.8) < 0.4, 1.0, 0.0) * bw  # another future
    dv = _device(model, PD_FF, K=(40.0, 300.0), B=(2.0, 7.0), bandwidth=16.0,
                 on=((True, True), (True, True)), limit=(14.0, 14.0))
    q, qd = _state(model)
    runs = []
    for load in (load_a, load_b):
        ds = device_state()
        grf = np.zeros((2, 3))
        tau = np.zeros(model.nq)
        out = np.zeros((n, model.nq + 2))
        for i in range(n):
            qi = q + 0.1 * np.sin(3.0 * t[i] + np.arange(model.nq))
            _device_torque(dv, ds, qi, qd, t[i], tau, np.zeros(7))
            out[i, :model.nq] = tau
            out[i, model.nq:] = ds.phase
            grf[:, 1] = load[i] * (1.0 + 0.05 * rng.random())
            _strike_update(dv, ds, grf, bw, t[i])
        runs.append(out)
    a, b = runs
    assert np.array_equal(a[:k + 1], b[:k + 1])
    assert not np.array_equal(a[k + 2:], b[k + 2:])  # the future did change
    # strikes were seen: the phase is defined, and resets at each 1.1 s stride
    phase = a[:, model.nq]
    assert phase[0] == -1.0 and np.any(phase >= 0.0)
    assert phase.max() <= 1.0 and np.any(np.diff(phase) < -0.5)


@pytest.fixture(scope="module")
def task(model):
    from kneeexo.config import load_config
    from kneeexo.optim.run import make_task
    from kneeexo.project import resolve_config_paths

    cfg = resolve_config_paths(load_config(ROOT / "config" / "config.yaml"), [ROOT])
    t = make_task(cfg, "self", PARAMS)
    t.duration_s = 3.0
    return t


def _worn(task, kind, mass=0.0, K=0.0, B=0.0):
    m = task.model
    dv = make_device(m, kind, (K, K), (B, B), (14.0, 14.0), 16.0, STEP_HZ, _reference(), 1.2,
                     np.array([[False, True], [False, True]]),
                     ff=np.array([0.396, 0.3, mass, 0.0, 0.0, 0.1, 0.4 * mass, 0.0, 9.80665]))
    heavy = with_device_mass(m, mass, (0.0, -0.3), 0.0, 0.4 * mass, (0.0, -0.1), 0.0)
    return WornDevice(arrays=dv, model=heavy)


def test_a_device_that_does_nothing_is_the_unassisted_walker_bit_for_bit(task):
    plain = run_gait(task, task.params.value, record_hz=100)
    for kind in (TRANSPARENT, PD, PD_FF, PAPER_EQ20):  # zero gains, zero mass
        worn = replace(task, device=_worn(task, kind))
        res = run_gait(worn, task.params.value, record_hz=100)
        assert res.status == plain.status and res.steps == plain.steps
        for name in plain.recording._fields:
            if name.startswith(("tau_device", "device_")):
                continue
            assert np.array_equal(getattr(res.recording, name),
                                  getattr(plain.recording, name)), (kind, name)
        assert np.array_equal(res.measures, plain.measures)
        assert np.all(res.recording.tau_device == 0.0)


def test_device_work_is_the_integral_of_torque_times_knee_speed(task):
    worn = replace(task, device=_worn(task, PD, mass=1.0, K=300.0, B=5.0))
    res = run_gait(worn, task.params.value, record_hz=STEP_HZ)  # every step recorded
    rec = res.recording
    h = 1.0 / STEP_HZ
    # every step whose measures were added is recorded (a fall ends after recording its step)
    n = rec.time.shape[0]
    assert n in (res.steps, res.steps + 1)
    for leg, side in enumerate("rl"):
        k = task.model.coordinate_names.index(f"knee_angle_{side}")
        power = rec.tau_device[:n, k] * rec.qd[:n, k]
        work, positive, sq = res.device.acc[leg, 1]
        scale = np.sum(np.abs(power)) * h
        assert scale > 1.0  # the device did work (not a vacuous check)
        assert work == pytest.approx(np.sum(power) * h, rel=0, abs=1e-12 * scale)
        assert positive == pytest.approx(np.sum(np.maximum(power, 0)) * h, abs=1e-12 * scale)
        assert sq == pytest.approx(np.sum(rec.tau_device[:n, k] ** 2) * h, rel=1e-12)
        # and it is the work done along the walker's own path, sum tau_n (q_n+1 - q_n), to
        # the integrator's first order (semi-implicit Euler moves q by h qd_n+1)
        path = np.sum(rec.tau_device[:n - 1, k] * np.diff(rec.q[:n, k]))
        assert path == pytest.approx(np.sum(power[:n - 1]) * h, abs=0.02 * scale)
        assert np.max(np.abs(rec.tau_device[:, k])) <= 14.0 + 1e-9


def test_device_mass_follows_the_parallel_axis_theorem(model):
    heavy = with_device_mass(model, 1.0, (0.0, -0.3), 0.02, 0.4, (0.01, -0.1), 0.0)
    a, b = model.arrays, heavy.arrays
    assert heavy.total_mass == pytest.approx(model.total_mass + 2 * 1.4, rel=1e-14)
    changed = np.flatnonzero(b.seg_mass != a.seg_mass)
    assert len(changed) == 4  # both thighs and shanks
    for k in changed:
        md = b.seg_mass[k] - a.seg_mass[k]
        cd = np.array([0.0, -0.3]) if md == pytest.approx(1.0) else np.array([0.01, -0.1])
        idd = 0.02 if md == pytest.approx(1.0) else 0.0
        assert b.seg_mass[k] * b.seg_com[k] == pytest.approx(
            a.seg_mass[k] * a.seg_com[k] + md * cd, rel=1e-13, abs=1e-15)
        # inertia about the segment origin adds up
        i_new = b.seg_inertia[k] + b.seg_mass[k] * np.sum(b.seg_com[k] ** 2)
        i_old = a.seg_inertia[k] + a.seg_mass[k] * np.sum(a.seg_com[k] ** 2)
        assert i_new == pytest.approx(i_old + idd + md * np.sum(cd**2), rel=1e-13)
    same = with_device_mass(model, 0.0, (0.0, -0.3), 0.0, 0.0, (0.0, -0.1), 0.0)
    for name in ("seg_mass", "seg_com", "seg_inertia"):
        assert np.array_equal(getattr(same.arrays, name), getattr(a, name))


def test_the_population_engine_refuses_a_device(task):
    from kneeexo.optim.cmaes import CmaSettings, optimize

    worn = replace(task, device=_worn(task, PD))
    with pytest.raises(ValueError, match="scalar"):
        evaluate_population(worn, [task.params.value])
    with pytest.raises(ValueError, match="optimization.engine"):
        optimize(worn, task.params.value, CmaSettings(engine="population"), Path("/nonexistent"))
