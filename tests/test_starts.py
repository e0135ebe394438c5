"""Several starts per scenario: what each start is, the choice of the prediction among them
(on records and on real result files written by the package's writer), the renamed config
key, and the workflow's fan-out of the starts (dry runs, offline)."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from kneeexo.config import ConfigError, validate_config
from kneeexo.io import collect_provenance, write_result
from kneeexo.scenarios import ScenarioError, resolve_scenarios, scenario_seed
from kneeexo.starts import (
    SHIPPED,
    choose_prediction,
    publish_prediction,
    read_prediction,
    scenario_starts,
    start_count,
)

ROOT = Path(__file__).resolve().parents[1]
MUSCLES = [f"{m}_{s}" for m in ("hamstrings", "bifemsh", "gastroc") for s in "rl"]


def record(start: int, objective: float | None, walked: bool) -> dict:
    return {"start": start, "objective": objective, "walked": walked}


# --------------------------------------------------------------------------------------------
# the prediction among the starts


def test_the_lowest_walking_objective_wins() -> None:
    assert choose_prediction([record(1, 5.0, True), record(2, 4.2, True),
                              record(3, 4.9, True), record(4, 6.0, True)]) == 2


def test_a_fallen_start_never_wins_even_with_a_lower_objective() -> None:
    # a fallen gait's objective can be lower (e.g. little energy spent before it fell)
    records = [record(1, 7.0, True), record(2, 0.5, False), record(3, 6.5, True),
               record(4, 0.1, False)]
    assert choose_prediction(records) == 3


def test_all_fallen_is_no_prediction_and_ties_go_to_the_lower_start() -> None:
    assert choose_prediction([record(1, 3.0, False), record(2, 2.0, False)]) is None
    assert choose_prediction([record(1, 4.0, True), record(2, 4.0, True)]) == 1
    assert choose_prediction([record(1, None, True), record(2, float("nan"), True),
                              record(3, 9.0, True)]) == 3


def _start_file(path: Path, start: int, objective: float, walked: bool,
                walked_s: float) -> Path:
    attrs = {"objective": objective, "walked_full_duration": walked, "generations": 7,
             "stop_reason": "plateau", "restarts": "[]", "start": start,
             "start_origin": "normal", "sigma0": 0.1,
             "objective_terms": json.dumps({"objective": objective, "walked_s": walked_s})}
    write_result(path, "simulation", {}, attrs, collect_provenance(None, 100 + start, None))
    path.with_suffix(".par").write_text(f"# start {start}\nx {start} 1 0 10\n")
    return path


def test_publish_copies_the_prediction_and_records_every_start(tmp_path: Path) -> None:
    specs = [(1, 5.0, True, 10.0), (2, 1.0, False, 3.2), (3, 4.0, True, 10.0)]
    sims = [_start_file(tmp_path / f"start{k}.h5", k, j, w, t) for k, j, w, t in specs]
    pars = [p.with_suffix(".par") for p in sims]
    out = tmp_path / "out"
    rec = publish_prediction("x", sims, pars, out / "x.h5", out / "x.par", out / "x.json")
    assert (rec["prediction"], rec["published"], rec["walked"], rec["note"]) == (3, 3, True, "")
    assert (out / "x.h5").read_bytes() == sims[2].read_bytes()
    assert (out / "x.par").read_bytes() == pars[2].read_bytes()
    back = read_prediction(out / "x.json")
    assert back == rec
    assert [s["is_prediction"] for s in back["starts"]] == [False, False, True]
    assert [s["seed"] for s in back["starts"]] == [101, 102, 103]
    assert [s["walked_s"] for s in back["starts"]] == [10.0, 3.2, 10.0]


def test_a_scenario_none_of_whose_starts_walked_says_what_was_tried(tmp_path: Path) -> None:
    sims = [_start_file(tmp_path / f"start{k}.h5", k, j, False, t)
            for k, j, t in ((1, 9.0, 2.6), (2, 8.0, 4.1))]
    out = tmp_path / "out"
    rec = publish_prediction("y", sims, [p.with_suffix(".par") for p in sims], out / "y.h5",
                             out / "y.par", out / "y.json")
    assert rec["prediction"] is None and not rec["walked"]
    assert rec["published"] == 2  # the lowest objective, so downstream sees a fallen gait
    assert (out / "y.h5").read_bytes() == sims[1].read_bytes()
    assert rec["note"].startswith("no start walked the full duration; tried: start 1 (from "
                                  "normal, sigma0 0.1, seed 101): walked 2.60 s, 7 "
                                  "generations, plateau; start 2")
    assert not any(s["is_prediction"] for s in rec["starts"])


# --------------------------------------------------------------------------------------------
# what each start is


def _cfg(**scenarios) -> dict:
    return validate_config({"scenarios": scenarios}, "test")


def test_each_start_has_its_seed_origin_and_step_size() -> None:
    cfg = _cfg(starts=5, normal_starts=3, chain=True)
    scenarios = {s.name: s for s in resolve_scenarios(cfg, MUSCLES)}
    normal = scenario_starts(cfg, scenarios["normal"])
    assert [s.origin for s in normal] == [SHIPPED] * 3  # normal_starts, not starts
    assert {s.sigma0 for s in normal} == {cfg["optimization"]["sigma0"]}
    assert normal[0].seed == cfg["seed"]
    moderate = scenario_starts(cfg, scenarios["gas_contracture_moderate"])
    assert [s.origin for s in moderate] == ["gas_contracture_mild", "normal",
                                            "gas_contracture_mild", "normal",
                                            "gas_contracture_mild"]
    assert [s.sigma0 for s in moderate] == [0.1, 0.1, 0.2, 0.2, 0.2]
    assert [s.seed for s in moderate] == [scenario_seed(cfg["seed"], "gas_contracture_moderate",
                                                        k) for k in range(1, 6)]
    assert len({s.seed for s in moderate}) == 5
    assert moderate[2].describe() == (f"start 3: from gas_contracture_mild's prediction, "
                                      f"sigma0 0.2, seed {moderate[2].seed}")
    # without the chain the warm start is the normal gait: starts 1 and 2 share it
    plain = scenario_starts(_cfg(), {s.name: s for s in resolve_scenarios(
        _cfg(), MUSCLES)}["gas_contracture_moderate"])
    assert [s.origin for s in plain] == ["normal"] * 4  # the default: 4 starts


def test_more_starts_leave_the_first_ones_and_the_normal_gait_as_they_were() -> None:
    # what lets a finished study take more starts: start k is the same start whatever the
    # count, and the normal gait (every impaired start's origin) keeps its own count
    few, many = _cfg(starts=4), _cfg(starts=16)
    for s in resolve_scenarios(few, MUSCLES):
        assert scenario_starts(many, s)[:start_count(few, s.name)] == scenario_starts(few, s)
    normal = {s.name: s for s in resolve_scenarios(few, MUSCLES)}["normal"]
    assert scenario_starts(many, normal) == scenario_starts(few, normal)
    assert start_count(many, "normal") == 4 and start_count(many, "gas_weakness_mild") == 16


def test_seeds_is_renamed_to_starts() -> None:
    with pytest.raises(ConfigError, match=r"^test: scenarios\.seeds: renamed; use "
                                          r"scenarios\.starts"):
        validate_config({"scenarios": {"seeds": 2}}, "test")
    with pytest.raises(ScenarioError, match=r"^cfg: scenarios\.seeds: renamed; use "
                                            r"scenarios\.starts"):
        resolve_scenarios({"scenarios": {"seeds": 2}}, MUSCLES, "cfg")
    with pytest.raises(ConfigError, match=r"scenarios\.starts: 0 is less than the minimum"):
        validate_config({"scenarios": {"starts": 0}}, "test")


# --------------------------------------------------------------------------------------------
# the workflow: every start its own job (dry runs; nothing is computed or written)


def _dry_run(tmp_path: Path, *args: str) -> str:
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d",
           str(tmp_path), "-n", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-2000:]
    assert not (tmp_path / "results").exists()
    return out


def _counts(out: str) -> dict[str, int]:
    return {k: int(v) for k, v in re.findall(r"^(\w+)\s+(\d+)$", out, flags=re.MULTILINE)}


def test_the_default_study_fans_out_starts_times_scenarios(tmp_path: Path) -> None:
    counts = _counts(_dry_run(tmp_path))
    assert counts["optimize_start"] == 4 * 19 and counts["prediction"] == 19
    assert counts["optimize_normal_speed"] == 3 and counts["total"] == 224


def test_with_the_chain_a_severity_waits_for_every_start_of_the_previous_one(
        tmp_path: Path) -> None:
    extra = tmp_path / "chain.yaml"
    extra.write_text("scenarios: {chain: true, starts: 3}\n")
    out = _dry_run(tmp_path, "--configfile", str(extra), "--",
                   "results/scenarios/gas_contracture_moderate.h5")
    jobs = {}
    for block in out.split("\nrule ")[1:]:
        name = block.split(":", 1)[0]
        outputs = re.search(r"output: (.*)", block)
        inputs = re.search(r"input: (.*)", block)
        if outputs:
            jobs[outputs.group(1).split(",")[0]] = (name, inputs.group(1) if inputs else "")
    moderate = {k: jobs[f"results/starts/gas_contracture_moderate/start{k}.h5"]
                for k in (1, 2, 3)}
    assert moderate[1] == ("optimize_start", "results/params/gas_contracture_mild.par")
    assert moderate[2] == ("optimize_start", "results/params/normal.par")
    assert moderate[3] == ("optimize_start", "results/params/gas_contracture_mild.par")
    name, inputs = jobs["results/scenarios/gas_contracture_mild.h5"]
    assert name == "prediction"
    assert inputs.count("results/starts/gas_contracture_mild/start") == 6  # 3 x (h5, par)
    counts = _counts(out)
    # the normal gait's 4 (scenarios.normal_starts), then 3 of each severity
    assert counts["optimize_start"] == 4 + 3 + 3 and counts["prediction"] == 3
