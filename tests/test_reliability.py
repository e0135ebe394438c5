"""Faults the pipeline must survive, and the guarantees it gives (docs/reliability.md).

Faults: a killed optimization worker, SIGTERM and SIGKILL of `snakemake` (its process group)
mid-run, corrupt checkpoints, bad parameter vectors, two pipelines at once. Guarantees:
determinism (a clean run twice gives the same table and datasets), derived and recorded seeds,
atomic writers only, pickle only for our own checkpoints, yaml.safe_load only, no shell.

The pipeline runs use a reduced quick profile (normal + the six gastrocnemius scenarios, 2
generations of 6 evaluations) in temporary working directories, never the checkout's results/.
"""

from __future__ import annotations

import ast
import json
import logging
import os
import pickle
import random
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import psutil
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from kneeexo.control.params import read_parameters
from kneeexo.control.reflex import load_structure
from kneeexo.io import read_attrs
from kneeexo.optim.cmaes import Checkpoints, CmaSettings, optimize
from kneeexo.optim.objective import GaitTask, evaluate
from kneeexo.portable import run_pinned
from kneeexo.scenarios import scenario_seed

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "kneeexo"
REDUCED = """\
# the quick profile's budgets (config/quick.yaml) on a reduced study: normal + gastroc x 6,
# one start each (the faults are about jobs, not about the choice among starts)
optimization: {duration_s: 6.0, popsize: 6, max_generations: 2, sigma0: 0.3, workers: 2,
               engine: scalar}
simulation: {duration_s: 6.0}
scenarios: {muscles: [gastroc], max_generations: 2, starts: 1}
"""
TABLE = "results/sensitivity/table2.csv"
ONE = "results/scenarios/gas_weakness_mild.h5"  # normal, then one impaired optimization
# Datasets that measure the machine, not the result (like the created_utc attribute).
TIMING = {"optimizer/wall_s", "optimizer/evals_per_s"}


# --------------------------------------------------------------------------------------------
# helpers


@pytest.fixture(scope="module")
def reduced(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "reduced.yaml"
    path.write_text(REDUCED)
    return path


def snakemake_cmd(workdir: Path, config: Path, *args: str) -> list[str]:
    return [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(workdir),
            "--configfile", str(config), *args]


def run_snakemake(workdir: Path, config: Path, *args: str,
                  timeout: float = 900) -> subprocess.CompletedProcess:
    return subprocess.run(snakemake_cmd(workdir, config, *args), capture_output=True, text=True,
                          timeout=timeout, cwd=workdir.parent)


def start_snakemake(workdir: Path, config: Path, *args: str) -> subprocess.Popen:
    """Snakemake in its own process group (as a terminal runs it), output to a file."""
    workdir.mkdir(parents=True, exist_ok=True)
    out = open(workdir.parent / f"{workdir.name}.out", "w")  # noqa: SIM115 - closed by Popen
    return subprocess.Popen(snakemake_cmd(workdir, config, *args), stdout=out,
                            stderr=subprocess.STDOUT, cwd=workdir.parent, start_new_session=True)


def group_alive(pgid: int) -> list[int]:
    """Live (non-zombie) processes of a process group."""
    alive = []
    for proc in psutil.process_iter(["status"]):
        try:
            if proc.info["status"] != psutil.STATUS_ZOMBIE and os.getpgid(proc.pid) == pgid:
                alive.append(proc.pid)
        except (ProcessLookupError, psutil.Error):
            pass
    return alive


def wait_for(path: Path, proc: subprocess.Popen, timeout: float = 600) -> None:
    end = time.monotonic() + timeout
    while not path.exists():
        assert proc.poll() is None, f"{proc.args} ended (rc {proc.returncode}) before {path}"
        assert time.monotonic() < end, f"{path} did not appear in {timeout} s"
        time.sleep(0.05)


def kill_group(proc: subprocess.Popen, sig: int) -> None:
    """Signal the whole group (Ctrl-C / the OOM killer hit every process) and wait until none
    of it is left, so that the rerun never overlaps a dying job."""
    os.killpg(proc.pid, sig)
    proc.wait(timeout=120)
    end = time.monotonic() + 60
    while group_alive(proc.pid):
        if time.monotonic() > end:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(f"processes of the group survived {signal.Signals(sig).name} for 60 s")
        time.sleep(0.2)


def datasets(path: Path) -> dict[str, tuple[str, tuple, bytes]]:
    """Every dataset of an HDF5 file (dtype, shape, raw bytes), the timing ones left out."""
    out: dict[str, tuple[str, tuple, bytes]] = {}

    def visit(name: str, obj) -> None:
        if isinstance(obj, h5py.Dataset) and name not in TIMING:
            data = np.asarray(obj[()])
            out[name] = (str(data.dtype), data.shape, data.tobytes())

    with h5py.File(path, "r") as fh:
        fh.visititems(visit)
    return out


RESULT_ATTRS = ("seed", "objective", "generations", "stop_reason", "objective_terms",
                "muscle_changes", "scenario", "walked_full_duration")


def assert_same_results(a: Path, b: Path, names: list[str]) -> None:
    """The same scenario results in two results folders: every dataset bit for bit, the
    result attributes (not provenance such as created_utc) and the optimized parameters."""
    for name in names:
        fa, fb = a / "scenarios" / f"{name}.h5", b / "scenarios" / f"{name}.h5"
        da, db = datasets(fa), datasets(fb)
        assert sorted(da) == sorted(db), name
        differ = [k for k in da if da[k] != db[k]]
        assert not differ, f"{name}: datasets differ: {differ}"
        with h5py.File(fa) as ha, h5py.File(fb) as hb:
            for key in RESULT_ATTRS:
                assert np.array_equal(ha.attrs[key], hb.attrs[key]), (name, key)
        pa, pb = (read_parameters(r / "params" / f"{name}.par") for r in (a, b))
        assert pa.names == pb.names and np.array_equal(pa.value, pb.value), name


def no_temporaries(results: Path) -> None:
    assert list(results.rglob(".*.tmp")) == []  # kneeexo.io.atomic's temporary files


@pytest.fixture(scope="module")
def twins(tmp_path_factory, reduced: Path) -> tuple[Path, Path]:
    """Two uninterrupted reduced runs up to Table 2, started at the same time in two working
    directories (two users, or a user and a cluster job, on one machine)."""
    root = tmp_path_factory.mktemp("twins")
    a, b = root / "a", root / "b"
    procs = [start_snakemake(w, reduced, "-j2", TABLE) for w in (a, b)]
    for p in procs:
        p.wait(timeout=1200)
    for p, w in zip(procs, (a, b), strict=True):
        assert p.returncode == 0, (w.parent / f"{w.name}.out").read_text()[-3000:]
    return a / "results", b / "results"


@pytest.fixture(scope="module")
def baseline(twins: tuple[Path, Path]) -> Path:
    """An uninterrupted reduced run up to Table 2: the reference of every fault test."""
    return twins[0]


GAS = ["normal", "gas_contracture_mild", "gas_contracture_moderate", "gas_contracture_severe",
       "gas_weakness_mild", "gas_weakness_moderate", "gas_weakness_severe"]


# --------------------------------------------------------------------------------------------
# fault: a killed optimization worker

WORKER_SCRIPT = """\
import json, logging, sys
from pathlib import Path

from kneeexo.control.params import read_parameters
from kneeexo.control.reflex import load_structure
from kneeexo.model.spec import load_model
from kneeexo.optim.cmaes import CmaSettings, optimize
from kneeexo.optim.objective import GaitTask

ROOT = Path({root!r})


def main():
    logging.basicConfig(level=logging.INFO)
    out, generations = Path(sys.argv[1]), int(sys.argv[2])
    model = load_model(ROOT / "config/model/ong2019.yaml")
    structure = load_structure(ROOT / "config/controller/ong2019.yaml",
                               [n[:-2] for n in model.muscle_names[:9]])
    params = read_parameters(ROOT / "config/controller/ong2019_dr_best.par")
    task = GaitTask(model, structure, params, duration_s={duration})
    res = optimize(task, params.value, CmaSettings(seed=5, popsize=6,
                   max_generations=generations, workers=2), out)
    print(json.dumps({{"best": [r["best"] for r in res["telemetry"]],
                       "best_x": list(map(float, res["best_x"]))}}))


if __name__ == "__main__":
    main()
"""
WORKER_DURATION = 2.0  # simulated seconds per evaluation: long enough to kill one mid-way


@pytest.fixture(scope="module")
def task(model) -> GaitTask:
    st_ = load_structure(ROOT / "config" / "controller" / "ong2019.yaml",
                         [n[:-2] for n in model.muscle_names[:9]])
    ps = read_parameters(ROOT / "config" / "controller" / "ong2019_dr_best.par")
    return GaitTask(model, st_, ps, duration_s=0.5)


def test_a_killed_worker_stops_the_run_with_a_clear_error_and_the_rerun_resumes_exactly(
        tmp_path: Path, model) -> None:
    script = tmp_path / "opt.py"
    script.write_text(WORKER_SCRIPT.format(root=str(ROOT), duration=WORKER_DURATION))
    run = tmp_path / "run"
    proc = subprocess.Popen([sys.executable, str(script), str(run), "1000"], text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True)
    try:
        wait_for(run / "checkpoint.pkl", proc, timeout=300)
        workers = [c for c in psutil.Process(proc.pid).children()
                   if "spawn_main" in " ".join(c.cmdline())]
        assert len(workers) == 2
        workers[0].kill()  # SIGKILL, as the OOM killer does
        try:
            _, err = proc.communicate(timeout=120)
        except subprocess.TimeoutExpired:
            pytest.fail("the optimization hung after one of its workers was killed")
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    assert proc.returncode != 0
    last = next(line for line in err.splitlines() if "WorkerDiedError: " in line)
    assert last.startswith("kneeexo.optim.cmaes.WorkerDiedError: ")
    assert str(run) in last and "worker process died" in last and "resume" in last
    end = time.monotonic() + 30  # the other worker (and the resource tracker) exit too
    while group_alive(proc.pid):
        assert time.monotonic() < end, "processes of the run survived a dead worker"
        time.sleep(0.2)

    done = pickle.loads((run / "checkpoint.pkl").read_bytes())["generation"]
    total = done + 2
    rerun = subprocess.run([sys.executable, str(script), str(run), str(total)],
                           capture_output=True, text=True, timeout=600)
    assert rerun.returncode == 0, rerun.stderr[-2000:]
    assert f"resuming {run} at generation {done}" in rerun.stderr
    resumed = json.loads(rerun.stdout.splitlines()[-1])

    st_ = load_structure(ROOT / "config" / "controller" / "ong2019.yaml",
                         [n[:-2] for n in model.muscle_names[:9]])
    ps = read_parameters(ROOT / "config" / "controller" / "ong2019_dr_best.par")
    # pinned as the runs were: this process has the host's OpenBLAS, whose eigendecomposition
    # differs in the last bits on some CPUs (kneeexo.portable); one worker: the count must not
    # matter either
    ref = run_pinned(optimize, GaitTask(model, st_, ps, duration_s=WORKER_DURATION), ps.value,
                     CmaSettings(seed=5, popsize=6, max_generations=total, workers=1),
                     tmp_path / "uninterrupted")
    assert resumed["best"] == [r["best"] for r in ref["telemetry"]]
    assert resumed["best_x"] == [float(v) for v in ref["best_x"]]


# --------------------------------------------------------------------------------------------
# fault: snakemake interrupted (SIGTERM, SIGKILL of its process group)


def test_sigterm_mid_optimization_then_a_plain_rerun_gives_the_uninterrupted_results(
        tmp_path: Path, reduced: Path, baseline: Path) -> None:
    work = tmp_path / "work"
    proc = start_snakemake(work, reduced, "-j2", ONE)
    wait_for(work / "results/optim/normal/start1/checkpoint.pkl", proc)  # generation 1 of 2
    time.sleep(random.Random(20261213).uniform(0.0, 1.0))  # a seeded random moment after it
    kill_group(proc, signal.SIGTERM)
    assert proc.returncode != 0
    assert not (work / ONE).exists()
    no_temporaries(work / "results")
    normal_was_finished = (work / "results/starts/normal/start1.h5").exists()  # its one start

    rerun = run_snakemake(work, reduced, "-j2", ONE)  # no extra flag needed after SIGTERM
    assert rerun.returncode == 0, rerun.stderr[-3000:]
    if not normal_was_finished:  # the seeded moment fell in generation 2 or the final walk
        log = (work / "results/logs/optimize/normal/start1.log").read_text()
        assert re.search(r"resuming results/optim/normal/start1 at generation [12]\b", log), log
    assert_same_results(baseline, work / "results", ["normal", "gas_weakness_mild"])
    no_temporaries(work / "results")


def test_sigkill_then_unlock_and_rerun_incomplete_recomputes_only_the_unfinished(
        tmp_path: Path, reduced: Path, baseline: Path) -> None:
    work = tmp_path / "work"
    proc = start_snakemake(work, reduced, "-j2", ONE)
    # normal is finished once the impaired scenario has its first checkpoint
    wait_for(work / "results/optim/gas_weakness_mild/start1/checkpoint.pkl", proc)
    kill_group(proc, signal.SIGKILL)
    normal = work / "results/scenarios/normal.h5"
    before = normal.stat()

    # A hard kill leaves Snakemake's lock behind: a plain rerun refuses and says what to do.
    locked = run_snakemake(work, reduced, "-j2", ONE)
    assert locked.returncode != 0 and "--unlock" in locked.stdout + locked.stderr
    unlock = run_snakemake(work, reduced, "--unlock")
    assert unlock.returncode == 0, unlock.stderr[-2000:]
    rerun = run_snakemake(work, reduced, "-j2", "--rerun-incomplete", ONE)
    assert rerun.returncode == 0, rerun.stderr[-3000:]

    out = rerun.stdout + rerun.stderr
    assert "scenario=normal" not in out  # the finished jobs are not run again
    after = normal.stat()
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    log = (work / "results/logs/optimize/gas_weakness_mild/start1.log").read_text()
    # the kill fell after the first or the second (last) checkpoint
    assert re.search(r"resuming results/optim/gas_weakness_mild/start1 at generation [12]\b",
                     log), log
    assert_same_results(baseline, work / "results", ["normal", "gas_weakness_mild"])
    no_temporaries(work / "results")


# --------------------------------------------------------------------------------------------
# fault: two pipelines at once; guarantee: determinism


def test_two_pipelines_at_once_give_identical_results(twins: tuple[Path, Path]) -> None:
    # each its own lock and results/, nothing shared but the kernel cache; and determinism:
    # two clean runs of the same config and seed, the same table and datasets bit for bit
    a, b = twins
    assert (a / "sensitivity" / "table2.csv").read_bytes() == \
        (b / "sensitivity" / "table2.csv").read_bytes()
    assert_same_results(a, b, GAS)
    for results in twins:
        no_temporaries(results)


def test_every_scenario_seed_is_derived_from_the_config_and_recorded(baseline: Path) -> None:
    for name in GAS:
        attrs = read_attrs(baseline / "scenarios" / f"{name}.h5")
        assert attrs["seed"] == scenario_seed(int(attrs["config"]["seed"]), name, 1), name


@given(base=st.integers(1, 2**31 - 2), start=st.integers(1, 50),
       name=st.from_regex(r"[a-z0-9_]{1,30}", fullmatch=True))
@settings(max_examples=200, deadline=None)
def test_scenario_seeds_are_valid_stable_and_distinct(base: int, start: int,
                                                      name: str) -> None:
    seed = scenario_seed(base, name, start)
    assert 1 <= seed < 2**31 and seed == scenario_seed(base, name, start)
    if (name, start) != ("normal", 1):
        assert seed != scenario_seed(base, name, start + 1)


# --------------------------------------------------------------------------------------------
# fault: corrupt checkpoints (the truncated latest one is in tests/test_optim.py)


def _settings(gens: int) -> CmaSettings:
    return CmaSettings(seed=5, popsize=6, max_generations=gens, workers=1)


def test_resume_through_a_corrupt_latest_checkpoint_is_still_exact(task, tmp_path, caplog):
    full = optimize(task, task.params.value, _settings(3), tmp_path / "a")
    optimize(task, task.params.value, _settings(2), tmp_path / "b")
    ck = Checkpoints(tmp_path / "b")
    ck.latest.write_bytes(b"\x80\x05 not a pickle")
    with caplog.at_level(logging.WARNING, logger="kneeexo.optim"):
        resumed = optimize(task, task.params.value, _settings(3), tmp_path / "b")
    assert f"{ck.latest}: unreadable checkpoint" in caplog.text
    assert [r["best"] for r in resumed["telemetry"]] == [r["best"] for r in full["telemetry"]]
    assert np.array_equal(resumed["best_x"], full["best_x"])


@pytest.mark.parametrize("latest", [None, b"", pickle.dumps([1, 2]), pickle.dumps({"x": 1})])
def test_no_readable_checkpoint_stops_naming_the_folder_and_keeps_the_files(
        task, tmp_path, latest) -> None:
    optimize(task, task.params.value, _settings(2), tmp_path)
    ck = Checkpoints(tmp_path)
    ck.previous.write_bytes(pickle.dumps("a string, not a checkpoint"))
    if latest is None:
        ck.latest.unlink()  # killed between the two renames of Checkpoints.save
    else:
        ck.latest.write_bytes(latest)
    files = {p.name: p.read_bytes() for p in tmp_path.glob("checkpoint*.pkl")}
    with pytest.raises(RuntimeError, match=re.escape(f"{tmp_path}: no readable checkpoint")):
        optimize(task, task.params.value, _settings(4), tmp_path)
    # no continuation from garbage and no silent restart: the files are as they were
    assert {p.name: p.read_bytes() for p in tmp_path.glob("checkpoint*.pkl")} == files


def test_a_missing_latest_checkpoint_falls_back_to_the_previous(task, tmp_path) -> None:
    optimize(task, task.params.value, _settings(2), tmp_path)
    ck = Checkpoints(tmp_path)
    ck.latest.unlink()
    assert ck.load()["generation"] == 1


# --------------------------------------------------------------------------------------------
# fault: bad parameter vectors reaching the objective


def _all_finite(info: dict) -> bool:
    return all(np.isfinite(float(v)) for v in info.values())


def test_non_finite_and_misshapen_vectors_get_the_documented_penalty(task) -> None:
    x = task.params.value.copy()
    penalty = task.weights.fall * 2.0
    one_nan = x.copy()
    one_nan[7] = np.nan
    for bad in (one_nan, np.full_like(x, -np.inf), x[None, :], np.append(x, 0.0), np.array([])):
        info = evaluate(task, bad)
        assert info["objective"] == penalty and info["status"] == 2
        assert _all_finite(info)


@given(values=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64),
                       min_size=1, max_size=4),
       where=st.lists(st.integers(0, 89), min_size=1, max_size=4))
@settings(max_examples=25, deadline=None)
def test_any_vector_gives_a_finite_objective_and_no_nan(task, values, where) -> None:
    x = task.params.value.copy()
    for v, i in zip(values, where, strict=False):
        x[i] = v
    info = evaluate(task, x)
    assert _all_finite(info) and info["objective"] > 0
    if np.all(np.isfinite(x)):  # out-of-bounds entries are clipped, as documented
        clipped = np.clip(x, task.params.lower, task.params.upper)
        assert info == evaluate(task, clipped)
    else:
        assert info["objective"] == task.weights.fall * 2.0


# --------------------------------------------------------------------------------------------
# guarantee: atomic outputs, trust boundary


def _sources() -> list[Path]:
    return sorted(PACKAGE.rglob("*.py")) + [ROOT / "Snakefile",
                                            *sorted((ROOT / "workflow").rglob("*.smk"))]


# Every call that writes a file, as a pattern; each hit must write to the temporary path of
# kneeexo.io.atomic (named `tmp`) or be listed in ALLOWED with its reason.
WRITE_CALLS = re.compile(
    r"""open\((?P<open>[^,()]+),\s*["'][wax]b?\+?["']"""
    r"""|h5py\.File\((?P<h5>[^,()]+),\s*["'](?:w|a|r\+|x|w-)["']"""
    r"""|\.savefig\((?P<fig>[^,()]+)"""
    r"""|\.to_(?:csv|json|parquet|hdf|excel|pickle)\((?P<frame>[^,()=]+)[,)]"""
    r"""|\.(?:write_text|write_bytes)\("""
    r"""|\b(?:np|numpy)\.save(?:z|txt)?\(|\b(?:json|pickle)\.dump\("""
    r"""|\byaml\.(?:safe_)?dump\([^,()]+,\s*\w+\s*[,)]"""
    r"""|\brec\.save\((?P<rrd>[^,()]+)"""
    r"""|shutil\.copy(?:file|2)?\([^,()]+,\s*(?P<copy>[^,()]+)\)"""
)
ALLOWED = {
    ("kneeexo/io/atomic.py", 'open(tmp, "xb")'),  # the atomic writer itself
    ("kneeexo/pipeline.py", 'open(path, "a")'),  # a job's log: streamed, not a result
    ("kneeexo/portable.py", 'open(stderr_path, "a"'),  # the same log, from the pinned process
}


def test_every_writer_goes_through_kneeexo_io_atomic() -> None:
    offenders = []
    for path in _sources():
        rel = path.relative_to(ROOT).as_posix()
        for k, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            for m in WRITE_CALLS.finditer(code):
                target = next((g for g in m.groups() if g is not None), None)
                if any(rel == f and snippet in code for f, snippet in ALLOWED):
                    continue
                if target is not None and target.strip() == "tmp":
                    continue
                offenders.append(f"{rel}:{k}: {line.strip()}")
    assert not offenders, "writes that bypass kneeexo.io.atomic:\n" + "\n".join(offenders)


def test_yaml_is_only_safe_loaded_and_pickle_only_reads_our_checkpoints() -> None:
    unsafe = re.compile(r"yaml\.(?:load|unsafe_load|full_load|load_all)\(|Loader\s*=")
    unpickle = re.compile(r"pickle\.loads?\(|\bdill\b|joblib\.load|np\.load\([^)]*allow_pickle")
    found_unsafe, found_pickle = [], []
    for path in [*_sources(), *sorted((ROOT / "tests").rglob("*.py")),
                 *sorted((ROOT / "bench").rglob("*.py"))]:
        rel = path.relative_to(ROOT).as_posix()
        for k, line in enumerate(path.read_text().splitlines(), 1):
            code = line.split("#", 1)[0]
            if unsafe.search(code):
                found_unsafe.append(f"{rel}:{k}")
            if unpickle.search(code) and not rel.startswith("tests/"):
                found_pickle.append(f"{rel}:{k}: {line.strip()}")
    assert not found_unsafe
    assert len(found_pickle) == 1 and found_pickle[0].startswith("kneeexo/optim/cmaes.py")
    assert "state = pickle.loads(path.read_bytes())" in found_pickle[0]  # Checkpoints.load


class _Tripwire:
    """A pickle that leaves a file behind when it is loaded."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.touch, (self.marker,))


def test_only_the_run_folders_own_checkpoints_are_unpickled(tmp_path) -> None:
    from kneeexo.optim.cmaes import Checkpoints

    run = tmp_path / "run"
    run.mkdir()
    marker = tmp_path / "unpickled"
    for stray in (tmp_path / "checkpoint.pkl", run / "checkpoint.old.pkl", run / "best.pkl"):
        stray.write_bytes(pickle.dumps(_Tripwire(marker)))
    assert Checkpoints(run).load() is None  # a fresh run: nothing of the strays is read
    assert not marker.exists()
    (run / "checkpoint.pkl").write_bytes(pickle.dumps(_Tripwire(marker)))
    with pytest.raises(RuntimeError, match="no readable checkpoint"):
        Checkpoints(run).load()  # its own file is read (and refused: not a checkpoint)
    assert marker.exists()


def test_no_shell_is_ever_built() -> None:
    for path in _sources():
        text = path.read_text()
        rel = path.relative_to(ROOT).as_posix()
        assert not re.search(r"^\s*shell\s*:", text, re.M), f"{rel}: a shell: directive"
        assert not re.search(r"os\.(system|popen)\(|\bshell\(", text), rel
        if path.suffix != ".py":
            continue
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                    and node.func.attr in ("run", "Popen", "call", "check_call", "check_output"):
                if getattr(node.func.value, "id", None) != "subprocess":
                    continue
                assert not any(k.arg == "shell" for k in node.keywords), f"{rel}:{node.lineno}"
                assert isinstance(node.args[0], ast.Name | ast.List), f"{rel}:{node.lineno}"


def test_the_reduced_profile_has_the_quick_budgets() -> None:
    # the reduced config above is the quick profile plus one muscle: keep them in step
    import yaml

    quick = yaml.safe_load((ROOT / "config" / "quick.yaml").read_text())
    mine = yaml.safe_load(textwrap.dedent(REDUCED))
    assert mine["optimization"] == quick["optimization"]
    assert mine["simulation"] == quick["simulation"]
