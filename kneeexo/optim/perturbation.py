"""Whether an optimized gait survives small changes of its own parameters.

The best sample of a CMA-ES run can sit on the edge of falling: the lowest cost of transport
lies near it, and the search keeps the luckiest walk it met. In the default study's starts
(docs/convergence.md, "Why converged starts differ") most best gaits still walked after
every one of 16 random changes of their parameter vector by 1e-3 std, but 6 of 82 survived
fewer than 8, and one fell in 3 or 4 of 6 directions already at 1e-4. Such a gait walks its
10 s by a narrow margin, and a reader of its trajectories should know it.

``perturbation_survival``: the share of ``PERTURBATIONS`` gaits, each the parameter vector
moved by ``PERTURBATION_STEP`` along its own random unit direction (in units of each
parameter's std, so the step is a fixed distance in the space CMA-ES searches), that walk the
full duration. The directions come from the given seed (the optimizer's), so the figure is
reproducible; their length is normalized with an exactly rounded sum, so it does not depend
on the CPU's vector code. A figure, never a criterion: the prediction among a scenario's
starts stays the lowest walking objective (kneeexo.starts).
"""

from __future__ import annotations

import math

import numpy as np

from kneeexo.optim.objective import GaitTask, evaluate, evaluate_population

__all__ = ["PERTURBATIONS", "PERTURBATION_STEP", "perturbation_survival", "perturbed"]

PERTURBATIONS = 16
PERTURBATION_STEP = 1e-3  # length of each change, in units of the parameters' stds


def perturbed(x: np.ndarray, std: np.ndarray, seed: int, n: int = PERTURBATIONS,
              step: float = PERTURBATION_STEP) -> list[np.ndarray]:
    """``n`` copies of x, each moved by ``step`` along a random unit direction (std units)."""
    rng = np.random.default_rng(seed)
    x = np.asarray(x, float)
    out = []
    for _ in range(n):
        d = rng.standard_normal(x.size)
        d = d / math.sqrt(math.fsum(d * d))
        out.append(x + step * d * std)
    return out


def perturbation_survival(task: GaitTask, x: np.ndarray, seed: int, n: int = PERTURBATIONS,
                          step: float = PERTURBATION_STEP) -> float:
    """Share (0-1) of the ``perturbed`` gaits of x that walk the task's full duration (fall
    term 0: not fallen, finite). A walker wearing a device runs on the scalar engine."""
    if n < 1:
        raise ValueError(f"perturbation_survival: n must be >= 1, got {n}")
    xs = perturbed(x, task.params.std, seed, n, step)
    terms = (evaluate_population(task, xs) if task.device is None
             else [evaluate(task, v) for v in xs])
    return sum(t["fall"] == 0.0 for t in terms) / n
