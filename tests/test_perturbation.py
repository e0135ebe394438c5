"""Survival of small random changes of a gait's parameters (kneeexo.optim.perturbation)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from kneeexo.config import load_config
from kneeexo.optim.objective import GaitTask, evaluate
from kneeexo.optim.perturbation import perturbation_survival, perturbed
from kneeexo.optim.run import make_task
from kneeexo.project import resolve_config_paths

ROOT = Path(__file__).resolve().parents[1]


def _task(duration_s: float, changes: dict | None = None) -> GaitTask:
    """The shipped normal gait's task as the pipeline builds it (the default config)."""
    cfg = resolve_config_paths(load_config(ROOT / "config" / "config.yaml"), [ROOT])
    task = make_task(cfg, "self", ROOT / "config" / "params" / "normal_self.par", changes)
    task.duration_s = duration_s
    return task


def test_each_copy_is_moved_by_the_step_in_std_units_and_the_seed_fixes_the_directions():
    x = np.array([1.0, -2.0, 0.5, 3.0])
    std = np.array([0.1, 1.0, 0.01, 2.0])
    a = perturbed(x, std, seed=3, n=5, step=1e-3)
    assert len(a) == 5
    for xp in a:
        # xp - x recovers a change of ~1e-5 from numbers of ~1 to about 1e-16 / 1e-5
        assert math.isclose(float(np.linalg.norm((xp - x) / std)), 1e-3, rel_tol=1e-9)
    assert all(np.array_equal(p, q) for p, q in zip(a, perturbed(x, std, 3, 5, 1e-3),
                                                   strict=True))
    assert not np.array_equal(a[0], perturbed(x, std, 4, 5, 1e-3)[0])
    assert len({tuple(p) for p in a}) == 5  # five directions, not one repeated


def test_a_walking_gait_survives_a_zero_step_and_a_falling_one_survives_nothing():
    # the shipped normal gait walks its 3 s; with GAS fibres at 55 % it falls within 3 s
    # (tests/test_optim.py), and so do its close neighbours
    normal = _task(3.0)
    x = normal.params.value
    assert evaluate(normal, x)["fall"] == 0.0
    assert perturbation_survival(normal, x, seed=1, n=4, step=0.0) == 1.0
    contracted = _task(3.0, {f"gastroc_{s}": {"optimal_fiber_length": 0.55}
                                    for s in "rl"})
    assert evaluate(contracted, x)["fall"] > 0.0
    assert perturbation_survival(contracted, x, seed=1, n=4) == 0.0


def test_the_shipped_gait_walks_with_a_margin_and_a_wide_change_makes_it_fall():
    # 1e-3 std: docs/convergence.md measured 15 of 16 over 10 s. A change of length 3 std
    # (0.3 std per parameter) is the distance of CMA-ES's samples at step size 0.3, of which
    # all 20 fell (docs/convergence.md, "Why the warm start is not warm"); over 10 s, seeds
    # 2-5 here: 15-16 of 16 at 1e-3, 2-4 of 16 at 3 std
    task = _task(10.0)
    x = task.params.value
    assert perturbation_survival(task, x, seed=2) >= 0.75
    assert perturbation_survival(task, x, seed=2, step=3.0) <= 0.5


def test_no_perturbations_is_refused():
    with pytest.raises(ValueError, match="n must be >= 1"):
        perturbation_survival(_task(1.0), np.zeros(3), seed=1, n=0)
