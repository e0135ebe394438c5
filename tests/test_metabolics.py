"""The Wang 2012 muscle energy model of the objective, against the formulas written out here."""

from __future__ import annotations

import math

import numpy as np

from kneeexo.sim.measures import _energy_rate, _recruitment, make_measures


def test_recruitment_terms_equal_sin_and_one_minus_cos():
    # 1 - cos relative to its value: the series keeps its precision where 1 - cos(t)
    # computed from cos(t) loses digits (small activations)
    for x in np.linspace(0.0, 1.0, 2001):
        s, c = _recruitment(x)
        t = 0.5 * math.pi * x
        assert abs(s - math.sin(t)) <= 4.5e-16  # 2 ulp at 1
        one_minus_cos = 2.0 * math.sin(0.5 * t) ** 2  # without the cancellation of 1 - cos
        assert abs(c - one_minus_cos) <= 1e-15 * one_minus_cos  # the reference rounds too
    assert _recruitment(-0.5) == _recruitment(0.0) and _recruitment(1.5) == _recruitment(1.0)


def _wang2012(model, me, u, a, lm, vm, f):
    """Wang et al. 2012 as documented in kneeexo.sim.measures, term by term in numpy."""
    m = model.arrays
    lam = me.mus_slow
    fa = 40 * lam * np.sin(np.pi / 2 * u) + 133 * (1 - lam) * (1 - np.cos(np.pi / 2 * u))
    fm = 74 * lam * np.sin(np.pi / 2 * a) + 111 * (1 - lam) * (1 - np.cos(np.pi / 2 * a))
    lt = lm / m.mus_lopt
    g = np.select([lt < 0.5, lt < 1.0, lt < 1.5], [0.5, lt, 3 - 2 * lt], 0.0)
    passive = np.where(lt > 1, (np.exp(m.mus_kpe * (lt - 1) / m.mus_eps_m) - 1)
                       / (np.exp(m.mus_kpe) - 1), 0.0) * m.mus_fmax
    short = np.maximum(0.0, -vm)
    work = np.maximum(0.0, f - passive) * short
    return me.basal_w + np.sum(me.mus_mass * (fa + g * fm) + 0.25 * f * short + work)


def test_energy_rate_follows_wang_2012(model):
    me = make_measures(model)
    m = model.arrays
    rng = np.random.default_rng(7)
    for _ in range(200):
        u = rng.uniform(0.0, 1.0, model.nmus)
        a = rng.uniform(0.0, 1.0, model.nmus)
        lm = m.mus_lopt * rng.uniform(0.3, 1.8, model.nmus)
        vm = m.mus_lopt * rng.uniform(-8.0, 8.0, model.nmus)
        f = m.mus_fmax * rng.uniform(0.0, 1.5, model.nmus)
        want = _wang2012(model, me, u, a, lm, vm, f)
        got = _energy_rate(m, me, u, a, lm, vm, f)
        assert got == np.float64(want) or abs(got - want) <= 1e-12 * abs(want)
    # resting muscles: basal rate plus activation and maintenance heat only
    z = np.zeros(model.nmus)
    assert _energy_rate(m, me, z, z, m.mus_lopt.copy(), z, z) == me.basal_w
