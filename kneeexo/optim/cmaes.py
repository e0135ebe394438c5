"""CMA-ES gait optimization: ask / evaluate in parallel / tell, with checkpoints.

The loop is written out (not cma.fmin) so that every generation is logged and checkpointed
(see below for how often).
Search space: the parameter file's vector, bounded by its bounds (pycma BoundTransform),
with per-parameter initial widths `std` (CMA_stds) times `sigma0`. Population size
4 + floor(3 ln n) by default (pycma's and SCONE's). Workers are persistent processes that load
the model once and share numba's on-disk cache, so no worker recompiles. A worker that dies
(SIGKILL, out of memory) stops the run with ``WorkerDiedError`` naming the run folder and the
generation and the generation of its latest checkpoint, which is kept, so the same command run
again resumes from it (a ``multiprocessing.Pool`` silently replaced the dead worker and waited
forever for its lost evaluation, hence ``concurrent.futures.ProcessPoolExecutor``).

Checkpoints (pickle, written atomically): the pycma state, numpy's global random state (pycma
samples from it), the generation counter, the telemetry and the best solution so far. One is
saved after the first generation (of a run, or of a resumed run), then after the first
generation that ends at least CHECKPOINT_EVERY_S after the previous save, and after the last: a
kill costs at most that much of a run's work, and a save (about 350 KB and two fsyncs, 10-12 ms
here; more on a cluster's shared filesystem) no longer comes with every generation (0.4-0.7 s
each). The last two are kept (`checkpoint.pkl`, `checkpoint.prev.pkl`); a truncated or corrupt
latest checkpoint falls back to the previous one with a warning; if neither is readable the run
stops with an error naming the folder instead of starting over or continuing from garbage.
Resuming continues exactly as an uninterrupted run (tested). Trust boundary: unpickling can
run arbitrary code, so only checkpoints this code wrote into its own run folder are ever
loaded; never copy a `checkpoint.pkl` from an untrusted source into a run folder (config and
parameter files, which users do exchange, are YAML read with `yaml.safe_load` and plain
text).

A generation is simulated one walk after the other (`engine` "scalar") or, with "population",
each worker's contiguous share of it as one population (kneeexo.sim.population: the walks
stepped together in one compiled loop). The population engine gives every walk the scalar
engine's numbers bit for bit, so the search is the same either way (tests/test_optim.py).
The population engine has no exoskeleton: a task whose walker wears a device
(``GaitTask.device``, kneeexo.exo_loop) runs on the scalar engine only, and ``optimize``
refuses the population engine for it with an error naming ``optimization.engine``.

The start vector is evaluated first and competes for the best solution, so the result is
never worse than the start. Stops at the generation budget, at pycma's own criteria, or at a
plateau: the best objective improved by less than `plateau_tol` (relative) over the last
`plateau_generations` while CMA-ES did not widen its step size over them (a best that stalls
while sigma grows is one lucky sample ahead of a population still on its way), and CMA-ES has
contracted its step size to at most `plateau_sigma` times the search's initial one; a search
whose step has not contracted stops only once its best has stalled for
`UNCONTRACTED_PLATEAU` times as many generations. A wide step means the distribution has not
converged: its best stalls because its samples are spread over a rugged, falling landscape
(in the default study, 23 of the 25 starts that stopped with sigma above half its initial
value ended more than 2 % above their scenario's best; docs/convergence.md). Each condition
only adds to the one before, so a run checkpointed under the looser criterion resumes into
exactly the run of the stricter one.

A warm start refines fastest at a small step size (the study's impaired scenarios:
`scenarios.sigma0` 0.1, set by kneeexo.optim.run): an optimized gait is fragile, and around
the shipped normal gait 85 % of samples at 0.1 std fall and all of them at 0.3 std
(docs/convergence.md). Where the start region holds no walking gait at all (a severe
impairment: the normal gait and all its neighbours fall), small steps never find one. So if
nothing evaluated has walked the full duration after `explore_after` generations, the search
restarts once from the start vector with the wider `explore_sigma0` (`explore_after` 0, the
default here: never). A search that has never walked the full duration does not stop at a
plateau or at pycma's criteria either: it restarts, from the start vector and the best so far
in turn, each time at twice the step size (from `explore_sigma0`, at most
`MAX_RESTART_SIGMA`), up to the generation budget; the restarts are in the summary and a
stop reason of a search that never walked says so.

An observer can watch the search: ``on_generation(row, best_x)`` is called after each
generation (and its checkpoint, if one is due), with that generation's telemetry row and the
best vector so far (copies: the observer cannot change the search). It runs in the main process
between generations and must not draw from numpy's global random state, which pycma samples
from (kneeexo.recording.live streams to a Rerun viewer this way). A resumed run calls it from
the generation it resumes at, so a generation after its latest checkpoint can be seen twice.
"""

from __future__ import annotations

import logging
import math
import multiprocessing as mp
import pickle
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from pathlib import Path

import cma
import numpy as np

from kneeexo.control.params import ParameterSet, write_parameters
from kneeexo.io.atomic import remove_temporaries, write_bytes_atomic
from kneeexo.optim.objective import GaitTask, evaluate, evaluate_population

log = logging.getLogger("kneeexo.optim")
ENGINES = ("scalar", "population")
# called after every generation with its telemetry row and the best vector so far
OnGeneration = Callable[[dict[str, float], np.ndarray], None]


@dataclass
class CmaSettings:
    seed: int = 1
    sigma0: float = 1.0            # in units of each parameter's std
    popsize: int = 0               # 0: 4 + floor(3 ln n)
    max_generations: int = 1000
    plateau_generations: int = 100
    plateau_tol: float = 1e-3
    plateau_sigma: float = math.inf  # the contraction a plateau needs (inf: none)
    workers: int = 1
    explore_after: int = 0         # generations without a walking gait before the restart
    explore_sigma0: float = 0.3    # step size of that restart, in stds
    engine: str = "scalar"         # scalar | population: how a worker simulates its share

    def __post_init__(self) -> None:
        if not self.plateau_sigma > 0:
            raise ValueError(f"CmaSettings.plateau_sigma (optimization.plateau_sigma): "
                             f"{self.plateau_sigma!r}; accepted: a number > 0")
        if self.engine not in ENGINES:
            raise ValueError(f"CmaSettings.engine (optimization.engine): {self.engine!r}; "
                             f"accepted: {', '.join(ENGINES)}")


_TASK: GaitTask | None = None
MAX_RESTART_SIGMA = 1.0  # stds: the widest restart of a search that never walked
CHECKPOINT_EVERY_S = 30.0  # wall time between checkpoints (module docstring)
# the stall (in plateau windows) that stops a search whose step size has not contracted to
# plateau_sigma: in the default study no stall of 150 generations or more was ever followed
# by a gain, two of 100 were (by 7.6 and 13.4 %; docs/convergence.md)
UNCONTRACTED_PLATEAU = 3


class WorkerDiedError(RuntimeError):
    """An evaluation worker process died mid-generation; the run can be resumed."""


def _init_worker(task: GaitTask) -> None:
    global _TASK
    _TASK = task


def _eval_worker(x: np.ndarray) -> dict:
    assert _TASK is not None
    return evaluate(_TASK, x)


def _eval_share(xs: list[np.ndarray]) -> list[dict]:
    """A worker's contiguous share of a generation, as one population."""
    assert _TASK is not None
    return evaluate_population(_TASK, xs)


def shares(xs: list, n: int) -> list[list]:
    """xs in at most n contiguous parts of sizes differing by at most one, in order."""
    n = max(1, min(n, len(xs)))
    size, extra = divmod(len(xs), n)
    out, start = [], 0
    for k in range(n):
        stop = start + size + (1 if k < extra else 0)
        out.append(list(xs[start:stop]))
        start = stop
    return out


def _evaluate_generation(xs: list, settings: CmaSettings, pool) -> list[dict]:
    """The terms of every candidate, in order: one by one (scalar engine) or each worker's
    share as one population (population engine); the same numbers either way."""
    if settings.engine == "population":
        if pool is None:
            return _eval_share(list(xs))
        return [info for part in pool.map(_eval_share, shares(xs, settings.workers))
                for info in part]
    if pool is None:
        return [_eval_worker(x) for x in xs]
    return list(pool.map(_eval_worker, xs))


class Checkpoints:
    """The latest two optimizer checkpoints of one run folder."""

    def __init__(self, folder: Path) -> None:
        self.latest = folder / "checkpoint.pkl"
        self.previous = folder / "checkpoint.prev.pkl"

    def save(self, state: dict) -> None:
        if self.latest.exists():
            self.latest.replace(self.previous)
        write_bytes_atomic(self.latest, pickle.dumps(state, protocol=pickle.HIGHEST_PROTOCOL))

    def load(self) -> dict | None:
        for path in (self.latest, self.previous):
            if not path.exists():
                continue
            try:
                state = pickle.loads(path.read_bytes())
                if not isinstance(state, dict) or "es" not in state:
                    raise ValueError("not a kneeexo checkpoint")
                return state
            except Exception as exc:  # noqa: BLE001 - any corruption falls back
                log.warning("%s: unreadable checkpoint (%s); trying the previous one", path, exc)
        if self.latest.exists() or self.previous.exists():
            raise RuntimeError(f"{self.latest.parent}: no readable checkpoint "
                               "(delete the folder to start over)")
        return None


def optimize(task: GaitTask, x0: np.ndarray, settings: CmaSettings, out: Path,
             provenance: str = "", on_generation: OnGeneration | None = None) -> dict:
    """Optimize from x0; returns the summary (best vector, objective, generations, ...).
    ``on_generation``: the observer of the module docstring (None: no one watches)."""
    if settings.engine == "population" and task.device is not None:
        raise ValueError(f"{out}: optimization.engine: population cannot simulate the "
                         "exoskeleton the walker wears (kneeexo.sim.device); accepted with a "
                         "device: scalar")
    out.mkdir(parents=True, exist_ok=True)
    for stale in remove_temporaries(out):  # a killed run's unfinished writes
        log.info("removed %s, left by an interrupted run", stale)
    ps = task.params
    ckpt = Checkpoints(out)
    state = ckpt.load()
    if state is None:
        opts = {"bounds": [list(ps.lower), list(ps.upper)], "CMA_stds": list(ps.std),
                "seed": int(settings.seed), "verbose": -9, "maxiter": math.inf,
                "tolflatfitness": 1000, "tolfun": 0, "tolfunhist": 0}
        if settings.popsize:
            opts["popsize"] = int(settings.popsize)
        np.random.seed(settings.seed)
        x0 = np.clip(np.asarray(x0, float), ps.lower, ps.upper)
        es = cma.CMAEvolutionStrategy(list(x0), settings.sigma0, opts)
        # the start point is a candidate too: the result is never worse than the start
        info0 = evaluate(task, x0)
        state = {"es": es, "generation": 0, "telemetry": [], "best_x": x0.copy(),
                 "best_f": float(info0["objective"]), "best_info": info0,
                 "np_random": np.random.get_state(), "settings": asdict(settings),
                 "x0": x0.copy(), "opts": opts, "walked": info0["fall"] == 0,
                 "explore_generation": 0}
    else:
        log.info("resuming %s at generation %d", out, state["generation"])
    es = state["es"]
    np.random.set_state(state["np_random"])
    ctx = mp.get_context("spawn")
    # ProcessPoolExecutor, not mp.Pool: when a worker is killed, mp.Pool starts a new one but
    # never returns the lost task, so pool.map hung forever (tests/test_reliability.py); the
    # executor raises BrokenProcessPool instead, turned into WorkerDiedError below.
    pool = ProcessPoolExecutor(settings.workers, mp_context=ctx, initializer=_init_worker,
                               initargs=(task,)) if settings.workers > 1 else None
    if pool is None:
        _init_worker(task)
    t_start = time.perf_counter()
    saved_at, saved_generation = -math.inf, state["generation"]
    stop_reason = ""
    try:
        while True:
            if state["generation"] >= settings.max_generations:
                stop_reason = "generation budget"
                break
            # a plateau counts from the latest restart, if there was one
            reason = ""
            if _plateau(state["telemetry"][state.get("explore_generation", 0):], settings,
                        float(es.sigma0)):
                reason = "plateau"
            elif es.stop():
                reason = "cma: " + ", ".join(es.stop())
            if reason and state.get("walked", True):
                stop_reason = reason
                break
            if reason:
                # nothing has walked yet: a converged search that never walked is no
                # prediction, so search again, wider, up to the generation budget
                es = _restart(state, settings, reason)
                log.info("gen %d: %s, but no gait has walked %.1f s yet; restart %d from the "
                         "%s with sigma0 %.3g", state["generation"], reason, task.duration_s,
                         len(state["restarts"]), state["restarts"][-1]["start"],
                         state["restarts"][-1]["sigma0"])
            t0 = time.perf_counter()
            xs = es.ask()
            t_eval = time.perf_counter()
            try:
                infos = _evaluate_generation(xs, settings, pool)
            except BrokenProcessPool as exc:
                raise WorkerDiedError(
                    f"{out}: an optimization worker process died during generation "
                    f"{state['generation'] + 1} ({exc}); the checkpoint of generation "
                    f"{saved_generation} is kept: run the same command again to resume "
                    "from it") from None
            eval_s = time.perf_counter() - t_eval
            fs = [i["objective"] for i in infos]
            es.tell(xs, fs)
            dt = time.perf_counter() - t0
            k = int(np.argmin(fs))
            if fs[k] < state["best_f"]:
                state["best_f"], state["best_x"] = float(fs[k]), np.asarray(xs[k]).copy()
                state["best_info"] = infos[k]
            state["generation"] += 1
            state["walked"] = state.get("walked", True) or any(i["fall"] == 0 for i in infos)
            if _needs_exploration(state, settings):
                # the start region holds no walking gait: search wider from the start again
                np.random.seed(settings.seed + 1)
                es = cma.CMAEvolutionStrategy(list(state["x0"]), settings.explore_sigma0,
                                              {**state["opts"], "seed": settings.seed + 1})
                state["es"], state["explore_generation"] = es, state["generation"]
                log.info("gen %d: no gait has walked %.1f s yet; restarting from the start "
                         "with sigma0 %.3g", state["generation"], task.duration_s,
                         settings.explore_sigma0)
            row = {"generation": state["generation"], "best": float(fs[k]),
                   "best_so_far": state["best_f"], "median": float(np.median(fs)),
                   "sigma": float(es.sigma), "evals_per_s": len(xs) / dt,
                   "fall_rate": float(np.mean([i["fall"] > 0 for i in infos])),
                   "wall_s": dt, "eval_s": eval_s,
                   "speed_best": float(infos[k]["speed_m_per_s"]),
                   "walked_best": float(infos[k]["walked_s"])}
            state["telemetry"].append(row)
            state["np_random"] = np.random.get_state()
            if time.perf_counter() - saved_at >= CHECKPOINT_EVERY_S:
                ckpt.save(state)
                saved_at, saved_generation = time.perf_counter(), state["generation"]
            left = (settings.max_generations - state["generation"]) * dt
            log.info("gen %d best %.4f (so far %.4f) median %.4f sigma %.4f  %.1f evals/s  "
                     "falls %.0f%%  walked %.2f s  speed %.2f m/s  left <= %.0f s (budget)",
                     row["generation"], row["best"], row["best_so_far"], row["median"],
                     row["sigma"], row["evals_per_s"], 100 * row["fall_rate"],
                     row["walked_best"], row["speed_best"], left)
            if on_generation is not None:
                on_generation(dict(row), np.array(state["best_x"], float))
        if saved_generation != state["generation"]:
            ckpt.save(state)  # the end: a later run with a larger budget continues from here
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
    best = state["best_x"]
    if not state.get("walked", True):
        stop_reason += " (never walked the full duration)"
    summary = {"best_objective": state["best_f"], "generations": state["generation"],
               "stop_reason": stop_reason, "best_info": state["best_info"],
               "explore_generation": int(state.get("explore_generation", 0)),
               "restarts": list(state.get("restarts", [])),
               "search_sigma0": float(es.sigma0),  # of the latest (re)start
               "wall_s_this_session": time.perf_counter() - t_start}
    result = ParameterSet(list(ps.names), np.clip(best, ps.lower, ps.upper), ps.std.copy(),
                          ps.lower.copy(), ps.upper.copy())
    write_parameters(out / "best.par", result,
                     header=f"kneeexo optimize: objective {state['best_f']:.6g}, "
                            f"{state['generation']} generations, seed {settings.seed}, "
                            f"stop: {stop_reason}" + (f"\n{provenance}" if provenance else ""))
    mean = np.asarray(es.result.xfavorite, float)  # the distribution mean, within bounds
    return {**summary, "best_x": best, "mean_x": mean, "telemetry": state["telemetry"]}


def _restart(state: dict, s: CmaSettings, reason: str) -> cma.CMAEvolutionStrategy:
    """A new search after one that stopped without ever walking: from the start vector and
    the best so far in turn, each restart at twice the previous step size (from
    ``explore_sigma0``, at most ``MAX_RESTART_SIGMA`` stds), with its own seed. Recorded in
    ``state["restarts"]``; the plateau window starts again at this generation."""
    restarts = state.setdefault("restarts", [])
    k = len(restarts) + 1
    sigma0 = min(s.explore_sigma0 * 2.0 ** (k - 1), MAX_RESTART_SIGMA)
    start = "start" if k % 2 else "best so far"
    x = state["x0"] if start == "start" else state["best_x"]
    seed = s.seed + 1 + k  # seed + 1 is the explore_after restart's
    np.random.seed(seed)
    es = cma.CMAEvolutionStrategy(list(x), sigma0, {**state["opts"], "seed": seed})
    restarts.append({"generation": state["generation"], "reason": reason, "start": start,
                     "sigma0": sigma0, "seed": seed})
    state["es"], state["explore_generation"] = es, state["generation"]
    return es


def _needs_exploration(state: dict, s: CmaSettings) -> bool:
    """True once, at generation ``explore_after``, when nothing evaluated so far walked."""
    return (s.explore_after > 0 and state["generation"] == s.explore_after
            and not state["walked"] and "x0" in state)


def _plateau(telemetry: list[dict], s: CmaSettings, sigma0: float) -> bool:
    """The plateau of the module docstring over ``telemetry`` (the rows since the search's
    latest (re)start, whose initial step size was ``sigma0``)."""
    n = s.plateau_generations
    if not _stalled(telemetry, n, s.plateau_tol):
        return False
    # a stalled best-so-far is a plateau only while CMA-ES is not widening its step: after one
    # lucky sample the best stalls while sigma grows (measured: docs/convergence.md)
    if telemetry[-1]["sigma"] > telemetry[-n - 1]["sigma"]:
        return False
    if math.isinf(s.plateau_sigma) or telemetry[-1]["sigma"] <= s.plateau_sigma * sigma0:
        return True
    return _stalled(telemetry, UNCONTRACTED_PLATEAU * n, s.plateau_tol)


def _stalled(telemetry: list[dict], n: int, tol: float) -> bool:
    """The best so far improved by at most ``tol`` (relative) over the last ``n`` rows."""
    if len(telemetry) <= n:
        return False
    old = telemetry[-n - 1]["best_so_far"]
    return (old - telemetry[-1]["best_so_far"]) <= tol * max(abs(old), 1e-12)
