"""Tests of kneeexo.analysis: heel strikes, strides, normalization, signs, phases, validation,
figures. Inputs are synthetic frames with known events and curves (no simulation needed)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from kneeexo.analysis import (
    STATE_NAMES,
    compare_with_normative,
    gait_summary,
    heel_strikes,
    load_simulation,
    normalize_stride,
    phase_entries,
    phase_windows,
    speed_group_for,
    strides,
)
from kneeexo.analysis.figures import plot_gait_vs_normative
from kneeexo.analysis.validation import QUANTITIES
from kneeexo.data import STANDARD_GRAVITY, normative_gait
from kneeexo.io import write_result

HZ = 100  # samples per second, as kneeexo.sim.run records by default
MASS = 10.0  # kg
LEGS = ("r", "l")
COORDS = ("hip_flexion", "knee_angle", "ankle_angle")
# right heel strikes [s]: two strides before 2 s (transient), one 1.5 s stride (not steady)
STRIKES = (0.5, 1.5, 2.5, 3.5, 4.5, 5.5, 7.0, 8.0, 9.0)
STEADY = ((2.5, 3.5), (3.5, 4.5), (4.5, 5.5), (7.0, 8.0), (8.0, 9.0))
END_S = 9.5
# scripted controller states: entry fraction of the stride for ES, MS, PS, S, LP
STATE_ENTRY = (0.0, 0.1, 0.4, 0.6, 0.85)
STANCE = 0.6  # fraction of the stride with the foot loaded
SPEED = 1.2  # m/s


def _frames(signals: dict[str, np.ndarray], t: np.ndarray) -> dict[str, pd.DataFrame]:
    """Frames shaped like kneeexo.sim.output.read_simulation's from '<group>/<dataset.col>'."""
    groups: dict[str, dict[str, np.ndarray]] = {}
    for key, values in signals.items():
        group, column = key.split("/")
        groups.setdefault(group, {})[column] = values
    return {g: pd.DataFrame(cols, index=pd.Index(t, name="time")) for g, cols in groups.items()}


def _constant_frames(values: dict[str, float], duration_s: float = END_S) -> dict:
    """Constant signals with the right leg striking at STRIKES (fy jumps from 0 to body weight)."""
    t = np.arange(int(round(duration_s * HZ)) + 1) / HZ
    n = len(t)
    fy = np.zeros(n)
    for ts in STRIKES:
        i = int(round(ts * HZ))
        fy[i : i + int(STANCE * HZ)] = MASS * STANDARD_GRAVITY
    signals = {
        "grf/fy.r": fy,
        "grf/fy.l": np.zeros(n),
        "com/position.x": SPEED * t,
        "gait/leg_state.r": np.zeros(n, np.int64),
        "gait/leg_state.l": np.zeros(n, np.int64),
    }
    for group, prefix in (("coordinates", "q"), ("moments", "net")):
        for leg in LEGS:
            for c in COORDS:
                value = values.get(f"{prefix}.{c}", 0.0)
                signals[f"{group}/{prefix}.{c}_{leg}"] = np.full(n, value)
    return _frames(signals, t)


ATTRS = {"total_mass_kg": MASS, "status": 0, "status_name": "completed", "simulated_s": END_S}


@pytest.fixture(scope="module")
def periodic():
    """Right leg: per-stride hip amplitude a_k * sin(2 pi phase), scripted states and GRF.

    Strikes lie on samples and the GRF sample at each strike equals the 0.1 BW threshold
    exactly, so the interpolated strike time is the sample time and every normalized point
    of a 1 s stride is a sample: the mean curve must come back to rounding error.
    """
    t = np.arange(int(round(END_S * HZ)) + 1) / HZ
    n = len(t)
    threshold = 0.1 * (MASS * STANDARD_GRAVITY)  # the same expression as heel_strikes
    fy = np.zeros(n)
    hip = np.full(n, 0.7)  # outside the strides: a value the steady mean must not see
    state = np.full(n, 4, np.int64)
    com_x = SPEED * t
    amplitude = {}
    bounds = [int(round(s * HZ)) for s in STRIKES] + [n - 1]
    for k, (i0, i1) in enumerate(zip(bounds[:-1], bounds[1:], strict=True)):
        length = i1 - i0
        j = np.arange(length)
        phase = j / length
        amplitude[STRIKES[k]] = a = 0.2 + 0.05 * k
        hip[i0:i1] = a * np.sin(2 * np.pi * phase)
        com_x[i0:i1] += 0.01 * np.sin(2 * np.pi * phase)  # zero at the strikes
        fy[i0] = threshold
        fy[i0 + 1 : i0 + int(STANCE * length)] = MASS * STANDARD_GRAVITY
        for code, entry in enumerate(STATE_ENTRY):
            state[i0 + int(round(entry * length)) : i1] = code
    signals = {
        "grf/fy.r": fy,
        "grf/fy.l": np.zeros(n),
        "com/position.x": com_x,
        "gait/leg_state.r": state,
        "gait/leg_state.l": np.full(n, -1, np.int64),
    }
    for group, prefix in (("coordinates", "q"), ("moments", "net")):
        for leg in LEGS:
            for c in COORDS:
                signals[f"{group}/{prefix}.{c}_{leg}"] = np.zeros(n)
    signals["coordinates/q.hip_flexion_r"] = hip
    return _frames(signals, t), amplitude


# --------------------------------------------------------------------------------------------
# heel strikes


def test_heel_strikes_of_a_smooth_grf_within_one_sample() -> None:
    bw, stance, peak = 700.0, 0.62, 1.2
    contacts = np.array([0.2137, 1.3391, 2.4402, 3.5555])  # between samples
    t = np.arange(0, 4.5, 1 / HZ)
    fy = np.zeros_like(t)
    for tc in contacts:
        on = (t >= tc) & (t <= tc + stance)
        fy[on] = peak * bw * np.sin(np.pi * (t[on] - tc) / stance)
    found = heel_strikes(t, fy, body_weight_N=bw)
    # the force reaches 0.1 BW at tc + stance/pi * asin(0.1 / peak)
    expected = contacts + stance / np.pi * math.asin(0.1 / peak)
    assert len(found) == len(expected)
    assert np.all(np.abs(found - expected) < 1 / HZ)
    np.testing.assert_allclose(heel_strikes(t, fy, threshold_N=70.0), found)
    with pytest.raises(ValueError, match="threshold_N or body_weight_N"):
        heel_strikes(t, fy)


def test_heel_strikes_interpolate_between_samples_and_ignore_a_loaded_start() -> None:
    t = np.array([0.0, 0.01, 0.02, 0.03, 0.04, 0.05])
    fy = np.array([50.0, 0.0, 0.0, 40.0, 200.0, 200.0])  # loaded at t = 0: not a strike
    np.testing.assert_allclose(heel_strikes(t, fy, 100.0, min_unloaded_s=0.0),
                               [0.03 + 0.01 * 60 / 160])


def test_minimum_interval_between_strikes() -> None:
    t = np.arange(300) / HZ
    fy = np.zeros_like(t)
    for tc in (0.5, 1.6):
        fy[(t >= tc) & (t < tc + 0.6)] = 500.0
        # chatter: the heel bounces off 30 ms and 80 ms after the strike
        fy[(t >= tc + 0.03) & (t < tc + 0.05)] = 0.0
        fy[(t >= tc + 0.08) & (t < tc + 0.09)] = 0.0
    assert len(heel_strikes(t, fy, 50.0, min_interval_s=0.0, min_unloaded_s=0.0)) == 6
    found = heel_strikes(t, fy, 50.0, min_unloaded_s=0.0)
    assert len(found) == 2
    assert np.all(np.abs(found - [0.5, 1.6]) < 1 / HZ)
    assert np.all(np.diff(found) >= 0.1)
    # a real second contact 120 ms after the first counts, one 80 ms after it does not
    for second, counted in ((0.62, 2), (0.58, 1)):
        fy2 = np.zeros_like(t)
        fy2[(t >= 0.5) & (t < 0.55)] = 500.0
        fy2[(t >= second) & (t < 0.9)] = 500.0
        assert len(heel_strikes(t, fy2, 50.0, min_unloaded_s=0.0)) == counted


def test_a_strike_needs_a_swing_before_it() -> None:
    """A contact bounce (foot unloaded for 0.15 s) is not a strike; a 0.25 s swing is."""
    t = np.arange(400) / HZ
    for gap, counted in ((0.15, 1), (0.25, 2)):
        fy = np.zeros_like(t)
        fy[(t >= 0.5) & (t < 1.0)] = 500.0
        fy[(t >= 1.0 + gap) & (t < 1.8)] = 500.0
        assert len(heel_strikes(t, fy, 50.0)) == counted, gap


# --------------------------------------------------------------------------------------------
# strides and normalization


def test_strides_skip_the_transient_and_irregular_durations() -> None:
    got = strides(np.array(STRIKES))
    np.testing.assert_allclose(got, STEADY)
    assert strides(np.array(STRIKES), skip_s=0.0).shape == (7, 2)
    assert strides(np.array(STRIKES), max_deviation=0.6).shape == (6, 2)  # keeps 5.5 -> 7.0
    assert strides(np.array([2.5])).shape == (0, 2)
    assert strides(np.array([0.5, 1.5])).shape == (0, 2)  # all before skip_s


def test_normalize_stride() -> None:
    t = np.linspace(0.0, 2.0, 201)
    y = 3.0 * t - 1.0  # linear: interpolation is exact wherever the stride falls
    got = normalize_stride(t, y, 0.505, 1.505)
    np.testing.assert_allclose(got, 3.0 * np.linspace(0.505, 1.505, 101) - 1.0, atol=1e-12)
    assert len(normalize_stride(t, y, 0.0, 1.0, n=51)) == 51
    with pytest.raises(ValueError, match="not inside"):
        normalize_stride(t, y, 1.5, 2.5)


def test_mean_curve_over_steady_strides_is_recovered(periodic) -> None:
    frames, amplitude = periodic
    summary = gait_summary(frames, "r", attrs=ATTRS)
    assert summary["strides"] == len(STEADY)
    mean_amplitude = np.mean([amplitude[t0] for t0, _ in STEADY])
    expected = np.degrees(mean_amplitude * np.sin(2 * np.pi * np.linspace(0, 1, 101)))
    np.testing.assert_allclose(summary["hip_flexion_deg"], expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(summary["gait_cycle_pct"], np.arange(101.0))
    assert summary["speed_m_per_s"] == pytest.approx(SPEED, abs=1e-9)
    assert summary["stride_duration_s"] == pytest.approx(1.0, abs=1e-12)
    assert summary["cadence_steps_per_min"] == pytest.approx(120.0, abs=1e-9)
    assert summary["walked_s"] == END_S and summary["fell"] is False


# --------------------------------------------------------------------------------------------
# sign conventions


def test_sign_conventions() -> None:
    frames = _constant_frames(
        {
            "q.hip_flexion": 0.2,
            "q.knee_angle": -0.3,
            "q.ankle_angle": 0.1,
            "net.hip_flexion": -5.0,
            "net.knee_angle": 10.0,
            "net.ankle_angle": 2.0,
        }
    )
    s = gait_summary(frames, "r", attrs=ATTRS)
    assert s["strides"] == len(STEADY)
    checks = {
        "hip_flexion_deg": math.degrees(0.2),
        "knee_flexion_deg": math.degrees(0.3),  # knee_angle -0.3 rad: flexion is positive
        "ankle_dorsiflexion_deg": math.degrees(0.1),
        "hip_moment_Nm_per_kg": 0.5,  # flexion-direction -5 N*m = extension moment +0.5 N*m/kg
        "knee_moment_Nm_per_kg": 1.0,  # +10 N*m on knee_angle (extension) / 10 kg
        "ankle_moment_Nm_per_kg": -0.2,  # +2 N*m dorsiflexion = -0.2 plantarflexion-positive
    }
    for key, value in checks.items():
        np.testing.assert_allclose(s[key], value, rtol=1e-12, err_msg=key)
        assert len(s[key]) == 101


def test_summary_keys_json_and_no_strides() -> None:
    frames = _constant_frames({}, duration_s=END_S)
    s = gait_summary(frames, "r", attrs={**ATTRS, "status": 1, "status_name": "fell"})
    assert set(s) == {
        "speed_m_per_s", "walked_s", "fell", "strides", "gait_cycle_pct", "hip_flexion_deg",
        "knee_flexion_deg", "ankle_dorsiflexion_deg", "hip_moment_Nm_per_kg",
        "knee_moment_Nm_per_kg", "ankle_moment_Nm_per_kg", "phase_windows",
        "stride_duration_s", "cadence_steps_per_min",
    }
    assert s["fell"] is True
    json.dumps(s, allow_nan=False)

    # left leg: no strikes at all -> no strides, speed over the whole run, empty curves
    empty = gait_summary(frames, "l", attrs=ATTRS)
    assert empty["strides"] == 0 and empty["hip_flexion_deg"] == []
    assert empty["speed_m_per_s"] == pytest.approx(SPEED)
    assert empty["stride_duration_s"] is None and empty["cadence_steps_per_min"] is None
    assert empty["phase_windows"] == dict.fromkeys(STATE_NAMES)
    assert len(empty["gait_cycle_pct"]) == 101
    json.dumps(empty, allow_nan=False)
    with pytest.raises(ValueError, match="attrs"):
        gait_summary(frames, "r")


def test_strides_with_nan_samples_are_dropped() -> None:
    frames = _constant_frames({"q.knee_angle": -0.3})
    frames["coordinates"].loc[4.0, "q.knee_angle_r"] = np.nan  # inside stride 3.5 -> 4.5
    s = gait_summary(frames, "r", attrs=ATTRS)
    assert s["strides"] == len(STEADY) - 1
    json.dumps(s, allow_nan=False)


def test_summary_from_an_hdf5_file(tmp_path: Path, periodic) -> None:
    frames, _ = periodic
    groups = {}
    for group, frame in frames.items():
        datasets = {"time": (frame.index.to_numpy(), {"unit": "s", "description": "time"})}
        stems = sorted({c.split(".")[0] for c in frame.columns})
        for stem in stems:
            cols = [c for c in frame.columns if c.startswith(stem + ".")]
            datasets[stem] = (
                frame[cols].to_numpy(),
                {"unit": "1", "description": stem, "columns": [c.split(".", 1)[1] for c in cols]},
            )
        groups[group] = datasets
    path = tmp_path / "walk.h5"
    write_result(path, "simulation", groups, ATTRS, {"seed": 1})
    loaded, attrs = load_simulation(path)
    assert attrs["total_mass_kg"] == MASS
    from_file = gait_summary(path)
    assert from_file == gait_summary(frames, attrs=ATTRS)

    from kneeexo.sim.output import read_simulation  # the reader the brief names

    assert gait_summary(read_simulation(path), attrs=attrs) == from_file
    other = tmp_path / "other.h5"
    write_result(other, "exo", groups, ATTRS, {"seed": 1})
    with pytest.raises(ValueError, match="expected a simulation"):
        gait_summary(other)


# --------------------------------------------------------------------------------------------
# controller phases


def test_state_names_match_the_controller() -> None:
    from kneeexo.control.arrays import STATE_NAMES as CONTROLLER_STATE_NAMES

    assert STATE_NAMES == CONTROLLER_STATE_NAMES


def test_phase_windows_of_scripted_states(periodic) -> None:
    frames, _ = periodic
    windows = gait_summary(frames, attrs=ATTRS)["phase_windows"]
    expected = [100 * e for e in STATE_ENTRY] + [100.0]
    for code, name in enumerate(STATE_NAMES):
        np.testing.assert_allclose(windows[name], expected[code : code + 2], atol=1e-9)


def test_phase_entries_lead_and_skipped_states() -> None:
    t = np.arange(300) / 100  # correctly rounded, so t >= 0.99 switches at sample 99
    s = np.full(len(t), 4)  # LP
    # stride 1 [1.0, 2.0): ES one sample early, MS, PS, S, LP
    s[t >= 0.99] = 0
    s[t >= 1.2] = 1
    s[t >= 1.45] = 2
    s[t >= 1.6] = 3
    s[t >= 1.85] = 4
    # stride 2 [2.0, 3.0): ES on time, straight to PS (no MS), S, never LP: S -> ES
    s[t >= 2.0] = 0
    s[t >= 2.3] = 2
    s[t >= 2.6] = 3
    s[t >= 2.98] = 0  # next stance starts early: inside the 5 % lead of the next stride only
    entries = phase_entries(t, s, np.array([[1.0, 2.0], [2.0, 3.0]]))
    np.testing.assert_allclose(entries[0], [-1.0, 20.0, 45.0, 60.0, 85.0], atol=1e-9)
    np.testing.assert_allclose(entries[1, [0, 2, 3]], [0.0, 30.0, 60.0], atol=1e-9)
    assert np.isnan(entries[1, 1]) and np.isnan(entries[1, 4])
    w = phase_windows(entries)
    np.testing.assert_allclose(w["ES"], [-0.5, 25.0])  # stride 2 ES runs until PS at 30 %
    np.testing.assert_allclose(w["MS"], [20.0, 45.0])
    np.testing.assert_allclose(w["PS"], [37.5, 60.0])
    np.testing.assert_allclose(w["S"], [60.0, 92.5])  # stride 2 S runs to 100 %
    np.testing.assert_allclose(w["LP"], [85.0, 100.0])
    assert phase_windows(np.empty((0, 5))) == dict.fromkeys(STATE_NAMES)


# --------------------------------------------------------------------------------------------
# validation


def _summary_from_reference(group: str = "free", sign: float = 1.0, offset: float = 0.0) -> dict:
    ref = normative_gait(group)
    pct = np.arange(101.0)
    s = {"gait_cycle_pct": pct.tolist(), "speed_m_per_s": 1.28, "strides": 5}
    for name in QUANTITIES:
        mean = np.interp(pct, ref["gait_cycle_pct"], ref[f"{name}_mean"])
        s[name] = (sign * mean + offset * ref[f"{name}_sd"].mean()).tolist()
    return s


def test_compare_with_normative_against_itself_and_its_negative() -> None:
    same = compare_with_normative(_summary_from_reference())
    assert set(same) == set(QUANTITIES)
    for name, m in same.items():
        assert m["r"] == pytest.approx(1.0, abs=1e-12), name
        assert m["rmse"] == pytest.approx(0.0, abs=1e-12), name
        assert m["speed_group"] == "free"
    negative = compare_with_normative(_summary_from_reference(sign=-1.0))
    for name, m in negative.items():
        assert m["r"] == pytest.approx(-1.0, abs=1e-12), name
    shifted = compare_with_normative(_summary_from_reference(offset=1.0))
    for name, m in shifted.items():
        assert m["r"] == pytest.approx(1.0, abs=1e-12)
        assert m["rmse_over_sd"] == pytest.approx(1.0, rel=1e-9), name
    json.dumps(shifted, allow_nan=False)


def test_compare_without_strides_and_auto_group() -> None:
    empty = {"gait_cycle_pct": list(np.arange(101.0)), "speed_m_per_s": 0.6, "strides": 0}
    empty.update({name: [] for name in QUANTITIES})
    result = compare_with_normative(empty, speed_group=None)
    for m in result.values():
        assert m["r"] is None and m["rmse"] is None and m["rmse_over_sd"] is None
        assert m["speed_group"] == "very_slow"
    flat = _summary_from_reference()
    flat["knee_flexion_deg"] = [5.0] * 101
    assert compare_with_normative(flat)["knee_flexion_deg"]["r"] is None
    with pytest.raises(ValueError, match="speed_group"):
        compare_with_normative(flat, speed_group="brisk")


def test_speed_group_for() -> None:
    scale = math.sqrt(STANDARD_GRAVITY * 0.9)
    assert speed_group_for(0.429388 * scale) == "free"
    assert speed_group_for(0.6) == "very_slow"  # v* = 0.20
    assert speed_group_for(1.0) == "slow"  # v* = 0.34
    assert speed_group_for(1.4) == "free"  # v* = 0.47
    assert speed_group_for(2.5) == "very_fast"
    assert speed_group_for(1.0, leg_length_m=0.5) == "free"  # v* = 0.45
    with pytest.raises(ValueError):
        speed_group_for(float("nan"))


# --------------------------------------------------------------------------------------------
# figure


def test_figure_writes_png_and_svg(tmp_path: Path, periodic) -> None:
    frames, _ = periodic
    walking = gait_summary(frames, attrs=ATTRS)
    standing = gait_summary(_constant_frames({}), "l", attrs=ATTRS)
    reference = _summary_from_reference("fast")
    reference["speed_m_per_s"] = 1.66
    summaries = {"synthetic": walking, "no strides": standing, "reference": reference}
    paths = plot_gait_vs_normative(summaries, tmp_path / "fig" / "gait_vs_normative")
    assert [p.suffix for p in paths] == [".png", ".svg"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in paths[1].read_bytes()[:1000]
    assert all(p.stat().st_size > 1000 for p in paths)
    assert sorted(p.name for p in (tmp_path / "fig").iterdir()) == [
        "gait_vs_normative.png",
        "gait_vs_normative.svg",
    ]  # no temporary files left behind
    shared = plot_gait_vs_normative(summaries, tmp_path / "shared", speed_group="free")
    assert all(p.stat().st_size > 1000 for p in shared)
