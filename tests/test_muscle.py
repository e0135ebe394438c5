"""Muscle curves, activation dynamics and the fiber equilibrium."""

from __future__ import annotations

import math

import numpy as np
import pytest

from kneeexo.control.arrays import open_loop
from kneeexo.model.muscles import (
    _equilibrium_fibers,
    _fiber_equilibrium,
    _fiber_residual,
    _fiber_step,
    active_force_length,
    force_velocity,
    muscle_geometry,
    passive_force_length,
    tendon_force_length,
)
from kneeexo.sim.run import initial_state, simulate


def test_isometric_force_at_optimal_length_and_full_activation_is_fmax(model):
    m = model.arrays
    for i in range(model.nmus):
        lopt, w, lts = m.mus_lopt[i], m.mus_width[i], m.mus_lts[i]
        cos_a = math.sqrt(1 - (w / lopt) ** 2)
        # path length that puts the fiber at lopt with the tendon carrying Fmax cos(alpha)
        eps = m.mus_eps_t[i] * math.sqrt(cos_a)
        lmt = lopt * cos_a + lts * (1 + eps)
        lm = _fiber_equilibrium(m, i, lmt, 1.0)
        assert lm == pytest.approx(lopt, rel=1e-9)
        _, _, ft = _fiber_residual(m, i, lm, lm, 0.0, lmt, 1.0)
        assert ft / cos_a == pytest.approx(m.mus_fmax[i], rel=1e-9)


def _fv(v, af=0.25, flen=1.8):
    return force_velocity(v, 1.0 / af, flen, (1.0 + 1.0 / af) / (flen - 1.0))


def _fpe(lt, kpe=5.0, e0=0.6):
    return passive_force_length(lt, kpe / e0, 1.0 / math.expm1(kpe))


def _fl(lt, width=0.45):
    return active_force_length(lt, 1.0 / width)


def _ft(eps, eps_ref):
    return tendon_force_length(eps, 1.0 / eps_ref)


def test_force_velocity_shape():
    flen = 1.8
    assert _fv(0.0)[0] == 1.0
    assert _fv(-1.0)[0] == 0.0
    assert _fv(-2.0)[0] == 0.0
    v = np.linspace(-1.0, 5.0, 601)
    f = np.array([_fv(x)[0] for x in v])
    assert np.all(np.diff(f) > 0)  # monotone: shortening weakens, lengthening strengthens
    assert f[-1] < flen and _fv(1e6)[0] == pytest.approx(flen, rel=1e-5)
    # slope continuous at v = 0 (1 + 1/Af = 5 on both sides)
    assert _fv(-1e-9)[1] == pytest.approx(5.0, rel=1e-6)
    assert _fv(1e-9)[1] == pytest.approx(5.0, rel=1e-6)
    # Hill hyperbola: half of vmax gives (1 - 0.5)/(1 + 0.5/Af) = 1/6
    assert _fv(-0.5)[0] == pytest.approx(1 / 6)


def test_passive_and_active_force_length_shape():
    assert _fpe(1.0)[0] == 0.0
    assert _fpe(0.7)[0] == 0.0
    assert _fpe(1.6)[0] == pytest.approx(1.0)
    ls = np.linspace(1.0, 1.7, 50)
    assert np.all(np.diff([_fpe(x)[0] for x in ls]) > 0)
    assert _fl(1.0)[0] == 1.0
    assert _fl(0.5)[0] == pytest.approx(math.exp(-0.25 / 0.45))
    # derivatives agree with finite differences
    for f, args in ((_fl, ()), (_fpe, ()), (_ft, (0.049,))):
        for x in (0.03, 1.2, 1.4):
            d = (f(x + 1e-7, *args)[0] - f(x - 1e-7, *args)[0]) / 2e-7
            assert f(x, *args)[1] == pytest.approx(d, rel=1e-5, abs=1e-8)


def test_tendon_force_at_reference_strain(model):
    for eps_ref in model.arrays.mus_eps_t:
        assert _ft(eps_ref, eps_ref)[0] == pytest.approx(1.0)
        assert _ft(0.0, eps_ref)[0] == 0.0
        assert _ft(-0.01, eps_ref)[0] == 0.0


def test_activation_rises_with_10ms_and_falls_with_40ms(model):
    t_on = 0.2
    ctrl = open_loop(np.array([0.0, t_on - 1e-9, t_on]),
                     np.vstack([np.ones(model.nmus), np.ones(model.nmus),
                                np.zeros(model.nmus)]))
    # hold the body high and still so nothing but activation matters
    q0 = model.initial_positions.copy()
    q0[1] = 20.0
    s = initial_state(model, ctrl, q=q0, qd=np.zeros(model.nq), activation=0.01)
    res = simulate(model, ctrl, duration_s=0.4, step_hz=2400, record_hz=2400,
                   fall_height_fraction=0.0, state=s)
    a = res.recording.activation[:, 0]
    h = 1 / 2400
    # the sample at step n holds the activation after that step's update: a((n + 1) h)
    n10 = round(0.010 / h) - 1
    assert a[n10] == pytest.approx(1 - 0.99 * math.exp(-1), rel=1e-9)
    k = round(t_on / h)
    a_on = 1 - 0.99 * math.exp(-(k) * h / 0.010)
    n40 = k + round(0.040 / h) - 1
    assert a[n40] == pytest.approx(a_on * math.exp(-1), rel=1e-9)


def test_fiber_state_stays_finite_and_in_bounds_for_any_excitation(model):
    m = model.arrays
    rng = np.random.default_rng(11)
    h = 1 / 2400
    for i in range(model.nmus):
        lopt = m.mus_lopt[i]
        lmt0 = lopt + m.mus_lts[i]
        lm, vm = lopt, 0.0
        for _ in range(2000):
            # path length wanders over +-40 % of lopt, excitation jumps anywhere in [0, 1]
            lmt = lmt0 + 0.4 * lopt * math.sin(rng.uniform(0, 2 * math.pi))
            a = rng.uniform(0.0, 1.0)
            lm, vm, ft = _fiber_step(m, i, lm, vm, h, lmt, a, 1)
            assert math.isfinite(lm) and math.isfinite(vm) and math.isfinite(ft)
            assert 0.2 * lopt - 1e-12 <= lm <= 2.5 * lopt + 1e-12
            assert ft >= 0.0


def test_the_equilibrium_of_all_muscles_in_one_call_is_each_muscles(model):
    """_equilibrium_fibers (initial_state's one compiled call) against _fiber_equilibrium and
    _fiber_residual called muscle by muscle: the same bits, at several activations."""
    m = model.arrays
    lmt, _, _ = muscle_geometry(m, model.initial_positions)
    for a in (0.01, 0.05, 0.5, 1.0):
        act = np.full(model.nmus, a)
        fiber, ft = np.zeros(model.nmus), np.zeros(model.nmus)
        _equilibrium_fibers(m, lmt, act, fiber, ft)
        for i in range(model.nmus):
            lm = _fiber_equilibrium(m, i, lmt[i], a)
            assert fiber[i] == lm
            assert ft[i] == _fiber_residual(m, i, lm, lm, 0.0, lmt[i], a)[2]
