"""Engine benchmark: `kneeexo bench --json` (also `python bench/bench_engine.py`).

Workload: the full model (18 muscles, 6 contact spheres, joint limits) walking for 10 s at
h = 1/2400 s under the Ong 2019 reflex controller (delayed sensors, per-muscle feedback, gait
state machine) with the shipped normal-gait parameters (config/params/normal_self.par), the
objective's measures accumulated as in an optimization.

Reference: the same skeleton (pin knee) and contact spheres stepped by MuJoCo's semi-implicit
Euler at the same h, with the same actuation kernel (paths, reflexes, muscles, limits) called
from a Python loop each step, measured in the same run.
"""

from __future__ import annotations

import json
import math
import platform
import statistics
import time
from pathlib import Path

from kneeexo.control.params import read_parameters
from kneeexo.control.reflex import load_structure
from kneeexo.model.spec import Model, default_model_path, load_model
from kneeexo.sim.engine import _actuation, make_work
from kneeexo.sim.run import simulate

ROOT = Path(__file__).resolve().parents[1]
STEP_HZ = 2400


def _workload(model: Model):
    from kneeexo.optim.objective import GaitTask, prepare_gait

    base = [n[:-2] for n in model.muscle_names[: model.nmus // 2]]
    structure = load_structure(ROOT / "config" / "controller" / "ong2019.yaml", base)
    params = read_parameters(ROOT / "config" / "params" / "normal_self.par")
    return prepare_gait(GaitTask(model, structure, params, step_hz=STEP_HZ), params.value)


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def time_kneeexo(model: Model, duration_s: float, repeats: int, warmup: int) -> dict:
    ctrl, s0 = _workload(model)
    for _ in range(warmup):
        simulate(model, ctrl, duration_s=duration_s, record_hz=0, state=s0)
    times, steps = [], 0
    status = ""
    for _ in range(repeats):
        t = time.perf_counter()
        res = simulate(model, ctrl, duration_s=duration_s, record_hz=0, state=s0)
        times.append(time.perf_counter() - t)
        steps, status = res.steps, res.status_name
    med = statistics.median(times)
    return {"seconds_per_run": med, "steps": steps, "status": status,
            "us_per_step": med / steps * 1e6, "realtime_factor": duration_s / med}


def time_mujoco(model: Model, duration_s: float) -> dict:
    """MuJoCo stepping the pin-knee skeleton; actuation kernel called from Python."""
    import mujoco

    from kneeexo.model.mjcf import model_to_mjcf

    pin = model.with_fixed_joint_centres()
    mj = mujoco.MjModel.from_xml_string(model_to_mjcf(pin, timestep=1.0 / STEP_HZ))
    d = mujoco.MjData(mj)
    ctrl, s = _workload(pin)
    w = make_work(pin.arrays, pin.nq)
    h = 1.0 / STEP_HZ
    e_act, e_deact = math.exp(-h / pin.arrays.tau_act), math.exp(-h / pin.arrays.tau_deact)
    d.qpos[:] = s.q
    d.qvel[:] = s.qd
    _actuation(pin.arrays, ctrl, s, w, 0, h, e_act, e_deact, 1)  # compile before timing
    nsteps = int(round(duration_s * STEP_HZ))
    t = time.perf_counter()
    for n in range(nsteps):
        s.q[:] = d.qpos
        s.qd[:] = d.qvel
        _actuation(pin.arrays, ctrl, s, w, n, h, e_act, e_deact, 1)
        d.qfrc_applied[:] = w.tau
        mujoco.mj_step(mj, d)
    dt = time.perf_counter() - t
    return {"seconds_per_run": dt, "steps": nsteps, "us_per_step": dt / nsteps * 1e6,
            "mujoco_version": mujoco.__version__}


def run(quick: bool = False) -> dict:
    """Measure and return the figures (quick: 1 s runs, for smoke tests)."""
    duration = 1.0 if quick else 10.0
    repeats = 1 if quick else 5
    model = load_model(default_model_path())
    ours = time_kneeexo(model, duration, repeats, warmup=1)
    out = {
        "workload": "Ong 2019 model walking: 18 muscles, 6 contact spheres, Ong reflex "
                    "controller with config/params/normal_self.par, h = 1/2400 s",
        "simulated_s": duration, "repeats": repeats, "statistic": "median",
        "us_per_step": ours["us_per_step"], "realtime_factor": ours["realtime_factor"],
        "seconds_per_run": ours["seconds_per_run"], "status": ours["status"],
        "cpu": _cpu_name(), "cores": __import__("os").cpu_count(),
        "python": platform.python_version(),
    }
    try:
        mj = time_mujoco(model, duration if not quick else 0.5)
        out["mujoco_us_per_step"] = mj["us_per_step"]
        out["ratio_vs_mujoco"] = mj["us_per_step"] / ours["us_per_step"]
        out["mujoco_version"] = mj["mujoco_version"]
    except ImportError:
        out["ratio_vs_mujoco"] = None
        out["mujoco_note"] = "mujoco not installed (pip install -e '.[test]')"
    return out


def main(argv: list[str] | None = None) -> int:
    import argparse

    ap = argparse.ArgumentParser(prog="kneeexo bench", description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print JSON only")
    ap.add_argument("--quick", action="store_true", help="1 s runs (smoke test)")
    args = ap.parse_args(argv)
    res = run(quick=args.quick)
    if args.json:
        print(json.dumps(res, indent=2))
    else:
        for k, v in res.items():
            print(f"{k:>20}: {v}")
    return 0
