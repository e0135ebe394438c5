"""Public entry to the engine: build the state, run the compiled loop, return the samples."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from kneeexo.control.arrays import ControllerArrays, constant, n_channels
from kneeexo.model.muscles import _equilibrium_fibers, muscle_geometry
from kneeexo.model.skeleton import _com, forward_kinematics
from kneeexo.model.spec import Model
from kneeexo.sim.device import DeviceArrays, DeviceState, device_state, no_device
from kneeexo.sim.engine import (
    STATUS_NAMES,
    Recording,
    State,
    _simulate,
    make_recording,
    make_work,
)
from kneeexo.sim.measures import N_ACC, MeasureArrays, make_measures

DEFAULT_STEP_HZ = 2400  # paper: fixed step h = 1/2400 s


@dataclass
class SimResult:
    """What one simulation produced: samples, final status and timing facts."""

    recording: Recording
    measures: np.ndarray     # kneeexo.sim.measures ACC_* totals
    com_start: np.ndarray    # (4,) centre of mass x, y, vx, vy at t = 0
    com_end: np.ndarray      # (4,) at the last step
    status: int
    steps: int
    step_hz: int
    duration_s: float
    final_state: State
    device: DeviceState | None = None  # the worn device's final state and energy sums

    @property
    def status_name(self) -> str:
        return STATUS_NAMES[self.status]

    @property
    def simulated_s(self) -> float:
        return self.steps / self.step_hz

    @property
    def fell(self) -> bool:
        return self.status != 0


def initial_state(model: Model, controller: ControllerArrays, q: np.ndarray | None = None,
                  qd: np.ndarray | None = None, activation: float = 0.05) -> State:
    """State at t = 0: pose and speeds (model defaults), activations, fibers in equilibrium."""
    m = model.arrays
    q = model.initial_positions.copy() if q is None else np.array(q, float)
    qd = model.initial_speeds.copy() if qd is None else np.array(qd, float)
    nmus = model.nmus
    act = np.full(nmus, max(float(activation), m.act_min))
    lmt, _, _ = muscle_geometry(m, q, qd)
    fiber, ft = np.zeros(nmus), np.zeros(nmus)
    _equilibrium_fibers(m, lmt, act, fiber, ft)
    sens = np.zeros((max(controller.nbuf, 1), n_channels(nmus)))
    # sensors start as if the initial state had held forever
    for i in range(nmus):
        sens[:, i] = ft[i] / m.mus_fmax[i]
        sens[:, nmus + i] = fiber[i] / m.mus_lopt[i]
    sens[:, 3 * nmus] = q[2]
    sens[:, 3 * nmus + 1] = qd[2]
    return State(q=q, qd=qd, act=act, fiber_len=fiber, fiber_vel=np.zeros(nmus),
                 leg_state=np.asarray(controller.init_state, np.int64).copy(), sens=sens,
                 cursor=np.zeros(1, np.int64))


def simulate(model: Model, controller: ControllerArrays | None = None, duration_s: float = 10.0,
             step_hz: int = DEFAULT_STEP_HZ, record_hz: float = 100.0,
             fall_height_fraction: float = 0.85, state: State | None = None,
             fiber_iterations: int = 1, measures: MeasureArrays | None = None,
             device: DeviceArrays | None = None) -> SimResult:
    """Simulate `duration_s` seconds; the state passed in is not modified.

    device: the exoskeleton the walker wears (kneeexo.sim.device; its mass belongs in
    ``model``, see ``with_device_mass``); None: unassisted.

    fall_height_fraction: the run ends as fallen when the centre-of-mass height drops below this
    fraction of its initial value (0 disables). record_hz: sampling rate of the recording (0:
    no samples); it must divide step_hz.
    """
    if not (duration_s > 0 and math.isfinite(duration_s)):
        raise ValueError(f"duration_s must be positive, got {duration_s!r}")
    if step_hz < 1:
        raise ValueError(f"step_hz must be >= 1, got {step_hz!r}")
    controller = constant(model.nmus, 0.0) if controller is None else controller
    s = initial_state(model, controller) if state is None else state.copy()
    m = model.arrays
    h = 1.0 / step_hz
    nsteps = int(round(duration_s * step_hz))
    rec_every = 0
    nrec = 0
    if record_hz > 0:
        ratio = step_hz / record_hz
        if abs(ratio - round(ratio)) > 1e-9:
            raise ValueError(f"record_hz {record_hz} must divide step_hz {step_hz}")
        rec_every = int(round(ratio))
        nrec = nsteps // rec_every + 1
    rec = make_recording(nrec, model.nq, model.nmus)
    work = make_work(m, model.nq)
    com0 = _com_of(model, s)
    fall_height = fall_height_fraction * com0[1] if fall_height_fraction > 0 else -math.inf
    acc = np.zeros(N_ACC)
    me = make_measures(model, step_hz=step_hz) if measures is None else measures
    dv = no_device(model) if device is None else device
    ds = device_state()
    status, steps, nrec_done = _simulate(m, controller, me, s, work, rec, acc, 0, nsteps, h,
                                         rec_every, fall_height, fiber_iterations, dv, ds)
    rec = Recording(*(a[:nrec_done] for a in rec))
    return SimResult(recording=rec, measures=acc, com_start=com0, com_end=work.com.copy(),
                     status=int(status), steps=int(steps), step_hz=step_hz,
                     duration_s=duration_s, final_state=s,
                     device=None if device is None else ds)


def _com_of(model: Model, s: State) -> np.ndarray:
    sc = forward_kinematics(model.arrays, s.q, s.qd)
    out = np.zeros(4)
    _com(model.arrays, sc.seg_cs, sc.seg_org, sc.seg_vel, sc.seg_omega, out)
    return out
