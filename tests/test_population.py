"""The population engine (kneeexo.sim.population) against the scalar engine: every candidate's
walk agrees bit for bit.

Tolerance: none (exact equality). Per lane the population kernels run the scalar kernels'
IEEE operations in the same order: additions, multiplications, divisions and square roots are
correctly rounded in vector registers as in scalar ones, numba compiles without fast-math so
LLVM fuses no multiply-add in either engine, and exp, sin and cos are the same libm calls, one
lane at a time. So status, steps, the objective measures and the final state must be equal,
not close; a difference of one bit would grow through the walk anyway (the dynamics are
chaotic) and show up as a different fall step.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeexo.control.arrays import constant
from kneeexo.control.params import read_parameters
from kneeexo.control.reflex import load_structure
from kneeexo.jit import LANES, lane_width
from kneeexo.optim.objective import (
    GaitTask,
    evaluate,
    evaluate_population,
    objective_terms,
    prepare_gait,
)
from kneeexo.sim.engine import COMPLETED, DIVERGED, FELL
from kneeexo.sim.population import simulate_population
from kneeexo.sim.run import simulate

ROOT = Path(__file__).resolve().parents[1]
DURATION_S = 2.0


@pytest.fixture(scope="module")
def task(model):
    base = [n[:-2] for n in model.muscle_names[: model.nmus // 2]]
    structure = load_structure(ROOT / "config" / "controller" / "ong2019.yaml", base)
    params = read_parameters(ROOT / "config" / "params" / "normal_self.par")
    return GaitTask(model, structure, params, duration_s=DURATION_S)


def _vectors(task) -> list[np.ndarray]:
    """The shipped gait and LANES neighbours at 0.1, 0.3 and 1 parameter std: one full block
    and one walk more. With 16 lanes, the 8-lane population's and 8 more at 0.1 std, which
    walk the 2 s: the walk that moves out into the scalar engine is one of them, so the falls
    after it free the lanes it moves back into."""
    ps = task.params
    rng = np.random.default_rng(16)
    xs = [ps.value.copy()]
    for scale in (0.1, 0.1, 0.1, 0.3, 0.3, 0.3, 1.0, 1.0) + (0.1,) * (LANES - 8):
        xs.append(np.clip(ps.value + scale * ps.std * rng.standard_normal(len(ps)),
                          ps.lower, ps.upper))
    return xs


def _population(task) -> list[tuple]:
    """Walking, falling and diverging candidates: the vectors above, and the shipped gait
    started with absurd joint speeds [rad/s] (diverge at step 1, 2, 4 or, with no fall
    height, 66)."""
    pairs = [prepare_gait(task, x) for x in _vectors(task)]
    for dof, speed in ((3, 900.0), (2, 500.0), (4, 500.0), (2, 200.0)):
        c, s = pairs[0]
        s = s.copy()
        s.qd[dof] = speed
        pairs.append((c, s))
    return pairs


@pytest.mark.parametrize("scalar_rest", [False, True])
@pytest.mark.parametrize("fall_height_fraction", [0.85, 0.0])
def test_every_candidate_is_the_scalar_engines_walk_bit_for_bit(model, task,
                                                                fall_height_fraction,
                                                                scalar_rest):
    pairs = _population(task)
    assert len(pairs) > LANES  # more than one block: lanes move between blocks
    assert len(pairs) % LANES > 1  # the rest starts in lanes
    counts = {}
    got = simulate_population(model, [c for c, _ in pairs], [s for _, s in pairs],
                              duration_s=DURATION_S,
                              fall_height_fraction=fall_height_fraction,
                              measures=task.measures, scalar_rest=scalar_rest, counts=counts)
    if scalar_rest:
        # as walks end, the rest after the full block moves into the scalar engine and
        # back into lanes: the walks that moved carry on bit for bit
        assert counts["moved_out"] > 0, counts
        if fall_height_fraction > 0:  # walks keep ending: the rest goes back into lanes
            assert counts["moved_in"] > 0, counts
        assert counts["scalar_steps"] > 0
    else:
        assert counts["scalar_steps"] == counts["moved_out"] == counts["moved_in"] == 0
    statuses = set()
    steps = set()
    for n, ((c, s), res) in enumerate(zip(pairs, got, strict=True)):
        ref = simulate(model, c, duration_s=DURATION_S, record_hz=0, state=s,
                       fall_height_fraction=fall_height_fraction, measures=task.measures)
        where = f"candidate {n}"
        assert res.status == ref.status, where
        assert res.steps == ref.steps, where
        assert np.array_equal(res.measures, ref.measures), where
        assert np.array_equal(res.com_start, ref.com_start), where
        assert np.array_equal(res.com_end, ref.com_end), where
        for name, a, b in zip(ref.final_state._fields, res.final_state, ref.final_state,
                              strict=True):
            assert np.array_equal(a, b), f"{where}: final state {name}"
        assert objective_terms(task, res) == objective_terms(task, ref), where
        statuses.add(ref.status)
        steps.add(ref.steps)
    # the population covers what it is meant to: lanes ending at many different steps
    expected = {COMPLETED, FELL, DIVERGED} if fall_height_fraction > 0 else {COMPLETED,
                                                                             DIVERGED}
    assert statuses == expected
    assert len(steps) >= 5


def test_the_block_is_two_vectors_of_the_generated_code():
    # LLVM feature strings as numba passes them (NUMBA_CPU_FEATURES or the host's): AVX-512
    # doubles the block; a feature whose name only starts with avx512f is not AVX-512F
    assert lane_width("+64bit,+avx,+avx2,+avx512f,+avx512bw,+fma") == 16
    assert lane_width("+64bit,+avx,+avx2,-avx512f,-avx512bw,+fma") == 8
    assert lane_width("+avx2,+avx512fp16x") == 8
    assert lane_width("") == 8  # NUMBA_CPU_NAME=generic: no features
    assert LANES in (8, 16)


def test_the_batched_objective_is_the_scalar_objective(task):
    # one block and a rest short of half a block, which starts in the scalar engine; and the
    # vectors that cannot be simulated
    xs = _vectors(task) + [np.full(len(task.params), np.nan), np.zeros(3)]
    assert len(_vectors(task)) % LANES < LANES // 2
    assert evaluate_population(task, xs) == [evaluate(task, x) for x in xs]


def test_a_population_shares_one_reflex_structure(model, task):
    c, s = prepare_gait(task, task.params.value)
    with pytest.raises(ValueError, match="reflex controllers only"):
        simulate_population(model, [c, constant(model.nmus, 0.1)], [s, s], duration_s=0.01)
    other = c._replace(law_delay=c.law_delay + 1)
    with pytest.raises(ValueError, match="structure"):
        simulate_population(model, [c, other], [s, s], duration_s=0.01)
    with pytest.raises(ValueError, match="one controller per state"):
        simulate_population(model, [c], [s, s], duration_s=0.01)
