"""Inter-run agreement (kneeexo.analysis.agreement, `kneeexo compare-studies`) on constructed
results folders with known answers: the files are written with the pipeline's own columns
and writers (table2.csv: COLUMNS; scenarios.csv: kneeexo.study.write_scenario_table)."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd
import pytest

from kneeexo.analysis.agreement import (
    AgreementError,
    Targets,
    compare_studies,
    relative_difference,
)
from kneeexo.analysis.gait import STATE_NAMES
from kneeexo.analysis.sensitivity import COLUMNS, DEFAULT_THRESHOLDS, UNITS, grade
from kneeexo.cli import main
from kneeexo.config import validate_config
from kneeexo.io import write_result
from kneeexo.study import SUMMARY_COLUMNS, write_scenario_table

SCENARIOS = {"hams_contracture_mild": ("hamstrings", "contracture", "mild"),
             "gas_weakness_severe": ("gastroc", "weakness", "severe")}
CELLS = [(q, ph) for q in ("knee_angle", "knee_moment") for ph in STATE_NAMES] + \
    [("speed", "all")]
N_CELLS = len(SCENARIOS) * len(CELLS)  # 22


def _deltas(scale: float = 1.0) -> dict[tuple[str, str, str], float]:
    """A delta per cell, spread over all grades and both signs."""
    values = (3.0, -6.0, 12.0, -0.5, 1.0, 0.05, -0.12, 0.3, -0.01, 0.02, -9.0)
    return {(name, q, ph): scale * values[k] for name in SCENARIOS
            for k, (q, ph) in enumerate(CELLS)}


def _row(key: tuple[str, str, str], delta: float | None, robust: bool = True,
         note: str = "") -> dict:
    name, quantity, phase = key
    row = {c: "" for c in COLUMNS}
    muscle, impairment, severity = SCENARIOS[name]
    row.update(scenario=name, muscle=muscle, impairment=impairment, severity=severity,
               quantity=quantity, phase=phase, unit=UNITS[quantity], n_starts=2,
               window="" if quantity == "speed" else "normal", walked=delta is not None,
               note=note)
    if delta is not None:
        intensity, sign = grade(delta, DEFAULT_THRESHOLDS[quantity])
        row.update(delta=delta, intensity=intensity, sign=sign, prediction_start=1,
                   n_walked=2, deltas=f"{delta:+.4g};{delta:+.4g}", n_equally_good=2,
                   robustness=1.0 if robust else 0.5, robust=robust)
    elif not note:
        row.update(walked=False, note="fell", n_walked=0)
    return row


def _scenario_rows(objectives: dict[str, float | None]) -> list[dict]:
    """Two starts per scenario; the prediction is start 1 with the given objective (None:
    no start walked, so no prediction)."""
    rows = []
    for name, objective in {"normal": 4.78, **objectives}.items():
        for start in (1, 2):
            walked = objective is not None
            row = {c: None for c in SUMMARY_COLUMNS}
            row.update(scenario=name, start=start, origin="normal", sigma0=0.1, seed=start,
                       is_prediction=walked and start == 1, walked_full_duration=walked,
                       objective=(objective if start == 1 else objective * 1.1)
                       if walked else 700.0, generations=10, stop_reason="plateau")
            rows.append(row)
    return rows


def _study(root: Path, deltas: dict | None = None, objectives: dict | None = None,
           robust: bool = True, fell: str | None = None, sensitivity: dict | None = None) -> Path:
    """A results folder: sensitivity/table2.csv, study/scenarios.csv and, if ``sensitivity``
    is given, scenarios/normal.h5 recording a config with that section."""
    deltas = _deltas() if deltas is None else deltas
    objectives = dict(objectives or {"hams_contracture_mild": 5.0, "gas_weakness_severe": 6.0})
    if fell is not None:
        objectives[fell] = None
    rows = [_row(k, None if k[0] == fell else d, robust)
                          for k, d in deltas.items()]
    (root / "sensitivity").mkdir(parents=True)
    (root / "study").mkdir()
    pd.DataFrame(rows, columns=list(COLUMNS)).to_csv(root / "sensitivity" / "table2.csv",
                                                     index=False, float_format="%.6g")
    write_scenario_table(_scenario_rows(objectives), root / "study" / "scenarios.csv",
                         root / "study" / "scenarios.md")
    if sensitivity is not None:
        cfg = validate_config({}, "test")
        cfg["sensitivity"] = {**cfg["sensitivity"], **sensitivity}
        (root / "scenarios").mkdir()
        write_result(root / "scenarios" / "normal.h5", "simulation", {}, {},
                     {"config": json.dumps(cfg), "seed": cfg["seed"], "git_revision": "x"})
    return root


def test_identical_studies_agree_everywhere(tmp_path: Path) -> None:
    a = _study(tmp_path / "a", sensitivity={})
    b = _study(tmp_path / "b", sensitivity={})
    report, cells = compare_studies(a, b)
    t = report["totals"]
    assert t["cells"] == N_CELLS == len(cells)
    assert t["same_sign_share"] == 1.0 and t["same_grade_share"] == 1.0
    assert t["identical"] == t["delta_equal"] == N_CELLS and report["all_identical"]
    assert t["opposite"] == 0 and t["robust_flips"]["total"] == 0
    assert report["scenarios"]["within"] == 2 and report["scenarios"]["required"] == 2
    assert report["met"] == {"same_sign_share": True, "no_robust_flip": True,
                             "objectives_within": True}
    assert report["settings"].startswith("the same in both")
    assert report["config_differences"] == []


def test_one_sign_flip_in_a_robust_cell_is_flagged(tmp_path: Path) -> None:
    deltas = _deltas()
    key = ("gas_weakness_severe", "knee_angle", "MS")  # -6 (-2) in A
    deltas_b = {**deltas, key: 2.5}  # +1 in B
    other = ("gas_weakness_severe", "knee_angle", "ES")  # +3 (+1) -> +6 (+2): same sign
    deltas_b[other] = 6.0
    report, cells = compare_studies(_study(tmp_path / "a", deltas),
                                    _study(tmp_path / "b", deltas_b))
    t = report["totals"]
    assert t["opposite"] == 1
    assert t["robust_flips"] == {"total": 1, "robust_in_a": 1, "robust_in_b": 1,
                                 "robust_in_both": 1}
    assert t["same_sign"] == N_CELLS - 1 and t["same_grade"] == N_CELLS - 2
    assert t["identical"] == N_CELLS - 2
    assert not report["met"]["no_robust_flip"] and not report["all_identical"]
    flipped = cells[cells["robust_flip"]]
    assert list(flipped[["scenario", "quantity", "phase"]].iloc[0]) == list(key)
    assert list(flipped[["shown_a", "shown_b", "agreement"]].iloc[0]) == ["-2", "+1", "opposite"]
    assert cells.set_index(["scenario", "quantity", "phase"]).loc[other, "agreement"] == \
        "same sign"


def test_a_flip_in_cells_robust_in_neither_run_is_not_a_robust_flip(tmp_path: Path) -> None:
    deltas = _deltas()
    key = ("hams_contracture_mild", "knee_moment", "ES")  # +0.05 (+1)
    report, cells = compare_studies(_study(tmp_path / "a", deltas, robust=False),
                                    _study(tmp_path / "b", {**deltas, key: -0.05},
                                           robust=False))
    assert report["totals"]["opposite"] == 1
    assert report["totals"]["robust_flips"]["total"] == 0 and report["met"]["no_robust_flip"]
    assert cells.loc[cells["opposite"], "shown_a"].iloc[0] == "+1\u2020"  # not robust: dagger


def test_a_scenario_that_fell_in_one_run_disagrees_in_all_its_cells(tmp_path: Path) -> None:
    report, cells = compare_studies(_study(tmp_path / "a"),
                                    _study(tmp_path / "b", fell="hams_contracture_mild"))
    t = report["totals"]
    assert t["graded_in_a_only"] == len(CELLS) and t["graded_in_b_only"] == 0
    assert t["same_sign"] == N_CELLS - len(CELLS)
    assert t["same_sign_share"] == pytest.approx(0.5)
    assert t["same_sign_share_of_graded"] == 1.0
    assert not report["met"]["same_sign_share"]
    lost = cells[cells["agreement"] == "graded in A only"]
    assert set(lost["scenario"]) == {"hams_contracture_mild"}
    assert set(lost["reason"]) == {"B: fell"} and set(lost["shown_b"]) == {"fell"}
    s = report["scenarios"]
    assert s["walked_in_a_only"] == ["hams_contracture_mild"] and s["within"] == 1
    row = next(r for r in s["rows"] if r["scenario"] == "hams_contracture_mild")
    assert row["prediction_b"] is None and not row["within"]
    # falling in both runs is the same mark in both: agreement, but none graded in both
    report, cells = compare_studies(_study(tmp_path / "c", fell="hams_contracture_mild"),
                                    _study(tmp_path / "d", fell="hams_contracture_mild"))
    assert report["totals"]["graded_in_neither"] == len(CELLS)
    assert report["totals"]["same_sign_share"] == 1.0


def test_objective_tolerance_boundary(tmp_path: Path) -> None:
    # |102 - 100| / 100 = 0.02 is within 0.02; 102.01 is not
    a = _study(tmp_path / "a", objectives={"hams_contracture_mild": 100.0,
                                            "gas_weakness_severe": 100.0})
    b = _study(tmp_path / "b", objectives={"hams_contracture_mild": 102.0,
                                            "gas_weakness_severe": 102.01})
    report, _ = compare_studies(a, b)
    rows = {r["scenario"]: r for r in report["scenarios"]["rows"]}
    assert rows["hams_contracture_mild"]["within"]
    assert not rows["gas_weakness_severe"]["within"]
    assert rows["gas_weakness_severe"]["relative_difference"] == pytest.approx(0.0201)
    assert report["scenarios"]["within"] == 1 and not report["met"]["objectives_within"]
    # the share: 16/18 of 2 scenarios needs both; 0.5 needs one
    assert report["targets"]["scenarios_required"] == 2
    report, _ = compare_studies(a, b, Targets(scenario_share=0.5))
    assert report["scenarios"]["required"] == 1 and report["met"]["objectives_within"]
    report, _ = compare_studies(a, b, Targets(objective_tolerance=0.03))
    assert report["scenarios"]["within"] == 2
    # the denominator is the smaller objective, whichever run has it
    assert relative_difference(102.0, 100.0) == relative_difference(100.0, 102.0) == 0.02
    assert Targets().required(18) == 16 and Targets().required(6) == 6


def test_mismatched_cell_sets_name_both_files(tmp_path: Path) -> None:
    deltas = _deltas()
    fewer = {k: d for k, d in deltas.items() if k != ("gas_weakness_severe", "speed", "all")}
    a, b = _study(tmp_path / "a", deltas), _study(tmp_path / "b", fewer)
    with pytest.raises(AgreementError) as err:
        compare_studies(a, b)
    text = str(err.value)
    assert str(a / "sensitivity" / "table2.csv") in text
    assert str(b / "sensitivity" / "table2.csv") in text
    assert "1 only in A, 0 only in B" in text and "gas_weakness_severe speed all" in text


def test_other_grading_thresholds_are_an_error(tmp_path: Path) -> None:
    a = _study(tmp_path / "a", sensitivity={})
    b = _study(tmp_path / "b", sensitivity={"knee_angle_deg": [3.0, 5.0, 10.0]})
    with pytest.raises(AgreementError, match=r"normal\.h5 and .*knee_angle_deg: \[2\.0, 5\.0, "
                                             r"10\.0\] against \[3\.0, 5\.0, 10\.0\]"):
        compare_studies(a, b)
    # a table graded with other thresholds than its run's config is caught too
    # (-0.5 deg is 0 by the default thresholds, -1 by these)
    other = {"knee_angle_deg": [0.4, 5.0, 10.0]}
    c = _study(tmp_path / "c", sensitivity=other)
    with pytest.raises(AgreementError, match=r"c/sensitivity/table2\.csv: cell "
                                             r"hams_contracture_mild knee_angle S is graded"):
        compare_studies(c, _study(tmp_path / "c2", sensitivity=other))
    # without the HDF5 provenance the settings are not checked, and the report says so
    report, _ = compare_studies(a, _study(tmp_path / "d"))
    assert report["settings"].startswith("not checked") and "d/scenarios/normal.h5" in \
        report["settings"]


def test_missing_files_and_other_scenarios_are_errors(tmp_path: Path) -> None:
    a = _study(tmp_path / "a")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(AgreementError, match=r"empty/sensitivity/table2\.csv: not found"):
        compare_studies(a, empty)
    b = _study(tmp_path / "b")
    (b / "study" / "scenarios.csv").unlink()
    with pytest.raises(AgreementError, match=r"b/study/scenarios\.csv: not found"):
        compare_studies(a, b)
    c = _study(tmp_path / "c")
    frame = pd.read_csv(c / "sensitivity" / "table2.csv").drop(columns=["robust"])
    frame.to_csv(c / "sensitivity" / "table2.csv", index=False)
    with pytest.raises(AgreementError, match=r"c/sensitivity/table2\.csv: missing column"):
        compare_studies(a, c)
    with pytest.raises(AgreementError, match="objective_tolerance"):
        Targets(objective_tolerance=-0.1)


def test_cli_prints_the_three_figures_first_and_writes_its_files(tmp_path: Path,
                                                                 capsys) -> None:
    deltas = _deltas()
    key = ("gas_weakness_severe", "knee_angle", "MS")
    a = _study(tmp_path / "a", deltas)
    b = _study(tmp_path / "b", {**deltas, key: 2.5})
    out = tmp_path / "out"
    assert main(["compare-studies", str(a), str(b), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    figures = [line for line in text.splitlines() if line[:3] in ("1. ", "2. ", "3. ")]
    assert figures[0].startswith(f"1. same sign: {N_CELLS - 1} of {N_CELLS} cells")
    assert figures[1].startswith("2. robust cells that flip sign (+ against -): 1")
    assert figures[2].startswith("3. predictions within 2 % in objective: 2 of 2")
    assert text.index("## Predictions per scenario") < text.index("## Cells not the same")
    assert "| gas_weakness_severe | knee_angle | MS | -2 | +1 | opposite |" in text
    saved = json.loads((out / "agreement.json").read_text())
    assert saved["totals"]["robust_flips"]["total"] == 1
    assert (out / "agreement.md").read_text().startswith("# Agreement of two runs")
    assert len(pd.read_csv(out / "cells.csv")) == N_CELLS
    assert main(["compare-studies", str(a), str(a), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["all_identical"] is True
    assert main(["compare-studies", str(a), str(tmp_path / "nowhere")]) == 2
    assert "nowhere: not a directory" in capsys.readouterr().err
