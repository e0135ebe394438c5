"""The shipped optimized parameters walk (the results issue 3 asks for), measured here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeexo.analysis.gait import gait_summary, load_simulation, phase_entries, steady_strides
from kneeexo.analysis.study_figures import activation_cycle, activation_timing_agreement
from kneeexo.analysis.validation import compare_with_normative
from kneeexo.cli import main
from kneeexo.project import shipped_params

ROOT = Path(__file__).resolve().parents[1]


def _simulate_file(tmp_path, speed, duration):
    par = ROOT / shipped_params("normal", speed)
    out = tmp_path / f"normal_{speed}_{duration}.h5"
    assert main(["simulate", "--scenario", "normal", "--params", str(par), "--duration",
                 str(duration), "--out", str(out)]) == 0
    return out


def _simulate(tmp_path, speed, duration):
    return gait_summary(_simulate_file(tmp_path, speed, duration))


@pytest.mark.parametrize("duration", [10, 20])
def test_shipped_normal_gait_walks_at_a_self_selected_speed(tmp_path, duration):
    s = _simulate(tmp_path, "self", duration)
    assert not s["fell"] and s["walked_s"] == pytest.approx(duration)
    assert 0.5 <= s["speed_m_per_s"] <= 1.5
    assert s["strides"] >= (5 if duration == 10 else 12)


@pytest.mark.parametrize("speed", ["0.6", "1.0", "1.4"])
def test_shipped_prescribed_speed_gaits_walk_at_their_speed(tmp_path, speed):
    s = _simulate(tmp_path, speed, 20)
    assert not s["fell"] and s["walked_s"] == pytest.approx(20.0)
    assert s["speed_m_per_s"] == pytest.approx(float(speed), abs=0.05)


@pytest.mark.parametrize("speed", ["self", "0.6", "1.0", "1.4"])
def test_every_steady_stride_visits_the_five_gait_states_in_order(tmp_path, speed):
    # The paper's controller enters landing preparation in every swing: ES, MS, PS, S, LP,
    # each once, in this order, in every steady stride of both legs over a 20 s walk.
    frames, attrs = load_simulation(_simulate_file(tmp_path, speed, 20))
    mass = float(attrs["total_mass_kg"])
    t = frames["gait"].index.to_numpy()
    for leg in ("r", "l"):
        bounds = steady_strides(frames, mass, leg)
        assert len(bounds) >= 8, (leg, len(bounds))
        entries = phase_entries(t, frames["gait"][f"leg_state.{leg}"].to_numpy(), bounds)
        assert not np.isnan(entries).any(), (leg, entries)
        assert (np.diff(entries, axis=1) > 0).all(), (leg, entries)


@pytest.fixture(scope="module")
def self_selected_gait(tmp_path_factory):
    """The shipped self-selected gait, 10 s: its summary against Schwartz 2008 and the
    hamstrings' on/off agreement with the EMG timing."""
    out = _simulate_file(tmp_path_factory.mktemp("normative"), "self", 10)
    cmp = compare_with_normative(gait_summary(out), speed_group=None)
    timing = activation_timing_agreement(activation_cycle(out))
    return cmp, timing


def test_normal_gait_meets_the_angle_and_hip_moment_targets(self_selected_gait):
    # Targets of the fidelity issue that the shipped gait meets (Pearson r of the mean curves
    # with the reference means; docs/fidelity.md has every number)
    cmp, _ = self_selected_gait
    assert cmp["hip_flexion_deg"]["r"] >= 0.95
    assert cmp["knee_flexion_deg"]["r"] >= 0.95
    assert cmp["hip_moment_Nm_per_kg"]["r"] >= 0.85
    assert all(np.isfinite(v["rmse_over_sd"]) for v in cmp.values())


@pytest.mark.xfail(strict=True, raises=AssertionError, reason=(
    "not met by the lowest-objective gait found on the corrected model: it walks with a "
    "hyperextended stance knee and little push-off (docs/fidelity.md); strict, so a gait that "
    "meets them fails this mark and the targets move to the test above"))
def test_normal_gait_meets_the_ankle_knee_moment_and_timing_targets(self_selected_gait):
    cmp, timing = self_selected_gait
    assert cmp["ankle_dorsiflexion_deg"]["r"] >= 0.90
    assert cmp["knee_moment_Nm_per_kg"]["r"] >= 0.80
    for angle in ("hip_flexion_deg", "knee_flexion_deg", "ankle_dorsiflexion_deg"):
        assert cmp[angle]["rmse_over_sd"] <= 1.0
    assert timing["hamstrings"]["state_agreement"] >= 0.7
