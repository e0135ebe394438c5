"""Tracking runs, impedance behaviour, metrics, schedule, figure, data and config loader."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import simpson

import kneeexo.data
from kneeexo.data import normative_gait
from kneeexo.exo import DesiredGait, Disturbance, ExoParams, run_tracking, track_default_sets
from kneeexo.exo.config import ExoConfigError, load_exo_config
from kneeexo.exo.desired import DEFAULT_BODY_MASS_KG
from kneeexo.exo.dynamics import forward_dynamics
from kneeexo.exo.figures import plot_knee_tracking
from kneeexo.exo.impedance import error_energy, impedance_torque
from kneeexo.exo.metrics import _settling, stage_metrics, tracking_metrics
from kneeexo.exo.schedule import blend_gaits, run_schedule

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config" / "exo.yaml"
# The project's copy of the normative data (users do not have the shared reference folder).
NORMAL_CSV = Path(kneeexo.data.__file__).parent / "gait" / "normal_gait.csv"
P = ExoParams()
DIST = Disturbance()  # knee, 35-40 %, 20 N m, 9.35 Hz


@pytest.fixture(scope="module")
def cfg():
    return load_exo_config(CONFIG)


@pytest.fixture(scope="module")
def normal() -> DesiredGait:
    return DesiredGait.from_normative(pd.read_csv(NORMAL_CSV))


@pytest.fixture(scope="module")
def disturbed(normal):
    return {imp: run_tracking(P, normal, imp, DIST, n_cycles=3)
            for imp in [(10.0, 5000.0), (50.0, 500.0), (50.0, 5000.0)]}


def test_packaged_data_matches_copy() -> None:
    df = normative_gait("free")
    assert df.shape == (51, 15)
    pd.testing.assert_frame_equal(df, pd.read_csv(NORMAL_CSV))  # normal_gait = free speed
    assert kneeexo.data.normative_stride_time_s("free") == pytest.approx(1.0728, abs=1e-4)
    with pytest.raises(ValueError, match="speed_group"):
        normative_gait("jogging")


def test_desired_gait_signs_and_scaling(normal, model, cfg) -> None:
    df = pd.read_csv(NORMAL_CSV)
    t = df["gait_cycle_pct"].to_numpy()[1:-1] / 100.0 * normal.cycle_s  # interior samples
    tau = normal.joint_torque(t)
    # Internal moments are EXTENSION positive; the exo's torques are flexion positive.
    expected = -df[["hip_moment_Nm_per_kg_mean", "knee_moment_Nm_per_kg_mean"]].to_numpy()[1:-1]
    # the default body mass, in the code and in config/exo.yaml, is the musculoskeletal
    # model's (kneeexo.model.spec: its segment masses summed)
    assert model.total_mass == pytest.approx(DEFAULT_BODY_MASS_KG, rel=1e-12)
    assert model.total_mass == pytest.approx(cfg.tracking.body_mass_kg, rel=1e-12)
    assert np.allclose(tau, expected * model.total_mass, atol=1e-9)
    q_d, qd_d, qdd_d = normal.angles(t)
    assert np.allclose(np.rad2deg(q_d[:, 1]), df["knee_flexion_deg_mean"].to_numpy()[1:-1])
    # Periodic: value and the first two derivatives agree across the cycle boundary.
    ends = normal.angles(np.array([0.0, normal.cycle_s - 1e-9]))
    for a in ends:
        assert np.allclose(a[0], a[1], rtol=1e-5, atol=1e-5)


def test_knee_follows_normative_gait_within_1deg(normal) -> None:
    # Realistic start (at rest, not on the trajectory) and an unmodelled patient leg in the plant
    # (shank +25 % mass and inertia, thigh +10 %): the stiff set (50, 5000) must still hold the
    # knee within 1 deg RMSE of the measured normative curve (the shared CSV's copy), last cycle.
    plant = dataclasses.replace(P, shank_mass_kg=5.0, shank_inertia_kgm2=0.25,
                                thigh_mass_kg=8.8, thigh_inertia_kgm2=0.352)
    q0 = np.deg2rad([normal.hip_deg[0], normal.knee_deg[0]])
    r = run_tracking(P, normal, (50.0, 5000.0), None, n_cycles=3, plant=plant,
                     x0=np.array([*q0, 0.0, 0.0]))
    df = pd.read_csv(NORMAL_CSV)
    n = r.steps_per_cycle
    rows = 2 * n + np.round(df["gait_cycle_pct"].to_numpy() / 100.0 * n).astype(int)
    knee_err = np.rad2deg(r.q[rows, 1]) - df["knee_flexion_deg_mean"].to_numpy()
    rmse = float(np.sqrt(np.mean(knee_err**2)))
    assert rmse < 1.0
    # With the model equal to the plant and starting on the trajectory, tracking is exact up
    # to integration error (~1e-6 deg) - any residual would mean controller/plant mismatch.
    exact = run_tracking(P, normal, (50.0, 5000.0), None, n_cycles=2)
    metrics = tracking_metrics(exact)
    assert metrics["knee_rmse_deg"] < 1e-5 and metrics["hip_rmse_deg"] < 1e-5


def test_disturbance_torque_shape(disturbed) -> None:
    r = disturbed[(50.0, 5000.0)]
    n, (i0, i1) = r.steps_per_cycle, r.window_steps
    assert (i0, i1) == (round(0.35 * n), round(0.40 * n))
    tau = r.tau_disturbance[:n]
    assert np.all(tau[:, 0] == 0.0) and np.all(tau[:i0, 1] == 0.0) and np.all(tau[i1:, 1] == 0.0)
    assert tau[i0:i1, 1].max() == pytest.approx(20.0, rel=1e-3)  # one half sine of 20 N m
    impulse = tau[:, 1].sum() * r.step_s
    assert impulse == pytest.approx(2 * 20.0 / (2 * np.pi * 9.35), rel=2e-3)


def test_stiffness_limits_deviation(disturbed) -> None:
    stiff = tracking_metrics(disturbed[(50.0, 5000.0)])["knee_max_dev_during_disturbance_deg"]
    soft = tracking_metrics(disturbed[(50.0, 500.0)])["knee_max_dev_during_disturbance_deg"]
    assert stiff < soft
    assert stiff > 0.01  # the disturbance really moves the knee


def test_damping_shapes_recovery(disturbed) -> None:
    # Same K_d = 5000, knee inertia ~0.45 kg m^2: damping ratio B / (2 sqrt(K D)) is ~0.1 for
    # B_d = 10 and ~0.5 for B_d = 50. Physics: more damping -> less overshoot (ring-down) after
    # the push and a faster settling to 10 % of the peak deviation.
    light = tracking_metrics(disturbed[(10.0, 5000.0)])
    heavy = tracking_metrics(disturbed[(50.0, 5000.0)])
    assert heavy["knee_overshoot_ratio"] < light["knee_overshoot_ratio"]
    assert heavy["recovery_time_s"] < light["recovery_time_s"]
    assert light["recovered"] and heavy["recovered"]


def test_error_energy_decays_after_disturbance(normal) -> None:
    # PD+ passivity: with no external torque, V = 1/2 Edot^T D Edot + 1/2 E^T K E obeys
    # dV/dt = -Edot^T B Edot exactly (Ddot - 2C skew). Checked after the window, both as
    # monotone decay (tolerance 1e-9 V_peak covers RK4 error ~1e-12) and as the integral identity
    # V(end) - V(start) = -int Edot^T B Edot dt: Simpson at h = 0.49 ms is good to ~1e-5 V; using
    # C(q, qd) qd instead of C(q, qd) qd_d in the law breaks it by 8e-4 .. 2e-2 V.
    for B, K in [(10.0, 5000.0), (50.0, 500.0), (50.0, 5000.0)]:
        r = run_tracking(P, normal, (B, K), DIST, n_cycles=1, step_max_s=5e-4)
        n, (_, i1) = r.steps_per_cycle, r.window_steps
        rows = slice(i1 + 1, n + 1)
        V = error_energy(P, r.q[rows], r.qd[rows], r.q_d[rows], r.qd_d[rows], K)
        assert np.all(np.diff(V) <= 1e-9 * V.max()), (B, K)
        assert V[-1] < 0.1 * V[0]
        Ed = r.qd_d[rows] - r.qd[rows]
        dissipated = simpson(B * np.sum(Ed**2, axis=1), dx=r.step_s)
        assert abs(V[-1] - V[0] + dissipated) < 1e-4 * V[0], (B, K)


def test_compiled_rollout_matches_python_twin(normal) -> None:
    # Plain NumPy RK4 with the public dynamics and controller, same stage times and torques.
    r = run_tracking(P, normal, (10.0, 5000.0), DIST, n_cycles=1, step_max_s=4e-3)
    n, h, (i0, i1) = r.steps_per_cycle, r.step_s, r.window_steps

    des = normal.angles(np.arange(2 * n + 1) * 0.5 * h)  # q_d, qd_d, qdd_d at half steps

    def rhs(x: np.ndarray, j: int, k: int) -> np.ndarray:  # j: half-step index of the time
        q_d, qd_d, qdd_d = (a[j] for a in des)
        tau = impedance_torque(P, x[:2], x[2:], q_d, qd_d, qdd_d, 10.0, 5000.0)
        if i0 <= k < i1:  # the disturbance of step k (window membership by step)
            tau = tau + np.array([0.0, 20.0 * np.sin(2 * np.pi * 9.35 * (j / 2 - i0) * h)])
        return np.concatenate([x[2:], forward_dynamics(P, x[:2], x[2:], tau)])

    x = np.concatenate([r.q[0], r.qd[0]])
    for k in range(n):
        k1 = rhs(x, 2 * k, k)
        k2 = rhs(x + 0.5 * h * k1, 2 * k + 1, k)
        k3 = rhs(x + 0.5 * h * k2, 2 * k + 1, k)
        k4 = rhs(x + h * k3, 2 * k + 2, k)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    assert np.allclose(x, np.concatenate([r.q[-1], r.qd[-1]]), rtol=0.0, atol=1e-10)


def test_rk4_converges_at_fourth_order(normal) -> None:
    # Disturbed run with the least damped set; steps h = T/n, n = 400..1600, against n = 6400.
    T = normal.cycle_s

    def knee(n: int) -> np.ndarray:
        r = run_tracking(P, normal, (10.0, 5000.0), DIST, n_cycles=1, step_max_s=T / n)
        assert r.steps_per_cycle == n
        return np.rad2deg(r.q[:: n // 100, 1])  # every 1 % of the cycle (common samples)

    ref = knee(6400)
    errs = [np.max(np.abs(knee(n) - ref)) for n in (400, 800, 1600)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 3.5), orders
    # Default step (n = 1100 at 1.07 s): ~1.6e-6 deg (largest in fast terminal swing), 1e-5 is
    # still three orders under the 0.01 deg at which the metrics are read.
    assert errs[1] * (800 / 1100) ** 4 < 1e-5


def test_settling_metric_definitions() -> None:
    h = 1e-4
    t = np.arange(0.0, 1.0, h)
    # Exponential decay from the peak: |e| < 10 % after tau ln 10.
    t_rec, overshoot, ok = _settling(np.exp(-t / 0.05), 0, 0.1, h)
    assert ok and t_rec == pytest.approx(0.05 * np.log(10.0), abs=2 * h) and overshoot == 0.0
    # Damped oscillation: the first opposite peak is exp(-sigma pi / omega) of the first one.
    sigma, omega = 5.0, 60.0
    _, overshoot, _ = _settling(np.exp(-sigma * t) * np.cos(omega * t), 0, 0.1, h)
    assert overshoot == pytest.approx(np.exp(-sigma * np.pi / omega), rel=0.02)
    # Still above 10 % at the end of the record: reported as not recovered.
    t_rec, _, ok = _settling(np.exp(-t / 2.0), 0, 0.1, h)
    assert not ok and t_rec == pytest.approx(t[-1])


def test_track_default_sets_keys(cfg, normal) -> None:
    short = dataclasses.replace(cfg, tracking=dataclasses.replace(cfg.tracking, n_cycles=2))
    rows = track_default_sets(normal, short)
    keys = {"B_d", "K_d", "knee_rmse_deg", "hip_rmse_deg", "knee_max_dev_during_disturbance_deg",
            "recovery_time_s", "knee_torque_rmse_Nm"}
    assert [(r["B_d"], r["K_d"]) for r in rows] == [(10, 5000), (50, 500), (50, 5000)]
    for r in rows:
        assert keys <= set(r)
        assert all(np.isfinite(r[k]) for k in keys)
        # Torque metric against the net joint moment: the free-swinging exo cannot reproduce
        # stance moments, so this is several N m, well above the pure feedback difference.
        assert r["knee_torque_rmse_Nm"] > r["knee_torque_rmse_vs_inverse_dynamics_Nm"] > 0.0


def test_schedule_blends_and_runs(cfg, normal) -> None:
    stiff_knee = dataclasses.replace(normal, knee_deg=0.6 * normal.knee_deg, cycle_s=1.3)
    assert np.allclose(blend_gaits(stiff_knee, normal, 0.0).knee_deg, stiff_knee.knee_deg)
    # Interior samples: resampling closes the cycle at the 0/100 % mean (see desired.py).
    inner = slice(1, -1)
    assert np.allclose(blend_gaits(stiff_knee, normal, 1.0).knee_deg[inner], normal.knee_deg[inner])
    half = blend_gaits(stiff_knee, normal, 0.5)
    assert np.allclose(half.knee_deg[inner], 0.8 * normal.knee_deg[inner])
    assert half.cycle_s == pytest.approx(1.185)
    short = dataclasses.replace(cfg, tracking=dataclasses.replace(cfg.tracking, n_cycles=1))
    out = run_schedule(stiff_knee, normal, short)
    assert [s.name for s, _ in out] == ["passive", "assisted", "active"]
    for (stage, r), w in zip(out, (0.0, 0.5, 1.0), strict=True):
        # each stage tracks its own blend with its own impedance
        assert (r.B_d, r.K_d) == (stage.B_d, stage.K_d)
        target = blend_gaits(stiff_knee, normal, w)
        assert r.cycle_s == target.cycle_s
        np.testing.assert_array_equal(r.q_d[: r.steps_per_cycle],
                                      target.angles(r.t[: r.steps_per_cycle])[0])
    metrics = stage_metrics(out, short.tracking.recovery_fraction)
    assert [m["stage"] for m in metrics] == ["passive", "assisted", "active"]
    assert [m["blend"] for m in metrics] == [0.0, 0.5, 1.0]
    for m, (_, r) in zip(metrics, out, strict=True):
        assert list(m)[:2] == ["stage", "blend"]
        assert {k: v for k, v in m.items() if k not in ("stage", "blend")} == \
            tracking_metrics(r, short.tracking.recovery_fraction)


def test_figure_written_atomically(disturbed, tmp_path) -> None:
    paths = plot_knee_tracking(list(disturbed.values()), tmp_path / "fig12")
    assert [p.name for p in paths] == ["fig12.png", "fig12.svg"]
    assert paths[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert b"<svg" in paths[1].read_bytes()[:1000]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig12.png", "fig12.svg"]  # no temps


def test_default_config_is_table1(cfg) -> None:
    assert cfg.exo == ExoParams()
    assert cfg.disturbance == DIST
    assert cfg.tracking.cycle_s == 1.07 and cfg.tracking.n_cycles == 10


@pytest.mark.parametrize(
    ("old", "new", "key", "accepted"),
    [
        ("  joint: knee ", "  joint: ankle ", "disturbance.joint",
         "one of 'hip', 'knee', 'both'"),
        ("  n_cycles: 10 ", "  n_cycles: 2.5 ", "tracking.n_cycles", "integer >= 1"),
        ("  - {B_d: 50.0, K_d: 500.0}", "  - {B_d: 50.0, K_d: soft}", "impedance_sets[1].K_d",
         "number >= 0"),
        ("    mass_kg: 8.0 ", "    mass_kg: true ", "exo.thigh.mass_kg", "number > 0"),
        ("    mass_kg: 8.0 ", "    mass: 8.0 ", "exo.thigh.mass",
         "com_m, inertia_kgm2, length_m, mass_kg"),
        ("  window_pct: [35.0, 40.0]", "  window_pct: [40.0, 35.0]", "disturbance.window_pct[1]",
         "number > 40 and <= 100"),
        ("  step_max_s: 0.001 ", "  step_max_s: 1e-3 ", "tracking.step_max_s",
         "number > 0 and <= 0.01"),
        ("stages:", "stagez:", "stagez", "disturbance, exo, impedance_sets, stages, tracking"),
        ("    com_m: 0.25 ", "    com_m: 0.75 ", "exo.shank.com_m",
         "<= exo.shank.length_m (0.5)"),
        ("  - {name: assisted, B_d: 50.0, K_d: 5000.0, blend: 0.5}",
         "  - {name: assisted, B_d: 50.0, blend: 0.5}", "stages[1].K_d",
         "a mapping with keys B_d, K_d, blend, name"),
        ("  - {name: active, B_d: 50.0, K_d: 500.0, blend: 1.0}",
         "  - {name: active, B_d: 50.0, K_d: 500.0, blend: 1.5}", "stages[2].blend",
         "number >= 0 and <= 1"),
    ],
)
def test_config_errors_are_one_line(tmp_path, old, new, key, accepted) -> None:
    text = CONFIG.read_text(encoding="utf-8")
    assert old in text
    bad = tmp_path / "exo.yaml"
    bad.write_text(text.replace(old, new, 1), encoding="utf-8")
    with pytest.raises(ExoConfigError) as info:
        load_exo_config(bad)
    msg = str(info.value)
    assert "\n" not in msg
    assert msg.startswith(f"{bad}: {key}: ")
    assert accepted in msg


def test_config_missing_key_and_bad_yaml(tmp_path, cfg) -> None:
    # A missing key takes its default from the schema, as in the pipeline config.
    text = CONFIG.read_text(encoding="utf-8")
    missing = tmp_path / "missing.yaml"
    missing.write_text(text.replace("  recovery_fraction: 0.1 ", "  # removed "),
                       encoding="utf-8")
    assert "recovery_fraction" not in missing.read_text()
    assert load_exo_config(missing) == dataclasses.replace(cfg, source=str(missing))
    broken = tmp_path / "broken.yaml"
    broken.write_text("exo: [unclosed\n", encoding="utf-8")
    with pytest.raises(ExoConfigError, match=r"broken.yaml: line 2 column 1: invalid YAML: .*; "
                       "accepted: a YAML mapping") as info:
        load_exo_config(broken)
    assert "\n" not in str(info.value)
    with pytest.raises(ExoConfigError, match="none.yaml: cannot read config file"):
        load_exo_config(tmp_path / "none.yaml")
