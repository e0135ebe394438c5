"""The quick profile of the real pipeline, end to end: `snakemake -j2 --configfile
config/quick.yaml` in a fresh working directory (the same DAG as the study, tiny budgets), and
the structure of everything it wrote. Its numbers are not study results, so only structure,
provenance and consistency are checked here."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pandas as pd
import pytest

from kneeexo.analysis.table2 import read_table_csv
from kneeexo.io import read_attrs
from kneeexo.recording.rrd import verify_rrd
from kneeexo.scenarios import scenario_seed

ROOT = Path(__file__).resolve().parents[1]
QUICK = ROOT / "config" / "quick.yaml"
N_SCENARIOS = 7  # config/quick.yaml: normal + the hamstrings' 6
N_MUSCLES = 1
N_STARTS = 2  # config/quick.yaml scenarios.starts
N_STUDY = 19  # the default config's scenarios
PHASES = ("ES", "MS", "PS", "S", "LP")
EXO_SCENARIO = "hams_weakness_mild"  # config/quick.yaml exo_loop.scenarios


def run_snakemake(workdir: Path, *args: str, timeout: float = 1200,
                  overlays: tuple[Path, ...] = ()) -> subprocess.CompletedProcess:
    """The pipeline in its own working directory (its own .snakemake lock and results/), with
    the quick profile and then ``overlays`` over the default config."""
    # --configfile last: it takes several files, so a target after it would be read as one
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(workdir),
           *args, "--configfile", str(QUICK), *map(str, overlays)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> Path:
    work = tmp_path_factory.mktemp("quick")
    # the study and the exoskeleton-in-the-walker target in one DAG (exo_loop re-optimizes
    # from the study's predictions)
    proc = run_snakemake(work, "all", "exo_loop", "-j2", "--quiet")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return work / "results"


def test_every_start_and_prediction_has_a_complete_result_file(quick: Path) -> None:
    files = sorted((quick / "scenarios").glob("*.h5"))
    assert len(files) == N_SCENARIOS
    starts = sorted((quick / "starts").glob("*/start*.h5"))
    assert len(starts) == N_SCENARIOS * N_STARTS
    for path in files + starts:
        with h5py.File(path) as fh:
            attrs = read_attrs(fh)
            name = path.stem if path in files else path.parent.name
            assert attrs["kind"] == "simulation" and attrs["scenario"] == name
            for key in ("git_revision", "model_hash", "packages", "config", "command"):
                assert key in attrs, (name, key)
            if path in starts:
                assert attrs["start"] == int(path.stem.removeprefix("start"))
            base = int(attrs["config"]["seed"])
            assert attrs["seed"] == scenario_seed(base, name, attrs["start"])
            assert attrs["generations"] == 2 and attrs["stop_reason"] in (
                "generation budget", "generation budget (never walked the full duration)")
            assert json.loads(attrs["restarts"]) == []  # 2 generations: no plateau yet
            # no restart: the search's initial step size is the start's
            assert attrs["search_sigma0"] == attrs["sigma0"]
            assert isinstance(attrs["walked_full_duration"], bool | int)
            for group in ("coordinates", "moments", "grf", "muscles", "gait", "optimizer",
                          "parameters", "events"):
                assert group in fh, (name, group)
            assert fh["parameters/best"].shape == fh["parameters/mean"].shape == (1, 90)
            assert fh["optimizer/generation"].shape == (2,)
            changes = json.loads(attrs["muscle_changes"])
            assert bool(changes) == (name != "normal")
            for d in ("coordinates/q", "muscles/activation", "events/heel_strike_r"):
                assert "unit" in fh[d].attrs


def test_each_prediction_is_its_best_walking_start_and_says_so(quick: Path) -> None:
    from kneeexo.starts import choose_prediction

    summary = pd.read_csv(quick / "study" / "scenarios.csv")
    for path in sorted((quick / "predictions").glob("*.json")):
        record = json.loads(path.read_text())
        name = record["scenario"]
        assert name == path.stem and len(record["starts"]) == N_STARTS
        assert record["prediction"] == choose_prediction(record["starts"])
        assert record["walked"] == (record["prediction"] is not None)
        published = quick / "starts" / name / f"start{record['published']}.h5"
        assert (quick / "scenarios" / f"{name}.h5").read_bytes() == published.read_bytes()
        rows = summary[summary["scenario"] == name]
        chosen = rows.loc[rows["is_prediction"], "start"].tolist()
        assert chosen == ([] if record["prediction"] is None else [record["prediction"]])
    assert len(list((quick / "predictions").glob("*.json"))) == N_SCENARIOS


def test_the_model_hash_follows_the_impairment(quick: Path) -> None:
    hashes = {p.stem: read_attrs(h5py.File(p))["model_hash"]
              for p in (quick / "scenarios").glob("*.h5")}
    assert len(set(hashes.values())) == N_SCENARIOS  # every scenario its own model


def test_table2_has_every_cell_graded_or_marked(quick: Path) -> None:
    table = read_table_csv(quick / "sensitivity" / "table2.csv")
    assert len(table) == (N_SCENARIOS - 1) * (2 * len(PHASES) + 1)
    assert table["scenario"].nunique() == N_SCENARIOS - 1
    graded = table["intensity"].notna()
    assert table.loc[graded, "intensity"].between(0, 3).all()
    assert table.loc[graded, "sign"].isin(["+", "-", "0"]).all()
    marked = table.loc[~graded, "note"]
    assert marked.str.match(r"^(fell|normal fell|phase not entered|no speed|no value)$").all()
    assert (table.loc[~table["walked"], "note"] == "fell").all()
    for (_, _), cells in table.groupby(["muscle", "quantity"]):
        assert len(cells) % 6 == 0  # 2 impairments x 3 severities per muscle and quantity
    assert (table["n_starts"] == N_STARTS).all()
    assert table.loc[graded, "deltas"].str.split(";").map(len).eq(N_STARTS).all()
    assert table.loc[graded, "robustness"].between(0, 1).all()
    assert table.loc[graded, "robust"].notna().all()
    assert set(table.loc[table["quantity"] != "speed", "window"]) == {"normal"}
    md = (quick / "sensitivity" / "table2.md").read_text()
    rows = [line for line in md.splitlines() if line.startswith("| ")]
    assert len(rows) == 1 + N_MUSCLES * 3 * 2  # header + muscles x severities x quantities
    html = (quick / "sensitivity" / "table2.html").read_text()
    assert html.count("<td style=") == N_MUSCLES * 3 * 2 * 12


def test_figures_exo_and_recordings_exist(quick: Path) -> None:
    for stem in ("fig8_contracture", "fig9_weakness", "fig11_activation"):
        for ext in ("png", "svg"):
            assert (quick / "sensitivity" / f"{stem}.{ext}").stat().st_size > 1000
    summary = pd.read_csv(quick / "exo" / "summary.csv")
    assert summary["scenario"].nunique() == N_SCENARIOS
    recordings = sorted((quick / "recordings").glob("*.rrd"))
    assert len(recordings) == 2 * N_SCENARIOS + N_MUSCLES  # each scenario, its exo, per muscle
    verify_rrd(quick / "recordings" / "normal.rrd")


def test_every_job_has_a_log_and_a_benchmark(quick: Path) -> None:
    logs = {p.relative_to(quick / "logs").with_suffix("")
            for p in (quick / "logs").rglob("*.log")}
    benchmarks = {p.relative_to(quick / "benchmarks").with_suffix("")
                  for p in (quick / "benchmarks").rglob("*.tsv")}
    assert logs == benchmarks
    # optimizations (starts and normal speeds), predictions, gait summaries, exo, recordings
    assert len(logs) >= (N_SCENARIOS * N_STARTS + 3 + N_SCENARIOS + (N_SCENARIOS + 3)
                         + N_SCENARIOS + (2 * N_SCENARIOS + N_MUSCLES))
    line = (quick / "logs" / "optimize" / "hams_weakness_mild" / "start1.log").read_text()
    assert " gen 2 best " in line and "evals/s" in line and "left <= " in line


def test_table_command_rebuilds_the_same_table_from_the_hdf5_files(quick: Path,
                                                                    tmp_path: Path) -> None:
    from kneeexo.cli import main

    assert main(["table", "--results", str(quick), "--out", str(tmp_path),
                 "--config", str(QUICK), "--no-figures"]) == 0
    assert (tmp_path / "table2.csv").read_bytes() == \
        (quick / "sensitivity" / "table2.csv").read_bytes()


def test_an_interim_table_has_the_finished_scenarios_rows_of_the_final_one(
        quick: Path, tmp_path: Path, capsys) -> None:
    from kneeexo.cli import main

    # a study still running: every start but one, and of the predictions only the normal gait's
    res = tmp_path / "results"
    shutil.copytree(quick / "starts", res / "starts")
    (res / "scenarios").mkdir()
    shutil.copyfile(quick / "scenarios" / "normal.h5", res / "scenarios" / "normal.h5")
    running = "hams_contracture_severe"
    (res / "starts" / running / "start2.h5").unlink()
    assert main(["table", "--results", str(res), "--config", str(QUICK),
                 "--finished-only"]) == 0
    assert f"left out (1, starts not all finished): {running}" in capsys.readouterr().out
    interim = pd.read_csv(res / "sensitivity_partial" / "table2.csv")
    final = pd.read_csv(quick / "sensitivity" / "table2.csv")
    pd.testing.assert_frame_equal(interim, final[final["scenario"] != running]
                                  .reset_index(drop=True))
    assert not (res / "sensitivity").exists()  # the study's own table is not touched
    for path in (res / "starts").glob("*/start1.h5"):
        path.unlink()
    assert main(["table", "--results", str(res), "--config", str(QUICK),
                 "--finished-only"]) == 2
    assert "no impaired scenario has all its 2 starts yet" in capsys.readouterr().err


def test_compare_studies_finds_a_run_identical_to_itself(quick: Path, tmp_path: Path,
                                                         capsys) -> None:
    from kneeexo.cli import main

    assert main(["compare-studies", str(quick), str(quick), "--json", "--out",
                 str(tmp_path)]) == 0
    report = json.loads(capsys.readouterr().out)
    totals = report["totals"]
    assert totals["cells"] == (N_SCENARIOS - 1) * (2 * len(PHASES) + 1)
    assert totals["same_sign_share"] == 1.0 and totals["same_grade_share"] == 1.0
    assert totals["identical"] == totals["cells"] and report["all_identical"]
    assert totals["opposite"] == 0 and totals["robust_flips"]["total"] == 0
    assert report["settings"].startswith("the same in both")  # read from normal.h5
    assert report["scenarios"]["impaired"] == N_SCENARIOS - 1
    assert all(r["relative_difference"] == 0.0 for r in report["scenarios"]["rows"]
               if r["prediction_a"] is not None)
    assert json.loads((tmp_path / "agreement.json").read_text()) == report


def test_a_complete_run_has_nothing_left_to_do(quick: Path) -> None:
    proc = run_snakemake(quick.parent, "-n", "-j2")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Nothing to be done" in proc.stdout + proc.stderr


def test_more_starts_run_only_the_new_ones(quick: Path, tmp_path: Path) -> None:
    # a finished study given one more start per impaired scenario: the new starts, their
    # predictions and what follows from them, but none of the starts it has (the normal
    # gait keeps its own count, scenarios.normal_starts, so every origin stays as it was)
    more = tmp_path / "more.yaml"
    more.write_text(f"scenarios: {{starts: {N_STARTS + 1}}}\n")
    proc = run_snakemake(quick.parent, "-n", "all", timeout=300, overlays=(more,))
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-2000:]
    impaired = [p.name for p in (quick / "starts").iterdir() if p.name != "normal"]
    assert len(impaired) == N_SCENARIOS - 1
    new = sorted(re.findall(r"output: (results/starts/\w+/start\d+\.h5)", out))
    assert new == sorted(f"results/starts/{name}/start{N_STARTS + 1}.h5"
                         for name in impaired)
    counts = dict(re.findall(r"^(\w+)\s+(\d+)$", out, flags=re.MULTILINE))
    assert counts["optimize_start"] == str(N_SCENARIOS - 1)
    assert counts["prediction"] == str(N_SCENARIOS - 1)  # not the normal gait's


def test_cluster_profile_dry_run_schedules_the_study(tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "snakemake", "-s", str(ROOT / "Snakefile"), "-d", str(tmp_path),
           "-n", "--workflow-profile", str(ROOT / "workflow" / "profiles" / "slurm")]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-2000:]
    counts = dict(re.findall(r"^(\w+)\s+(\d+)$", out, flags=re.MULTILINE))  # job stats
    # every start of every scenario its own job (4 starts by default), spread by the cluster
    assert counts["optimize_start"] == str(4 * N_STUDY) and counts["total"] == "224"
    assert counts["prediction"] == str(N_STUDY)
    assert "mem_mb=8000" in out and "runtime=120" in out  # the profile's per-rule resources
    assert not (tmp_path / "results").exists()  # a dry run writes no result


def test_report_is_one_self_contained_file(quick: Path) -> None:
    report = quick / "report.html"
    proc = run_snakemake(quick.parent, "--report", str(report))
    assert proc.returncode == 0, proc.stderr[-2000:]
    text = report.read_text(encoding="utf-8", errors="replace")
    assert report.stat().st_size > 100_000  # figures embedded, not linked
    for caption in ("Sensitivity (Table 2)", "Exoskeleton", "Normal gait", "Study"):
        assert caption in text
    summary = pd.read_csv(quick / "study" / "scenarios.csv")
    assert len(summary) == N_SCENARIOS * N_STARTS and set(summary["generations"]) == {2}
    # after 2 generations pycma's step size is still within a few % of its start
    assert summary["step_contraction"].between(0.8, 1.25).all()
    # every start's best gait was perturbed 16 times (kneeexo.optim.perturbation)
    survival = summary["perturbation_survival"]
    assert survival.between(0.0, 1.0).all() and (survival * 16 % 1 == 0).all()


def test_quick_profile_exo_loop_end_to_end(quick: Path) -> None:
    res = quick / "exo_loop"
    table = pd.read_csv(res / "prescription.csv")
    assert set(table["setting"]) == {"none", "b10_k5000", "b50_k500", "b50_k5000",
                                     "transparent"}
    assert (table["scenario"] == EXO_SCENARIO).all()
    assert (res / "prescription.md").read_text().count("\n| ") == 1 + 5  # header, rows
    assert (res / "knee_hamstrings.png").stat().st_size > 1000
    assert (res / "tradeoff_hamstrings.svg").stat().st_size > 1000
    verify_rrd(quick / "recordings" / "exo_loop" / f"{EXO_SCENARIO}_b50_k500.rrd")
