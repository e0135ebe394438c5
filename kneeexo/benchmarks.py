"""Engine benchmark: `kneeexo bench --json` (also `python bench/bench_engine.py`).

Workload: the full model (18 muscles, 6 contact spheres, joint limits) walking for 10 s at
h = 1/2400 s under the Ong 2019 reflex controller (delayed sensors, per-muscle feedback, gait
state machine) with the shipped normal-gait parameters (config/params/normal_self.par), the
objective's measures accumulated as in an optimization.

Reference: the same skeleton (pin knee) and contact spheres stepped by MuJoCo's semi-implicit
Euler at the same h, with the same actuation kernel (paths, reflexes, muscles, limits) called
from a Python loop each step, measured in the same run.

Population engine (kneeexo.sim.population), in the same run, on one core (process CPU time,
median of alternated repeats): `population_evals_per_s` for a population of 17 (a CMA-ES
generation of this controller) of full 10 s walks around the shipped gait (0.01 std: most
walk the whole 10 s, a few fall after 4-8 s), against the same walks one after the other
(`scalar_evals_per_s`, `population_speedup_vs_scalar`); the same for a generation at 0.1 std
(the study's step size for the impaired scenarios: most candidates fall within 2-4 s,
`generation_*`). `optimizer_time_ratio`: the wall time of a few generations of the CMA-ES
loop (kneeexo.optim.cmaes, one worker, 10 s walks) over the time of their evaluations, per
engine; `evaluation_setup_fraction`: the part of an evaluation spent outside the engine
(controller arrays, initial pose on the ground); `population_lanes`: the candidates per block
of the population engine on this CPU (kneeexo.jit.LANES).
"""

from __future__ import annotations

import json
import platform
import statistics
import time
from pathlib import Path

from kneeexo.control.params import read_parameters
from kneeexo.control.reflex import load_structure
from kneeexo.elementary import exp
from kneeexo.jit import LANES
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
    e_act, e_deact = exp(-h / pin.arrays.tau_act), exp(-h / pin.arrays.tau_deact)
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


POPULATION = 17  # 4 + floor(3 ln 90): the CMA-ES population of the 90-parameter controller


def _task(model: Model, duration_s: float):
    from kneeexo.optim.objective import GaitTask

    base = [n[:-2] for n in model.muscle_names[: model.nmus // 2]]
    structure = load_structure(ROOT / "config" / "controller" / "ong2019.yaml", base)
    params = read_parameters(ROOT / "config" / "params" / "normal_self.par")
    return GaitTask(model, structure, params, step_hz=STEP_HZ, duration_s=duration_s)


def _around(task, n: int, spread: float, seed: int = 16) -> list:
    """The shipped gait and n - 1 samples around it at `spread` parameter stds."""
    import numpy as np

    ps = task.params
    rng = np.random.default_rng(seed)
    return [ps.value.copy()] + [
        np.clip(ps.value + spread * ps.std * rng.standard_normal(len(ps)), ps.lower, ps.upper)
        for _ in range(n - 1)]


def time_population(model: Model, duration_s: float, spread: float, repeats: int,
                    n: int = POPULATION) -> dict:
    """Evaluations per second of n walks on one core: the population engine and the scalar
    engine, alternated, each timed `repeats` times (process CPU time, median)."""
    from kneeexo.optim.objective import prepare_gait
    from kneeexo.sim.population import simulate_population

    task = _task(model, duration_s)
    xs = _around(task, n, spread)
    t = time.process_time()
    pairs = [prepare_gait(task, x) for x in xs]
    setup_s = (time.process_time() - t) / n
    ctrls, states = [c for c, _ in pairs], [s for _, s in pairs]

    def population():
        return simulate_population(model, ctrls, states, duration_s=duration_s,
                                   step_hz=STEP_HZ, measures=task.measures)

    def scalar():
        return [simulate(model, c, duration_s=duration_s, step_hz=STEP_HZ, record_hz=0,
                         state=s, measures=task.measures) for c, s in pairs]

    population()
    ref = scalar()
    tp, ts = [], []
    for _ in range(repeats):
        t = time.process_time()
        population()
        tp.append(time.process_time() - t)
        t = time.process_time()
        scalar()
        ts.append(time.process_time() - t)
    p, s = statistics.median(tp), statistics.median(ts)
    steps = sum(r.steps for r in ref)
    return {"candidates": n, "spread_std": spread,
            "walked_full_duration": sum(r.status == 0 for r in ref),
            "mean_walked_s": steps / STEP_HZ / n,
            "population_evals_per_s": n / p, "scalar_evals_per_s": n / s,
            "speedup": s / p, "population_us_per_step": p / steps * 1e6,
            "scalar_us_per_step": s / steps * 1e6,
            "setup_fraction_population": setup_s / (setup_s + p / n),
            "setup_fraction_scalar": setup_s / (setup_s + s / n)}


def time_optimizer(model: Model, duration_s: float, generations: int) -> dict:
    """Wall time of `generations` CMA-ES generations (one worker) over their evaluations'
    time, per engine."""
    import tempfile

    from kneeexo.optim.cmaes import CmaSettings, optimize

    task = _task(model, duration_s)
    out = {}
    for engine in ("scalar", "population"):
        with tempfile.TemporaryDirectory() as tmp:
            settings = CmaSettings(seed=1, sigma0=0.1, max_generations=generations, workers=1,
                                   engine=engine)
            t = time.perf_counter()
            res = optimize(task, task.params.value, settings, Path(tmp))
            wall = time.perf_counter() - t
        evals = sum(r["eval_s"] for r in res["telemetry"])
        out[engine] = {"wall_s": wall, "evaluation_s": evals, "ratio": wall / evals,
                       "best": res["best_objective"]}
    return out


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
    walks = time_population(model, duration, 0.01, repeats)
    gen = time_population(model, duration, 0.1, repeats)
    opt = time_optimizer(model, duration, 1 if quick else 3)
    out.update({
        "population_size": walks["candidates"],
        "population_lanes": LANES,  # candidates per block: 16 with AVX-512 code, else 8
        "population_walked_full_duration": walks["walked_full_duration"],
        "population_mean_walked_s": walks["mean_walked_s"],
        "population_evals_per_s": walks["population_evals_per_s"],
        "scalar_evals_per_s": walks["scalar_evals_per_s"],
        "population_speedup_vs_scalar": walks["speedup"],
        "population_us_per_candidate_step": walks["population_us_per_step"],
        "generation_spread_std": gen["spread_std"],
        "generation_mean_walked_s": gen["mean_walked_s"],
        "generation_population_evals_per_s": gen["population_evals_per_s"],
        "generation_scalar_evals_per_s": gen["scalar_evals_per_s"],
        "generation_speedup_vs_scalar": gen["speedup"],
        "evaluation_setup_fraction": {"population": gen["setup_fraction_population"],
                                      "scalar": gen["setup_fraction_scalar"]},
        "optimizer_time_ratio": {k: v["ratio"] for k, v in opt.items()},
        "optimizer_same_best": opt["scalar"]["best"] == opt["population"]["best"],
        "population_clock": "process CPU time, median of alternated repeats",
    })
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
