"""CMA-ES loop: tiny budget, exact resume from checkpoints, corrupt checkpoints, bad vectors."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from kneeexo.control.params import read_parameters
from kneeexo.control.reflex import load_structure
from kneeexo.optim import cmaes
from kneeexo.optim.cmaes import Checkpoints, CmaSettings, _plateau, optimize
from kneeexo.optim.objective import GaitTask, evaluate

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def task(model):
    st = load_structure(ROOT / "config" / "controller" / "ong2019.yaml",
                        [n[:-2] for n in model.muscle_names[:9]])
    ps = read_parameters(ROOT / "config" / "controller" / "ong2019_dr_best.par")
    # 0.5 s simulations keep the test fast; the loop is the same as for 10 s
    return GaitTask(model, st, ps, duration_s=0.5)


def _settings(gens):
    return CmaSettings(seed=5, popsize=6, max_generations=gens, workers=1)


def test_tiny_optimization_runs_and_writes_best_parameters(task, tmp_path):
    res = optimize(task, task.params.value, _settings(3), tmp_path)
    assert res["generations"] == 3
    assert len(res["telemetry"]) == 3
    assert np.isfinite(res["best_objective"])
    best = read_parameters(tmp_path / "best.par")
    assert best.names == task.params.names
    # best.par holds the best vector itself (written with repr: exact), and that vector,
    # evaluated again, scores the reported objective (evaluations are deterministic)
    np.testing.assert_array_equal(best.value, res["best_x"])
    assert evaluate(task, best.value)["objective"] == res["best_objective"]


def test_resume_continues_exactly_as_uninterrupted(task, tmp_path):
    a = optimize(task, task.params.value, _settings(4), tmp_path / "a")
    optimize(task, task.params.value, _settings(2), tmp_path / "b")  # "killed" after 2
    b = optimize(task, task.params.value, _settings(4), tmp_path / "b")
    assert [r["best"] for r in a["telemetry"]] == [r["best"] for r in b["telemetry"]]
    assert np.array_equal(a["best_x"], b["best_x"])


@pytest.mark.parametrize("every_s, saved", [(0.0, [1, 2, 3, 4, 5]), (math.inf, [1, 5])])
def test_checkpoints_come_after_the_first_generation_then_by_wall_time_and_at_the_end(
        task, tmp_path, monkeypatch, every_s, saved):
    monkeypatch.setattr(cmaes, "CHECKPOINT_EVERY_S", every_s)
    seen: list[int] = []
    save = Checkpoints.save
    monkeypatch.setattr(Checkpoints, "save",
                        lambda self, state: (seen.append(state["generation"]), save(self, state)))
    optimize(task, task.params.value, _settings(5), tmp_path)
    assert seen == saved


def test_a_run_killed_between_checkpoints_resumes_from_the_older_one_exactly(
        task, tmp_path, monkeypatch, caplog):
    # no save due between the first and the last generation: a kill before the end leaves
    # the first generation's checkpoint, and the rerun repeats the rest exactly
    monkeypatch.setattr(cmaes, "CHECKPOINT_EVERY_S", math.inf)
    a = optimize(task, task.params.value, _settings(4), tmp_path / "a")
    optimize(task, task.params.value, _settings(3), tmp_path / "b")
    ck = Checkpoints(tmp_path / "b")
    ck.previous.replace(ck.latest)  # as if killed in generation 3: generation 1's is the last
    with caplog.at_level("INFO", logger="kneeexo.optim"):
        b = optimize(task, task.params.value, _settings(4), tmp_path / "b")
    assert f"resuming {tmp_path / 'b'} at generation 1" in caplog.text
    assert [r["best"] for r in a["telemetry"]] == [r["best"] for r in b["telemetry"]]
    assert np.array_equal(a["best_x"], b["best_x"])
    assert np.array_equal(a["mean_x"], b["mean_x"])


def test_the_result_does_not_depend_on_the_number_of_workers(task, tmp_path):
    # the pipeline gives the prescribed-speed runs one core and the normal gait two
    one = optimize(task, task.params.value, _settings(2), tmp_path / "one")
    two = CmaSettings(seed=5, popsize=6, max_generations=2, workers=2)
    both = optimize(task, task.params.value, two, tmp_path / "two")
    assert [r["best"] for r in one["telemetry"]] == [r["best"] for r in both["telemetry"]]
    assert np.array_equal(one["best_x"], both["best_x"])
    assert np.array_equal(one["mean_x"], both["mean_x"])


@pytest.mark.parametrize("workers", [1, 2])
def test_the_population_engine_gives_the_scalar_engines_optimization(task, tmp_path, workers):
    # every walk is the scalar engine's bit for bit (tests/test_population.py), so the
    # whole search is too: objectives, telemetry, best vector and final mean
    scalar = optimize(task, task.params.value, _settings(3), tmp_path / "scalar")
    batched = CmaSettings(seed=5, popsize=6, max_generations=3, workers=workers,
                          engine="population")
    pop = optimize(task, task.params.value, batched, tmp_path / "population")
    keys = ("best", "best_so_far", "median", "sigma", "fall_rate", "speed_best",
            "walked_best")
    assert [[r[k] for k in keys] for r in scalar["telemetry"]] == \
        [[r[k] for k in keys] for r in pop["telemetry"]]
    assert scalar["best_objective"] == pop["best_objective"]
    assert np.array_equal(scalar["best_x"], pop["best_x"])
    assert np.array_equal(scalar["mean_x"], pop["mean_x"])


def test_an_unknown_engine_is_refused():
    with pytest.raises(ValueError, match="accepted: scalar, population"):
        CmaSettings(engine="vector")


def test_a_run_removes_the_temporaries_a_killed_run_left_in_its_folder(task, tmp_path):
    stale = tmp_path / ".result.h5.4242.0123abcd.tmp"  # as kneeexo.io.atomic names them
    stale.write_bytes(b"half an HDF5 file")
    optimize(task, task.params.value, _settings(1), tmp_path)
    assert not stale.exists()
    assert (tmp_path / "checkpoint.pkl").exists()


def test_corrupt_checkpoint_falls_back_to_the_previous_one(task, tmp_path):
    optimize(task, task.params.value, _settings(2), tmp_path)
    ck = Checkpoints(tmp_path)
    data = ck.latest.read_bytes()
    ck.latest.write_bytes(data[: len(data) // 2])  # truncated
    state = ck.load()
    assert state["generation"] == 1
    ck.previous.write_bytes(b"garbage")
    with pytest.raises(RuntimeError, match="no readable checkpoint"):
        ck.load()


def test_bad_vectors_get_the_penalty_not_a_crash(task):
    x = task.params.value.copy()
    for bad in (np.full_like(x, np.nan), np.full_like(x, np.inf), x * 1e6, x[:3]):
        r = evaluate(task, bad)
        assert np.isfinite(r["objective"]) and r["objective"] > 0


@pytest.mark.parametrize("sigma0", [1e-6, 2.0])
def test_the_best_is_the_lowest_of_the_start_and_every_generation(task, tmp_path, sigma0):
    # the start is a candidate too: tiny steps rarely beat it, huge ones mostly fall; either
    # way the reported best is the minimum over the start and every generation's best, and
    # where the start wins the best vector is the start
    x0 = task.params.value
    start = evaluate(task, x0)["objective"]
    res = optimize(task, x0, CmaSettings(seed=5, popsize=6, max_generations=3, workers=1,
                                         sigma0=sigma0), tmp_path)
    generation_bests = [r["best"] for r in res["telemetry"]]
    assert res["best_objective"] == min(start, *generation_bests)
    if res["best_objective"] == start:
        np.testing.assert_array_equal(res["best_x"], x0)
    else:
        assert evaluate(task, res["best_x"])["objective"] == res["best_objective"]


def _impaired_task(model, changes, duration_s):
    impaired = model.with_muscle_changes(changes)
    st = load_structure(ROOT / "config" / "controller" / "ong2019.yaml",
                        [n[:-2] for n in impaired.muscle_names[:9]])
    ps = read_parameters(ROOT / "config" / "params" / "normal_self.par")
    return GaitTask(impaired, st, ps, duration_s=duration_s)


def test_a_start_whose_neighbourhood_only_falls_restarts_wider_once(model, tmp_path):
    # GAS fibres at 55 %: the normal gait and its close neighbours fall within 3 s
    changes = {f"gastroc_{s}": {"optimal_fiber_length": 0.55} for s in "rl"}
    task = _impaired_task(model, changes, 3.0)
    # plateau_tol 1.0: any two generations count as a plateau, to see where it is counted from
    settings = CmaSettings(seed=5, popsize=6, max_generations=5, workers=1, sigma0=1e-3,
                           explore_after=1, explore_sigma0=0.3, plateau_generations=1,
                           plateau_tol=1.0)
    res = optimize(task, task.params.value, settings, tmp_path)
    tel = res["telemetry"]
    assert res["explore_generation"] == 1
    # the plateau window starts at the restart: generations 2 and 3, not 1 and 2
    assert (res["generations"], res["stop_reason"]) == (3, "plateau")
    assert tel[0]["walked_best"] < 3.0  # generation 1 (the small steps) only fell
    # from generation 1 on the search runs at the wider step size, from the start vector
    assert tel[0]["sigma"] == pytest.approx(0.3, rel=0.2)
    assert tel[2]["sigma"] > 100 * settings.sigma0


def test_a_start_that_walks_is_never_restarted(model, tmp_path):
    task = _impaired_task(model, {}, 1.0)  # the shipped normal gait in the normal model
    settings = CmaSettings(seed=5, popsize=6, max_generations=2, workers=1, sigma0=0.1,
                           explore_after=1)
    res = optimize(task, task.params.value, settings, tmp_path)
    assert evaluate(task, task.params.value)["fall"] == 0  # the start walks its 1 s
    assert res["explore_generation"] == 0
    assert all(r["sigma"] < 0.2 for r in res["telemetry"])


def test_plateau_needs_plateau_generations_after_the_last_change():
    s = CmaSettings(plateau_generations=100, plateau_tol=1e-3)
    flat = [{"best_so_far": 5.0, "sigma": 0.1 - 1e-4 * k} for k in range(101)]
    assert _plateau(flat, s, 0.1)
    assert not _plateau(flat[:100], s, 0.1)  # 100 rows are not yet 100 generations of change
    improving = [{"best_so_far": 5.0 - 0.01 * k, "sigma": 0.1} for k in range(101)]  # 20 %
    assert not _plateau(improving, s, 0.1)


def test_a_lucky_sample_is_no_plateau_while_the_step_size_grows():
    # hams_weakness_severe (docs/convergence.md): the best stalled after one sample while sigma
    # doubled and half the population fell; the same stall with a shrinking sigma is a plateau
    s = CmaSettings(plateau_generations=100, plateau_tol=1e-3)
    widening = [{"best_so_far": 5.36, "sigma": 0.096 + 0.001 * k} for k in range(101)]
    assert not _plateau(widening, s, 0.096)
    steady = [{"best_so_far": 5.36, "sigma": 0.096} for _ in range(101)]
    assert _plateau(steady, s, 0.096)


def test_a_stall_with_an_uncontracted_step_size_needs_three_windows_to_be_a_plateau():
    # hams_weakness_severe, run A of the default study (docs/convergence.md): all four starts
    # stalled for 100 generations with sigma still 1.1-1.5 times its initial value
    s = CmaSettings(plateau_generations=100, plateau_tol=1e-3, plateau_sigma=0.5)
    wide = [{"best_so_far": 5.6, "sigma": 0.1} for _ in range(301)]
    assert not _plateau(wide[:101], s, 0.1)
    assert not _plateau(wide[:300], s, 0.1)  # 299 generations of stall
    assert _plateau(wide, s, 0.1)
    narrow = [{"best_so_far": 5.6, "sigma": 0.05} for _ in range(101)]  # contracted to half
    assert _plateau(narrow, s, 0.1)
    assert not _plateau(narrow, s, 0.0999)
    # without plateau_sigma (the default of CmaSettings) the step size's size does not count
    assert _plateau(wide[:101], CmaSettings(plateau_generations=100, plateau_tol=1e-3), 0.1)
    with pytest.raises(ValueError, match="plateau_sigma"):
        CmaSettings(plateau_sigma=0.0)


def test_a_run_stopped_by_the_looser_plateau_resumes_into_the_stricter_run_exactly(
        task, tmp_path):
    # the stricter criterion only adds conditions, so a run that stopped under the looser one
    # and is resumed under the stricter one is the stricter one's run from the start
    loose = CmaSettings(seed=5, popsize=6, max_generations=8, plateau_generations=1,
                        plateau_tol=1.0, workers=1)
    strict = dataclasses.replace(loose, plateau_sigma=1e-9)
    x0 = task.params.value
    old = optimize(task, x0, loose, tmp_path / "b")
    resumed = optimize(task, x0, strict, tmp_path / "b")
    fresh = optimize(task, x0, strict, tmp_path / "a")
    assert old["stop_reason"] == "plateau" and old["generations"] < fresh["generations"]
    keys = ("best", "best_so_far", "median", "sigma", "fall_rate")
    assert ([[r[k] for k in keys] for r in resumed["telemetry"]]
            == [[r[k] for k in keys] for r in fresh["telemetry"]])
    assert (resumed["generations"], resumed["stop_reason"]) == (fresh["generations"],
                                                                 fresh["stop_reason"])
    assert np.array_equal(resumed["best_x"], fresh["best_x"])
    assert np.array_equal(resumed["mean_x"], fresh["mean_x"])


def test_impaired_scenarios_take_step_size_and_budget_from_the_scenarios_section(tmp_path):
    import h5py

    from kneeexo.config import load_config
    from kneeexo.optim.run import run_optimization

    cfg = load_config(ROOT / "config" / "config.yaml", {
        "optimization": {"duration_s": 0.5, "popsize": 6, "max_generations": 1, "workers": 1,
                         "sigma0": 0.3},
        "simulation": {"duration_s": 0.5},
        "scenarios": {"sigma0": 0.05, "max_generations": 2}})
    changes = {f"gastroc_{s}": {"optimal_fiber_length": 0.85} for s in "rl"}
    init = ROOT / "config" / "params" / "normal_self.par"
    sigmas, generations = {}, {}
    for name, ch in (("normal", None), ("gas_contracture_mild", changes)):
        run_optimization(cfg, tmp_path / name, scenario=name, init=init, muscle_changes=ch)
        with h5py.File(tmp_path / name / "result.h5") as fh:
            sigmas[name] = float(fh["optimizer/sigma"][0])
            generations[name] = int(fh.attrs["generations"])
    # after one generation pycma's step size is still within a few % of its start
    assert sigmas["normal"] == pytest.approx(0.3, rel=0.1)
    assert sigmas["gas_contracture_mild"] == pytest.approx(0.05, rel=0.1)
    assert generations == {"normal": 1, "gas_contracture_mild": 2}


def test_a_search_that_never_walked_restarts_instead_of_stopping(model, task, tmp_path):
    # every muscle at 1 % of its force: nothing stands, so no candidate ever walks; a plateau
    # criterion that fires at once (tolerance 100 %) must then restart the search, wider each
    # time, instead of stopping, up to the generation budget
    weak = {m: {"max_isometric_force": 0.01} for m in model.muscle_names}
    lame = GaitTask(model.with_muscle_changes(weak), task.structure, task.params,
                    duration_s=0.5)
    s = CmaSettings(seed=5, popsize=4, max_generations=7, plateau_generations=2,
                    plateau_tol=1.0, explore_sigma0=0.2)
    res = optimize(lame, lame.params.value, s, tmp_path / "lame")
    assert res["generations"] == 7
    assert res["stop_reason"] == "generation budget (never walked the full duration)"
    restarts = res["restarts"]
    assert [r["generation"] for r in restarts] == [3, 6]  # each after a 2-generation window
    assert [r["sigma0"] for r in restarts] == [0.2, 0.4]
    assert [r["start"] for r in restarts] == ["start", "best so far"]
    assert len({r["seed"] for r in restarts} | {s.seed}) == 3
    # a search that walks stops at the same plateau as before
    walks = optimize(task, task.params.value, s, tmp_path / "walks")
    assert walks["stop_reason"] == "plateau" and walks["restarts"] == []
    assert walks["generations"] == 3
