"""Engine behaviour: determinism, falls, divergence, no NaN out."""

from __future__ import annotations

import numpy as np

from kneeexo.control.arrays import constant, open_loop
from kneeexo.sim.engine import COMPLETED, DIVERGED, FELL
from kneeexo.sim.run import simulate


def test_same_inputs_give_bit_identical_outputs(model):
    ctrl = constant(model.nmus, 0.2)
    a = simulate(model, ctrl, duration_s=0.5, fall_height_fraction=0.0)
    b = simulate(model, ctrl, duration_s=0.5, fall_height_fraction=0.0)
    for x, y in zip(a.recording, b.recording, strict=True):
        assert np.array_equal(x, y)


def test_passive_model_falls_and_the_run_ends_early(model):
    res = simulate(model, constant(model.nmus, 0.0), duration_s=5.0, fall_height_fraction=0.85)
    assert res.status == FELL
    assert 0.1 < res.simulated_s < 5.0
    com = res.recording.com[:, 1]
    assert com[-1] < com[0]


def test_random_excitations_never_leak_non_finite_values(model):
    rng = np.random.default_rng(2)
    t = np.linspace(0.0, 2.0, 41)
    for _ in range(3):
        u = rng.uniform(0.0, 1.0, (t.size, model.nmus))
        res = simulate(model, open_loop(t, u), duration_s=2.0, fall_height_fraction=0.0)
        assert res.status in (COMPLETED, FELL, DIVERGED)
        for arr in res.recording:
            assert np.all(np.isfinite(arr))
