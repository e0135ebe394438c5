"""The shipped optimized parameters walk (the results issue 3 asks for), measured here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from kneeexo.analysis.gait import gait_summary
from kneeexo.analysis.validation import compare_with_normative
from kneeexo.cli import main, shipped_params

ROOT = Path(__file__).resolve().parents[1]


def _simulate(tmp_path, speed, duration):
    par = ROOT / shipped_params("normal", speed)
    out = tmp_path / f"normal_{speed}_{duration}.h5"
    assert main(["simulate", "--scenario", "normal", "--params", str(par), "--duration",
                 str(duration), "--out", str(out)]) == 0
    return gait_summary(out)


@pytest.mark.parametrize("duration", [10, 20])
def test_shipped_normal_gait_walks_at_a_self_selected_speed(tmp_path, duration):
    s = _simulate(tmp_path, "self", duration)
    assert not s["fell"] and s["walked_s"] == pytest.approx(duration)
    assert 0.5 <= s["speed_m_per_s"] <= 1.5
    assert s["strides"] >= (5 if duration == 10 else 12)


@pytest.mark.parametrize("speed", ["0.6", "1.0", "1.4"])
def test_shipped_prescribed_speed_gaits_walk_at_their_speed(tmp_path, speed):
    s = _simulate(tmp_path, speed, 10)
    assert not s["fell"]
    assert s["speed_m_per_s"] == pytest.approx(float(speed), abs=0.05)


def test_normal_gait_angles_correlate_with_schwartz_2008(tmp_path):
    s = _simulate(tmp_path, "self", 10)
    cmp = compare_with_normative(s, speed_group=None)
    # the thresholds (Pearson r of the mean curves with the reference means)
    assert cmp["hip_flexion_deg"]["r"] >= 0.8
    assert cmp["knee_flexion_deg"]["r"] >= 0.8
    assert cmp["ankle_dorsiflexion_deg"]["r"] >= 0.6
    assert cmp["knee_moment_Nm_per_kg"]["r"] >= 0.6
    assert all(np.isfinite(v["rmse_over_sd"]) for v in cmp.values())
