"""Gait objective (paper eq. 18) for one parameter vector.

J = w_cot J_cot + w_spd J_spd + w_head J_head + w_fall J_fall + w_lim J_lim, with
  J_cot  gross metabolic cost of transport [J/(kg m)]: Wang 2012 energy (kneeexo.sim.measures)
         / (body mass x max(distance walked, 1 m)), w_cot = 1 kg/J ... as printed (paper);
  J_spd  squared speed violation [m^2/s^2]: (v_min - v)^2 below the allowed range,
         (v - v_max)^2 above; v = centre-of-mass distance / time over the steady part of the
         walk (from 2 s on, the start-up transient skipped; the whole walk if it ends before
         3 s); w_spd = 1e4 (paper);
  J_head mean squared head acceleration beyond +-0.25 g (x) and +-0.5 g (y) [m^2/s^4],
         w_head = 0.25 (paper);
  J_fall fraction of the duration not walked (0 when the full duration is walked),
         w_fall = 1000: an early fall costs more than any walking gait, so the optimizer
         first learns to stay up (kneeexo choice);
  J_lim  mean squared joint-limit (ligament) torque [N^2 m^2], w_lim = 1e-3 (kneeexo
         choice, the "avoid injury" term of Ong 2019; 30 N m of ligament torque on average
         costs 0.9, a third of a typical cost of transport).
A non-finite or diverged simulation gets the fall penalty for its whole duration plus 1.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from kneeexo.control.arrays import ControllerArrays
from kneeexo.control.params import ParameterSet
from kneeexo.control.reflex import ReflexLayout, Structure, build_reflex, reflex_layout
from kneeexo.model.spec import Model
from kneeexo.sim.device import WornDevice
from kneeexo.sim.engine import State
from kneeexo.sim.initial import apply_offsets, place_on_ground
from kneeexo.sim.measures import (
    ACC_ENERGY,
    ACC_HEAD_X,
    ACC_HEAD_Y,
    ACC_LIMIT,
    ACC_T_START,
    ACC_TIME,
    ACC_X_START,
    MeasureArrays,
    make_measures,
)
from kneeexo.sim.run import SimResult, initial_state, simulate

SELF_SELECTED = (0.5, 1.5)   # m/s, paper
PRESCRIBED_TOLERANCE = 0.025  # m/s each side of a prescribed speed (kneeexo choice)


@dataclass(frozen=True)
class Weights:
    cot: float = 1.0
    speed: float = 1.0e4
    head: float = 0.25
    fall: float = 1000.0
    limits: float = 1.0e-3


@dataclass
class GaitTask:
    """Everything one evaluation needs: model, controller structure, parameters, settings."""

    model: Model
    structure: Structure
    params: ParameterSet
    speed_range: tuple[float, float] = SELF_SELECTED
    duration_s: float = 10.0
    step_hz: int = 2400
    initial_load: float = 0.5          # [DR] initial_load, body weights
    initial_activation: float = 0.05
    fall_height_fraction: float = 0.85  # SCONE termination_height
    weights: Weights = field(default_factory=Weights)
    measures: MeasureArrays | None = None
    # the exoskeleton the walker wears (kneeexo.sim.device); None: unassisted. Its mass is in
    # device.model; the measures (basal rate) and the cost of transport stay per the
    # patient's own mass (self.model)
    device: WornDevice | None = None

    def __post_init__(self) -> None:
        if self.measures is None:
            self.measures = make_measures(self.model, step_hz=self.step_hz)

    def reflex_layout(self) -> ReflexLayout:
        """The controller's parameter-independent arrays (kneeexo.control.reflex_layout),
        built once and kept while model, structure and step rate stay the same objects
        (both are treated as read-only; copy a task with dataclasses.replace)."""
        kept = self.__dict__.get("_reflex_layout")
        if kept is None or not (kept[0] is self.model and kept[1] is self.structure
                                and kept[2] == self.step_hz):
            kept = (self.model, self.structure, self.step_hz,
                    reflex_layout(self.model, self.structure, self.step_hz))
            self.__dict__["_reflex_layout"] = kept
        return kept[3]


def speed_range(speed: str | float) -> tuple[float, float]:
    """'self' -> the self-selected range; a number -> that speed +- the tolerance."""
    if speed in ("self", None):
        return SELF_SELECTED
    v = float(speed)
    return (v - PRESCRIBED_TOLERANCE, v + PRESCRIBED_TOLERANCE)


def prepare_gait(task: GaitTask, x: np.ndarray) -> tuple[ControllerArrays, State]:
    """Controller arrays and initial state of parameter vector x (in task.params order)."""
    values = task.params.as_dict(x)
    ctrl = build_reflex(task.model, task.structure, values, task.step_hz,
                        task.reflex_layout())
    q, qd = apply_offsets(task.model, values)
    q = place_on_ground(task.model, q, task.initial_load)
    return ctrl, initial_state(task.model, ctrl, q=q, qd=qd,
                               activation=task.initial_activation)


def run_gait(task: GaitTask, x: np.ndarray, record_hz: float = 0.0,
             duration_s: float | None = None) -> SimResult:
    """Simulate the gait of parameter vector x (in the order of task.params)."""
    ctrl, s = prepare_gait(task, x)
    dev = task.device
    return simulate(task.model if dev is None else dev.model, ctrl,
                    duration_s=duration_s or task.duration_s,
                    step_hz=task.step_hz, record_hz=record_hz,
                    fall_height_fraction=task.fall_height_fraction, state=s,
                    measures=task.measures, device=None if dev is None else dev.arrays)


def objective_terms(task: GaitTask, res: SimResult) -> dict[str, float]:
    acc = res.measures
    w = task.weights
    walked = max(float(acc[ACC_TIME]), 1e-9)
    distance = float(res.com_end[0] - res.com_start[0])
    t0 = float(acc[ACC_T_START])
    if t0 >= 0.0 and walked - t0 >= 1.0:
        speed = float(res.com_end[0] - acc[ACC_X_START]) / (walked - t0)
    else:
        speed = distance / walked
    lo, hi = task.speed_range
    j_spd = (lo - speed) ** 2 if speed < lo else (speed - hi) ** 2 if speed > hi else 0.0
    j_cot = float(acc[ACC_ENERGY]) / (task.model.total_mass * max(distance, 1.0))
    j_head = float(acc[ACC_HEAD_X] + acc[ACC_HEAD_Y]) / walked
    j_lim = float(acc[ACC_LIMIT]) / walked
    j_fall = max(0.0, 1.0 - res.simulated_s / res.duration_s)
    if res.status == 2:
        j_fall += 1.0
    total = (w.cot * j_cot + w.speed * j_spd + w.head * j_head + w.fall * j_fall
             + w.limits * j_lim)
    if not math.isfinite(total):
        total = w.fall * 2.0
    return {"objective": total, "cot": j_cot, "speed_penalty": j_spd, "head": j_head,
            "fall": j_fall, "limits": j_lim, "speed_m_per_s": speed, "distance_m": distance,
            "walked_s": res.simulated_s, "status": res.status, "energy_J": float(acc[0])}


def _penalty(task: GaitTask) -> dict[str, float]:
    """The terms of a vector that cannot be simulated (wrong length, non-finite)."""
    return {"objective": task.weights.fall * 2.0, "fall": 2.0, "status": 2,
            "walked_s": 0.0, "speed_m_per_s": 0.0, "cot": 0.0, "speed_penalty": 0.0,
            "head": 0.0, "limits": 0.0, "distance_m": 0.0, "energy_J": 0.0}


def _usable(task: GaitTask, x: np.ndarray) -> bool:
    return x.shape == (len(task.params),) and bool(np.all(np.isfinite(x)))


def evaluate(task: GaitTask, x: np.ndarray) -> dict[str, float]:
    """Objective of x; out-of-bounds or non-finite vectors get the documented penalty."""
    x = np.asarray(x, float)
    if not _usable(task, x):
        return _penalty(task)
    x = np.clip(x, task.params.lower, task.params.upper)
    return objective_terms(task, run_gait(task, x))


def evaluate_population(task: GaitTask, xs: list[np.ndarray]) -> list[dict[str, float]]:
    """evaluate() of every vector, the walks stepped together by the population engine
    (kneeexo.sim.population), which gives each walk the scalar engine's numbers bit for bit:
    the same terms as [evaluate(task, x) for x in xs]."""
    from kneeexo.sim.population import simulate_population

    if task.device is not None:
        raise ValueError("the population engine (optimization.engine: population) simulates "
                         "no exoskeleton; a walker wearing a device runs on the scalar engine "
                         "(optimization.engine: scalar)")
    xs = [np.asarray(x, float) for x in xs]
    out: list[dict[str, float] | None] = [None] * len(xs)
    todo = [i for i, x in enumerate(xs) if _usable(task, x)]
    for i in set(range(len(xs))) - set(todo):
        out[i] = _penalty(task)
    if todo:
        pairs = [prepare_gait(task, np.clip(xs[i], task.params.lower, task.params.upper))
                 for i in todo]
        results = simulate_population(task.model, [c for c, _ in pairs], [s for _, s in pairs],
                                      duration_s=task.duration_s, step_hz=task.step_hz,
                                      fall_height_fraction=task.fall_height_fraction,
                                      measures=task.measures)
        for i, res in zip(todo, results, strict=True):
            out[i] = objective_terms(task, res)
    return out  # type: ignore[return-value]
