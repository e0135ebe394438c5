"""Tests of kneeexo.analysis.study_figures (the study's Figs. 8, 9 and 11).

Inputs are real simulations: 5 s of the shipped normal gait and 2 s of GAS weakness (mild)
driven by the normal controller, which falls within its first second. Summaries that must
show a case the real runs do not (a run that fell after steady strides) are the real normal
summary with one field changed.
"""

from __future__ import annotations

import copy
import math
import re
from pathlib import Path

import numpy as np
import pytest

from kneeexo.analysis.gait import SUMMARY_CURVES, gait_summary
from kneeexo.analysis.study_figures import (
    EMG_REFERENCES,
    STUDY_MUSCLES,
    activation_cycle,
    activation_timing_agreement,
    plot_activation_vs_emg,
    plot_impairment_curves,
)
from kneeexo.cli import main
from kneeexo.data import emg_onoff, normative_emg
from kneeexo.scenarios import ABBREVIATIONS, SEVERITIES

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "config" / "model" / "ong2019.yaml"
NORMAL_PARAMS = ROOT / "config" / "params" / "normal_self.par"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def _simulate(out: Path, scenario: str, duration_s: float) -> Path:
    code = main(["simulate", "--scenario", scenario, "--params", str(NORMAL_PARAMS),
                 "--model", str(MODEL), "--duration", str(duration_s), "--out", str(out)])
    assert code == 0
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    tmp = tmp_path_factory.mktemp("study_figures")
    return {
        # 5 s: strides start counting at 2 s, so at ~1.1 s per stride about two are steady
        "normal": _simulate(tmp / "normal.h5", "normal", 5.0),
        "fell": _simulate(tmp / "gas_weakness_mild.h5", "gas_weakness_mild", 2.0),
    }


@pytest.fixture(scope="module")
def normal_summary(runs) -> dict:
    summary = gait_summary(runs["normal"])
    assert not summary["fell"] and summary["strides"] >= 1  # the premise of these tests
    return summary


@pytest.fixture(scope="module")
def fell_summary(runs) -> dict:
    summary = gait_summary(runs["fell"])
    assert summary["fell"] and summary["strides"] == 0  # the premise of these tests
    return summary


def _study(normal: dict, impairment: str, **special: dict) -> dict[str, dict]:
    """normal plus every scenario of ``impairment`` (the normal summary unless given)."""
    summaries = {"normal": normal}
    for muscle in STUDY_MUSCLES:
        for severity in SEVERITIES:
            name = f"{ABBREVIATIONS[muscle]}_{impairment}_{severity}"
            summaries[name] = special.get(name, normal)
    return summaries


def _check_files(paths: list[Path], stem: Path) -> str:
    assert paths == [stem.with_name(stem.name + ".png"), stem.with_name(stem.name + ".svg")]
    png, svg = paths
    assert png.read_bytes()[:8] == PNG_MAGIC and png.stat().st_size > 10_000
    text = svg.read_text(encoding="utf-8")
    assert "<svg" in text and text.rstrip().endswith("</svg>")
    # atomic writes leave no temporary files behind
    assert not list(stem.parent.glob(".*.tmp"))
    return text


# --------------------------------------------------------------------------------------------
# Figs. 8 and 9


def test_knee_moment_convention_matches_schwartz() -> None:
    # The figures overlay the summaries' knee moment on Schwartz's without a sign change; that
    # needs the summary to be +net(knee_angle) (OpenSim knee_angle + = extension), i.e.
    # extension positive as in kneeexo/data/gait/PROVENANCE.md.
    group, prefix, coordinate, factor = SUMMARY_CURVES["knee_moment_Nm_per_kg"]
    assert (group, coordinate, factor) == ("moments", "knee_angle", 1.0)
    assert SUMMARY_CURVES["knee_flexion_deg"][3] < 0  # flexion positive, as in Schwartz


@pytest.mark.parametrize("impairment", ["contracture", "weakness"])
def test_impairment_figure_is_written(tmp_path, normal_summary, impairment) -> None:
    stem = tmp_path / "figs" / f"fig_{impairment}"
    svg = _check_files(plot_impairment_curves(_study(normal_summary, impairment), impairment,
                                              stem), stem)
    for label in ("HAMS", "GAS", "BFSH", "Knee angle", "Knee moment", "Schwartz 2008 free"):
        assert label in svg
    # the normal gait's phases are marked
    for name, window in normal_summary["phase_windows"].items():
        if window is not None:
            assert f">{name}<" in svg
    # every scenario walked: nothing dashed, nothing listed as without strides
    assert "stroke-dasharray" not in svg
    assert "(fell)" not in svg and "no steady stride" not in svg


def test_fell_and_strideless_scenarios_are_marked(tmp_path, normal_summary, fell_summary):
    # a run that fell after steady strides: dashed, "(fell)" in the legend
    fell_with_curves = {**copy.deepcopy(normal_summary), "fell": True}
    stem = tmp_path / "fell_with_curves"
    summaries = _study(normal_summary, "weakness", hams_weakness_severe=fell_with_curves)
    svg = _check_files(plot_impairment_curves(summaries, "weakness", stem), stem)
    assert "severe (fell)" in svg and "stroke-dasharray" in svg
    assert "no steady stride" not in svg

    # the real fall without a steady stride: named in the panels, and in the legend
    stem = tmp_path / "fell_without_curves"
    summaries = _study(normal_summary, "weakness", gas_weakness_mild=fell_summary)
    svg = _check_files(plot_impairment_curves(summaries, "weakness", stem), stem)
    assert "no steady stride:" in svg and "mild (fell)" in svg
    assert "mild (no steady stride)" in svg


def test_missing_scenario_is_a_key_error(tmp_path, normal_summary) -> None:
    summaries = _study(normal_summary, "contracture")
    del summaries["bfsh_contracture_severe"]
    with pytest.raises(KeyError, match="bfsh_contracture_severe"):
        plot_impairment_curves(summaries, "contracture", tmp_path / "x")
    with pytest.raises(KeyError, match="'normal'"):
        plot_impairment_curves({k: v for k, v in summaries.items() if k != "normal"},
                               "contracture", tmp_path / "x")
    with pytest.raises(ValueError, match="impairment"):
        plot_impairment_curves(summaries, "spasticity", tmp_path / "x")
    assert not list(tmp_path.iterdir())  # nothing written on error


# --------------------------------------------------------------------------------------------
# Fig. 11


def test_activation_cycle_uses_gait_summary_strides(runs, normal_summary) -> None:
    cycle = activation_cycle(runs["normal"], STUDY_MUSCLES)
    assert cycle["strides"] == normal_summary["strides"]
    assert cycle["phase_windows"] == normal_summary["phase_windows"]
    assert cycle["gait_cycle_pct"] == normal_summary["gait_cycle_pct"]
    for muscle in STUDY_MUSCLES:
        mean = np.asarray(cycle["mean"][muscle])
        assert mean.shape == (101,) and np.all(np.isfinite(mean))
        assert mean.min() >= 0.0 and mean.max() <= 1.0
        assert np.all(np.asarray(cycle["sd"][muscle]) >= 0.0)
    with pytest.raises(KeyError, match="quadriceps"):
        activation_cycle(runs["normal"], ["quadriceps"])


def test_activation_cycle_of_a_fall(runs, fell_summary) -> None:
    cycle = activation_cycle(runs["fell"])
    assert cycle["strides"] == fell_summary["strides"] == 0
    assert all(cycle["mean"][m] == [] for m in STUDY_MUSCLES)
    agreement = activation_timing_agreement(cycle)
    assert all(agreement[m]["state_agreement"] is None for m in STUDY_MUSCLES)


def test_reference_tables() -> None:
    emg = normative_emg("free")
    assert len(emg) == 51 and emg["gait_cycle_pct"].iloc[-1] == 100
    for columns, code in EMG_REFERENCES.values():
        assert all(f"{c}_mean" in emg and f"{c}_sd" in emg for c in columns)
        assert emg_onoff(code)
    # the values PROVENANCE.md quotes for these codes
    assert emg_onoff("GASTRO") == [(9.0, 54.0)]
    assert emg_onoff("BICFEM") == [(0.0, 7.0), (83.0, 100.0)]
    with pytest.raises(KeyError, match="BFSH"):
        emg_onoff("BFSH")


def test_agreement_measure_on_known_inputs() -> None:
    # An activation that is exactly "on" during GASTRO's burst and shaped like the EMG mean
    # must score perfect timing; its reverse must score none.
    pct = np.linspace(0.0, 100.0, 101)
    on, off = emg_onoff("GASTRO")[0]
    burst = ((pct >= on) & (pct <= off)).astype(float)
    envelope = np.interp(pct, normative_emg()["gait_cycle_pct"],
                         normative_emg()["medial_gastrocnemius_mean"])
    for activation, expected in ((0.1 + 0.8 * burst, 1.0), (0.9 - 0.8 * burst, 0.0)):
        a = activation_timing_agreement({"gait_cycle_pct": pct.tolist(),
                                         "mean": {"gastroc": activation.tolist()}})["gastroc"]
        assert a["state_agreement"] == expected
        assert a["emg_covered"] == expected
    a = activation_timing_agreement({"gait_cycle_pct": pct.tolist(),
                                     "mean": {"gastroc": envelope.tolist()}})["gastroc"]
    assert a["pearson_r"]["medial_gastrocnemius"] == pytest.approx(1.0, abs=1e-3)


def test_activation_vs_emg_on_the_normal_gait(tmp_path, runs) -> None:
    agreement = activation_timing_agreement(activation_cycle(runs["normal"]))
    assert set(agreement) == set(STUDY_MUSCLES)
    for entry in agreement.values():
        for key in ("on_within_emg", "emg_covered", "state_agreement"):
            assert math.isfinite(entry[key]) and 0.0 <= entry[key] <= 1.0
        assert 0.0 < entry["on_pct"] <= 100.0 and 0.0 < entry["emg_on_pct"] <= 100.0
        for r in entry["pearson_r"].values():
            assert math.isfinite(r) and -1.0 <= r <= 1.0

    stem = tmp_path / "fig11"
    svg = _check_files(plot_activation_vs_emg(runs["normal"], stem), stem)
    for label in ("HAMS", "GAS", "BFSH", "HAMSTR", "GASTRO", "BICFEM", "lateral hamstrings",
                  "medial gastrocnemius"):
        assert label in svg
    # the panel titles carry the measured r
    r = agreement["gastroc"]["pearson_r"]["medial_gastrocnemius"]
    assert re.search(rf"medial gastrocnemius {r:.2f}", svg)


def test_activation_vs_emg_of_a_fall(tmp_path, runs) -> None:
    stem = tmp_path / "fig11_fell"
    svg = _check_files(plot_activation_vs_emg(runs["fell"], stem), stem)
    assert svg.count("no steady stride") == len(STUDY_MUSCLES)
